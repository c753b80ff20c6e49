"""Track many videos at once, spread over processes or machines with Dask.

:func:`track_many` tracks each video exactly as ``torchballet track`` does (same
tracker, same seed, same files), one Dask task per video:

* by default on a ``LocalCluster`` of ``workers`` processes, each with one task at a
  time and ``cores // workers`` torch threads (:mod:`torchballet._threads`: its OpenMP
  waits passively, so a busy core does not stall it);
* given ``scheduler`` (an address such as ``"tcp://host:8786"`` or a
  ``distributed.Client``), the same tasks run on that cluster. The driver and the
  workers must then see the same files (a shared file system): the driver reads the
  model and the ``--init`` poses and checks what is finished, the workers read the
  videos and write the outputs.

Under ``out_dir`` each video gets one folder, ``out_dir/<name>/``, holding exactly
what ``torchballet track`` writes (published as a unit: complete or absent), then a
marker ``out_dir/<name>.complete.json`` written last. A rerun skips every video whose
marker records the same video, model, initial pose and options, so an interrupted run
resumes where it stopped. A video that fails (unreadable, bad pose file, a bug, a
worker that died) is reported in its :class:`VideoOutcome` and in
``out_dir/track-many.json``, and does not stop the others. Each video has its own
tracker and generator, so its result is the one ``torchballet track`` gives it alone
(with the same torch thread count).

It lives among the commands because each video runs the ``track`` command's own steps
(:mod:`torchballet.commands._track_job`: the image likelihood, the files, the
overlay); ``torchballet.track`` stays free of likelihood and rendering imports.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import logging
import os
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import torch

from torchballet._threads import available_cores, default_threads, passive_wait, worker_environ
from torchballet.commands._track_job import Job, TrackOptions, one_line, run_job, write_json_atomic
from torchballet.errors import ConfigError, ParseError, TorchballetError

if TYPE_CHECKING:
    from torchballet.learn.model import MotionModel

__all__ = [
    "TrackOptions",
    "VideoOutcome",
    "track_many",
    "output_names",
    "init_sidecar",
    "MARKER_SUFFIX",
    "SUMMARY_FILE",
]

#: Suffix of the per-video completion marker, ``out_dir/<name>.complete.json``.
MARKER_SUFFIX = ".complete.json"
#: The run's summary in ``out_dir`` (every video's outcome), rewritten by each run.
SUMMARY_FILE = "track-many.json"
#: Version of the marker's contents; a marker of another version is not trusted.
_MARKER_VERSION = 1
#: Seconds to wait for a ``scheduler`` address to answer.
CONNECT_TIMEOUT_S = 20.0

Status = Literal["done", "skipped", "failed"]


@dataclass(frozen=True)
class VideoOutcome:
    """What became of one video.

    Attributes:
        video: the video as given.
        folder: its output folder, ``out_dir/<name>``.
        status: ``"done"`` (tracked now), ``"skipped"`` (finished by an earlier run
            with the same inputs) or ``"failed"``.
        frames: frames tracked (``None`` when failed).
        seconds: wall time of its task (``None`` when skipped or failed before it ran).
        error: one line saying what went wrong (``None`` unless failed).
        detail: the traceback of an unexpected error (a bug), else ``None``.
    """

    video: str
    folder: Path
    status: Status
    frames: int | None = None
    seconds: float | None = None
    error: str | None = None
    detail: str | None = None


# --------------------------------------------------------------------------- names, inputs


def output_names(videos: Sequence[str | os.PathLike[str]]) -> list[str]:
    """One folder name per video: its stem, made unique with its parent folders.

    Args:
        videos: the video paths.

    Returns:
        ``"take"`` for ``a/take.mp4``; when two videos share a stem, as many parent
        folders as tell them apart, joined with ``"__"`` (``cam1__take``).

    Raises:
        ConfigError: when the same video is given twice.

    Example:
        >>> output_names(["a/x.mp4", "b/y.mp4"])
        ['x', 'y']
        >>> output_names(["cam1/take.mp4", "cam2/take.mp4"])
        ['cam1__take', 'cam2__take']
    """
    paths = [Path(os.path.abspath(v)) for v in videos]
    seen: dict[Path, int] = {}
    for i, p in enumerate(paths):
        if p in seen:
            raise ConfigError(f"video {videos[i]} is given twice (also as #{seen[p] + 1})")
        seen[p] = i

    def name(p: Path, depth: int) -> str:
        parts = [*p.parent.parts[len(p.parent.parts) - depth :], _stem(p)] if depth else [_stem(p)]
        return "__".join(x.strip(os.sep) or "root" for x in parts)

    depth = [0] * len(paths)
    names = [name(p, 0) for p in paths]
    while True:
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            groups.setdefault(n.lower(), []).append(i)  # case-insensitive file systems
        clash = [i for g in groups.values() if len(g) > 1 for i in g]
        if not clash:
            return names
        for i in clash:
            depth[i] += 1
            names[i] = name(paths[i], depth[i])


def _stem(p: Path) -> str:
    return p.stem if p.suffix else p.name


def init_sidecar(video: str | os.PathLike[str]) -> Path:
    """The pose file read for ``video`` when no ``init`` is given: ``<stem>.init.json`` beside it.

    Example:
        >>> init_sidecar("clips/take1.mp4").as_posix()
        'clips/take1.init.json'
    """
    p = Path(video)
    return p.with_name(_stem(p) + ".init.json")


def _model_and_digest(model: MotionModel | str | os.PathLike[str]) -> tuple[MotionModel, str]:
    from torchballet.learn.model import MotionModel

    if isinstance(model, MotionModel):
        buf = io.BytesIO()
        torch.save(model.to_dict(), buf)
        return model, hashlib.sha256(buf.getvalue()).hexdigest()
    if not isinstance(model, (str, os.PathLike)):
        raise ConfigError(
            f"model must be a MotionModel or a model file, got {type(model).__name__}"
        )
    from torchballet.commands import _io

    path = _io.input_file(model, "--model")
    with _io.reading(path):
        loaded = MotionModel.load(path)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return loaded, digest


def _pose(value: Any, where: str) -> list[list[float]]:
    """A pose ``(A=2, J=4)`` from a JSON path, a tensor or an array."""
    from torchballet.commands.track import load_init_angles

    if isinstance(value, (str, os.PathLike)):
        return load_init_angles(Path(value)).tolist()  # type: ignore[no-any-return]
    t = torch.as_tensor(value, dtype=torch.float32)
    if tuple(t.shape) != (2, 4):
        raise ConfigError(
            f"{where}: the initial pose must have shape (A=2, J=4), got {tuple(t.shape)}"
        )
    if not bool(torch.isfinite(t).all()):
        raise ConfigError(f"{where}: the initial pose must be finite")
    return t.tolist()  # type: ignore[no-any-return]


def _init_for(init: Any, video: str) -> list[list[float]]:
    if init is None:
        side = init_sidecar(video)
        if not side.exists():
            raise ParseError(
                "no initial pose: give init (--init) or put one beside the video", path=str(side)
            )
        return _pose(side, video)
    if isinstance(init, Mapping):
        if video not in init:
            raise ConfigError(f"{video}: init is a mapping but has no entry for this video")
        return _pose(init[video], video)
    return _pose(init, video)


# --------------------------------------------------------------------------- the driver


def _read_marker(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _same_run(marker: dict[str, Any], key: dict[str, Any]) -> bool:
    return all(marker.get(k) == v for k, v in key.items())


class _Progress:
    """Two tqdm bars, videos and frames, fed from the main thread and Dask events."""

    def __init__(self, n_videos: int, done: int, show: bool) -> None:
        self.videos = self.frames = None
        self._done: dict[int, int] = {}
        self._lock = threading.Lock()
        if show:
            from tqdm.auto import tqdm

            self.videos = tqdm(total=n_videos, initial=done, desc="videos", unit="video")
            self.frames = tqdm(total=0, desc="frames", unit="frame", position=1)

    def event(self, event: Any) -> None:
        """A Dask event ``(time, {"i", "n", "done"})`` from a worker."""
        msg = event[1] if isinstance(event, (tuple, list)) else event
        if self.frames is None or not isinstance(msg, dict):
            return
        with self._lock:
            i, n, done = int(msg["i"]), msg.get("n"), int(msg["done"])
            if i not in self._done:
                self._done[i] = 0
                if n:
                    self.frames.total += int(n)
            self.frames.update(max(0, done - self._done[i]))
            self._done[i] = max(done, self._done[i])
            self.frames.refresh()

    def video_done(self) -> None:
        if self.videos is not None:
            with self._lock:
                self.videos.update(1)

    def close(self) -> None:
        for bar in (self.frames, self.videos):
            if bar is not None:
                bar.close()


@contextlib.contextmanager
def _client(scheduler: Any, workers: int, threads: int | None) -> Iterator[Any]:
    """A ``distributed.Client``: the one given, one connected to an address, or a new cluster."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            'track_many needs Dask: pip install "dask[distributed]"'
        ) from None
    if scheduler is not None and not isinstance(scheduler, str):
        yield scheduler  # a Client the caller owns: not closed here
        return
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            yield client
        return
    import dask

    # OpenMP reads its wait policy when torch loads, which in a spawned worker is
    # before the Nanny's ``env`` applies: it must be in the environment at spawn.
    # Dask writes these variables into this process's environment to pass them on;
    # it is put back as it was once the workers are up.
    spawn = worker_environ()
    if threads is not None:
        spawn["OMP_NUM_THREADS"] = str(threads)
    config: dict[str, str | None] = {
        f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in spawn.items()
    }
    # Dask's default MALLOC_TRIM_THRESHOLD_ turns off glibc's adaptive mmap threshold:
    # every large tensor is then mapped and unmapped afresh, and tracking ran about
    # 1.7x slower (benchmarks/bench_many.py, docs/results/speed.md).
    config["distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"] = None
    saved = dict(os.environ)
    try:
        with dask.config.set(config):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port (None still takes 8787 for its routes)
                silence_logs=logging.ERROR,
            )
    finally:
        for key in set(os.environ) - set(saved):
            del os.environ[key]
        os.environ.update(saved)
    with cluster, Client(cluster) as client:
        yield client


def track_many(
    videos: Sequence[str | os.PathLike[str]],
    model: MotionModel | str | os.PathLike[str],
    *,
    init: Any = None,
    out_dir: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: Any = None,
    options: TrackOptions | None = None,
    threads: int | None = None,
    overwrite: bool = False,
    progress: bool | None = None,
) -> list[VideoOutcome]:
    """Track every video (one Dask task each) and write one output folder per video.

    Args:
        videos: video files, folders of images or single images.
        model: a :class:`~torchballet.learn.model.MotionModel` or the file
            ``torchballet learn`` wrote.
        init: the first frame's pose, radians :math:`(A=2, J=4)`: one JSON file (the
            format of ``torchballet track --init``) or a tensor for all videos, a
            mapping from each video (as given) to its file or tensor, or ``None`` to
            read ``<stem>.init.json`` beside each video (:func:`init_sidecar`).
        out_dir: the folder receiving ``<name>/`` (:func:`output_names`) and
            ``<name>.complete.json`` per video, and ``track-many.json``.
        workers: processes of the local cluster (default: the available cores);
            ignored with ``scheduler``.
        scheduler: a Dask scheduler address or a ``distributed.Client`` to run on
            instead of a new local cluster.
        options: how each video is tracked (default :class:`TrackOptions`).
        threads: torch threads per task; ``None`` gives each worker process its share
            of its machine's cores (:func:`torchballet._threads.default_threads`).
        overwrite: track every video again, replacing earlier outputs (a folder holding
            anything ``torchballet track`` does not write is never replaced).
        progress: show bars over videos and frames; ``None`` shows them on a terminal.

    Returns:
        one :class:`VideoOutcome` per video, in the order given.

    Raises:
        ConfigError: no videos, a video given twice, ``out_dir`` not a writable folder,
            bad ``workers``/``threads``/``options``, Dask missing or its scheduler
            unreachable.
        ParseError: the model file (or the one ``init`` file) is missing or invalid.
    """
    vids = [os.fspath(v) for v in videos]
    if not vids:
        raise ConfigError("no videos given")
    opts = options if options is not None else TrackOptions()
    if not isinstance(opts, TrackOptions):
        raise ConfigError(f"options must be TrackOptions, got {type(opts).__name__}")
    n_workers = available_cores() if workers is None else workers
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise ConfigError(f"workers must be a positive int, got {workers!r}")
    bad_threads = isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    if threads is not None and bad_threads:
        raise ConfigError(f"threads must be a positive int, got {threads!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"out_dir {out} exists and is not a folder")
    names = output_names(vids)
    if init is not None and not isinstance(init, Mapping):
        init = _pose(init, "init")  # one pose for all: a bad file fails now, before any work
    mdl, digest = _model_and_digest(model)
    out.mkdir(parents=True, exist_ok=True)
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot write into out_dir {out} (permission denied)")

    outcomes: list[VideoOutcome | None] = [None] * len(vids)
    jobs: list[Job] = []
    topic = f"torchballet-track-many-{os.getpid()}-{time.time_ns()}"
    for i, (video, name) in enumerate(zip(vids, names)):
        folder, marker = out / name, out / (name + MARKER_SUFFIX)
        try:
            pose = _init_for(init, video)
        except TorchballetError as exc:
            outcomes[i] = VideoOutcome(video, folder, "failed", error=one_line(str(exc)))
            continue
        key = {
            "version": _MARKER_VERSION,
            "video": os.path.abspath(video),
            "model_sha256": digest,
            "init": pose,
            "options": dataclasses.asdict(opts),
        }
        previous = _read_marker(marker) if marker.exists() else None
        if previous is not None and folder.is_dir() and _same_run(previous, key) and not overwrite:
            frames = previous.get("frames")
            outcomes[i] = VideoOutcome(
                video, folder, "skipped", frames=frames if isinstance(frames, int) else None
            )
            continue
        if folder.exists() and not overwrite:
            why = (
                "holds the results of a run with another video, model, pose or options"
                if previous is not None
                else "exists but has no completion marker (not written by a finished run)"
            )
            outcomes[i] = VideoOutcome(
                video, folder, "failed",
                error=f"{folder} {why}; pass overwrite (--overwrite) or choose another out_dir",
            )
            continue
        with contextlib.suppress(FileNotFoundError):
            marker.unlink()  # stale: it must not vouch for the folder about to be written
        jobs.append(
            Job(i, video, str(folder), str(marker), pose, key, opts, overwrite, threads, topic)
        )

    show = progress if progress is not None else sys.stderr.isatty()
    bar = _Progress(len(vids), len(vids) - len(jobs), show)
    try:
        if jobs:
            _run_all(jobs, mdl, scheduler, n_workers, threads, bar, outcomes)
    finally:
        bar.close()
    final = [o for o in outcomes if o is not None]
    assert len(final) == len(vids)
    _write_summary(out / SUMMARY_FILE, final)
    return final


def _run_all(
    jobs: list[Job],
    model: MotionModel,
    scheduler: Any,
    workers: int,
    threads: int | None,
    bar: _Progress,
    outcomes: list[VideoOutcome | None],
) -> None:
    from distributed import as_completed

    n_workers = min(workers, len(jobs))
    if threads is None and scheduler is None:
        # Each local worker's share of the cores: they wait passively unless this
        # process's environment says otherwise (worker_environ).
        threads = default_threads(n_workers, passive=passive_wait(worker_environ()))
        jobs = [dataclasses.replace(j, threads=threads) for j in jobs]
    with _client(scheduler, n_workers, threads) as client:
        topic = jobs[0].topic
        if bar.frames is not None and topic is not None:
            client.subscribe_topic(topic, bar.event)
        try:
            [shared] = client.scatter([model], broadcast=True)
            futures = {
                client.submit(run_job, j, shared, pure=False, key=f"track-{j.index}-{topic}"): j
                for j in jobs
            }
            try:
                for fut in as_completed(futures):
                    job = futures[fut]
                    try:
                        r = fut.result()
                    except Exception as exc:  # the worker died, or the task was lost
                        r = {"status": "failed", "error": one_line(f"{type(exc).__name__}: {exc}")}
                    outcomes[job.index] = VideoOutcome(
                        job.video,
                        Path(job.folder),
                        r["status"],
                        frames=r.get("frames"),
                        seconds=r.get("seconds"),
                        error=r.get("error"),
                        detail=r.get("detail"),
                    )
                    bar.video_done()
            except BaseException:
                client.cancel(list(futures))
                raise
        finally:
            if bar.frames is not None and topic is not None:
                with contextlib.suppress(Exception):
                    client.unsubscribe_topic(topic)


def _write_summary(path: Path, outcomes: list[VideoOutcome]) -> None:
    doc = {
        "videos": [
            {**dataclasses.asdict(o), "folder": str(o.folder)} for o in outcomes
        ],
        "done": sum(o.status == "done" for o in outcomes),
        "skipped": sum(o.status == "skipped" for o in outcomes),
        "failed": sum(o.status == "failed" for o in outcomes),
    }
    write_json_atomic(path, doc)
