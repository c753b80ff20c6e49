"""The task a Dask worker runs for one video of :func:`torchballet.commands.many.track_many`.

:func:`run_job` tracks one video exactly as ``torchballet track`` does and writes the
same files into a temporary folder published as a unit, then the completion marker;
every error becomes a ``failed`` result instead of an exception, so one bad video
never stops the others and the worker is never retried on a user mistake.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import time
import traceback
from collections.abc import Iterable, Iterator, Sized
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from torchballet._threads import default_threads, torch_threads
from torchballet.errors import ConfigError, TorchballetError

if TYPE_CHECKING:
    from torchballet.learn.model import MotionModel

__all__ = ["TrackOptions", "Job", "run_job", "write_json_atomic", "one_line", "MAX_PARTICLES"]

#: Seconds between two frame-progress reports of one video.
REPORT_EVERY_S = 0.5
#: Most particles per video (as ``torchballet track --particles``).
MAX_PARTICLES = 1_000_000
_DYNAMICS = ("mixture", "constant_velocity")


@dataclass(frozen=True)
class TrackOptions:
    """How each video is tracked: the options of ``torchballet track``.

    Attributes:
        n_particles: ``P`` (``--particles``), 1 to 1,000,000.
        dynamics: ``"mixture"`` or ``"constant_velocity"`` (``--dynamics``).
        yaw_degrees: camera yaw, degrees (``--yaw``; 0 = frontal).
        distortion: use the distortion factor (``not --no-distortion``).
        seed: the tracker's seed (``--seed``), the same for every video (each video
            has its own tracker, so its result does not depend on the others).
        fps: frame rate of ``overlay.mp4`` (``--fps``); ``None`` keeps the video's.
    """

    n_particles: int = 512
    dynamics: str = "mixture"
    yaw_degrees: float = 0.0
    distortion: bool = True
    seed: int = 0
    fps: float | None = None

    def __post_init__(self) -> None:
        p = self.n_particles
        if isinstance(p, bool) or not isinstance(p, int) or not 1 <= p <= MAX_PARTICLES:
            raise ConfigError(f"n_particles must be an int in [1, {MAX_PARTICLES}], got {p!r}")
        if self.dynamics not in _DYNAMICS:
            raise ConfigError(
                f"unknown dynamics {self.dynamics!r}; valid: {', '.join(_DYNAMICS)}"
            )
        if not math.isfinite(self.yaw_degrees):
            raise ConfigError(f"yaw_degrees must be finite, got {self.yaw_degrees}")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
            raise ConfigError(f"seed must be an int in [0, 2**63), got {s!r}")
        if self.fps is not None and not (math.isfinite(self.fps) and self.fps > 0):
            raise ConfigError(f"fps must be a positive number, got {self.fps}")


@dataclass(frozen=True)
class Job:
    """One video's task (pickled to a worker).

    Attributes:
        index: the video's position in the run (for progress events).
        video: the video as given.
        folder: its output folder.
        marker: its completion marker, written last.
        init: the first frame's pose, radians, ``(A=2, J=4)`` as nested lists.
        key: what the marker records to recognise this run (video, model, pose, options).
        options: how to track it.
        overwrite: replace an earlier output folder.
        threads: torch threads; ``None``: the worker's share of its machine's cores.
        topic: Dask event topic for frame progress; ``None`` sends none.
    """

    index: int
    video: str
    folder: str
    marker: str
    init: list[list[float]]
    key: dict[str, Any]
    options: TrackOptions
    overwrite: bool
    threads: int | None
    topic: str | None


class _Reporting:
    """Frames of a video, reporting how many went by (at most every 0.5 s)."""

    def __init__(self, frames: Iterable[torch.Tensor], report: Any) -> None:
        self.frames = frames
        self.report = report

    def __iter__(self) -> Iterator[torch.Tensor]:
        last = time.monotonic()
        n = 0
        for frame in self.frames:
            yield frame
            n += 1
            now = time.monotonic()
            if now - last >= REPORT_EVERY_S:
                self.report(n)
                last = now
        self.report(n)


def _reporter(job: Job, total: int | None) -> Any:
    """A callable ``report(frames_done)`` sending Dask events to the driver (or nothing)."""
    topic = job.topic
    if topic is None:
        return lambda n: None
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not inside a Dask worker
        return lambda n: None

    def report(n: int) -> None:
        worker.log_event(topic, {"i": job.index, "n": total, "done": n})

    report(0)
    return report


def write_json_atomic(path: Path, content: dict[str, Any]) -> None:
    """Write ``content`` as JSON under a temporary name beside ``path``, then rename it."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(content, fh, indent=1)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _track_one(job: Job, model: MotionModel) -> int:
    """Track one video and write what ``torchballet track`` writes; returns its frames.

    The same steps as ``torchballet.commands.track``; to be replaced by its reusable
    per-video function once it has one.
    """
    from torchballet.body import ArmBody, Camera
    from torchballet.commands import _io
    from torchballet.commands._video import open_video
    from torchballet.commands.track import OUTPUT_FILES, _plot_primitive_probs, _write_overlay
    from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
    from torchballet.track.tracker import Tracker

    o = job.options
    video_path = _io.input_path(job.video, "VIDEO")
    plan = _io.OutputPlan("track-many", overwrite=job.overwrite)
    out = plan.folder(job.folder, OUTPUT_FILES, "out_dir")
    video = open_video(video_path)
    init = torch.tensor(job.init, dtype=torch.float32)
    body = ArmBody()
    camera = Camera.fit_to_image(body, video.height, video.width, yaw=math.radians(o.yaw_degrees))
    lik = ImageLikelihood(body, camera, ImageLikelihoodConfig(distortion=o.distortion))
    tracker = Tracker(model, lik, n_particles=o.n_particles, dynamics=o.dynamics, seed=o.seed)
    names = [p.name for p in model.primitives]
    report = _reporter(job, len(video) if isinstance(video, Sized) else None)
    with plan.staged() as staged:
        d = staged[out]
        res = tracker.track(_Reporting(video, report), init, progress=False)
        metadata = {
            "video": job.video,
            "dynamics": o.dynamics,
            "particles": o.n_particles,
            "yaw_degrees": o.yaw_degrees,
            "init": {"method": "file"},  # track_many always has the pose (as track --init)
            "distortion": o.distortion,
            "seed": o.seed,
        }
        res.save(d, primitive_names=names, fps=video.fps, metadata=metadata)
        _write_overlay(d / "overlay.mp4", video, res.angles[0], body, camera, o.fps or video.fps)
        if res.primitive_probs is not None:
            _plot_primitive_probs(d / "primitive_probs.png", res.primitive_probs[0], names)
    return res.n_frames


def _worker_threads(job: Job) -> int:
    if job.threads is not None:
        return job.threads
    try:
        from distributed import get_worker

        per_process = int(get_worker().state.nthreads)
    except (ImportError, ValueError, AttributeError):
        per_process = 1
    return default_threads(per_process)


def run_job(job: Job, model: MotionModel) -> dict[str, Any]:
    """A worker's task: track one video; every error becomes a ``failed`` result."""
    from torchballet.commands._io import describe_error

    t0 = time.perf_counter()
    try:
        with torch_threads(_worker_threads(job)):
            frames = _track_one(job, model)
        seconds = time.perf_counter() - t0
        marker = {**job.key, "frames": frames, "seconds": round(seconds, 3)}
        write_json_atomic(Path(job.marker), marker)
    except (TorchballetError, OSError, UnicodeError, MemoryError) as exc:
        return {"status": "failed", "error": one_line(describe_error(exc))}
    except Exception as exc:  # a bug: reported with its traceback; the other videos go on
        return {
            "status": "failed",
            "error": one_line(f"unexpected {type(exc).__name__}: {exc}"),
            "detail": traceback.format_exc(),
        }
    return {"status": "done", "frames": frames, "seconds": seconds}


def one_line(text: str) -> str:
    """``text`` with its lines joined by ``"; "`` (an error message on one line)."""
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())
