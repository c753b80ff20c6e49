"""One video tracked and written as ``torchballet track`` writes it, and the Dask task.

:func:`track_video` is the one implementation of "track a video and write its output
folder" that ``torchballet track`` and each task of ``track-many`` call, with the
options both commands share (:func:`add_track_options`, :class:`TrackOptions`): the
same options give the same files. :func:`run_job` is the task a Dask worker runs for
one video of :func:`torchballet.commands.many.track_many`: it writes the folder into
a temporary name published as a unit, then the completion marker; every error
becomes a ``failed`` result instead of an exception, so one bad video never stops
the others and the worker is never retried on a user mistake.
"""

from __future__ import annotations

import argparse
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
    from torchballet.body.camera import Camera
    from torchballet.body.kinematics import ArmBody
    from torchballet.commands._video import VideoSource
    from torchballet.learn.model import MotionModel
    from torchballet.track.result import TrackResult

__all__ = [
    "TrackOptions",
    "Job",
    "run_job",
    "track_video",
    "add_track_options",
    "options_from_args",
    "write_json_atomic",
    "one_line",
    "MAX_PARTICLES",
    "OUTPUT_FILES",
]

#: Seconds between two frame-progress reports of one video.
REPORT_EVERY_S = 0.5
#: Most particles per video (as ``torchballet track --particles``).
MAX_PARTICLES = 1_000_000
_SEARCHES = ("model", "image")
_DYNAMICS = ("mixture", "constant_velocity")

#: Every file ``track`` (and each video of ``track-many``) may write into its folder:
#: the data, then :data:`torchballet.report.html.REPORT_FILES` (written out here so
#: that building the parser imports no plotting; a test keeps the two equal).
OUTPUT_FILES = (
    "track.npz",
    "track.json",
    "report.html",
    "overlay.webm",
    "overlay.mp4",
    "overlay.avi",
    "overlay_frames.png",
    "primitive_probs.png",
    "confidence.png",
    "segments.png",
    "primitives.png",
)


@dataclass(frozen=True)
class TrackOptions:
    """How each video is tracked: the options of ``torchballet track``.

    Attributes:
        n_particles: ``P`` (``--particles``), 1 to 1,000,000.
        dynamics: ``"mixture"`` or ``"constant_velocity"`` (``--dynamics``).
        yaw_degrees: camera yaw, degrees (``--yaw``; 0 = frontal).
        distortion: use the distortion factor (``not --no-distortion``).
        hand_weight: weight of the hands' colour term (``--hand-weight``; 0 drops it:
            for clothes with hand-coloured parts, see the README).
        search: ``"model"`` (the mixture's own proposals) or ``"image"``
            (:meth:`~torchballet.track.MixtureConfig.image_search`: the free mode and
            re-draws by the frame's likelihood; mixture dynamics only; ``--search``).
        seed: the tracker's seed (``--seed``), the same for every video (each video
            has its own tracker, so its result does not depend on the others).
        fps: frame rate of the overlay video (``--fps``); ``None`` keeps the video's.
        report: write ``report.html`` and its figures (``not --no-report``).
    """

    n_particles: int = 512
    dynamics: str = "mixture"
    yaw_degrees: float = 0.0
    distortion: bool = True
    hand_weight: float = 2.0
    search: str = "model"
    seed: int = 0
    fps: float | None = None
    report: bool = True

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
        hw = self.hand_weight
        if isinstance(hw, bool) or not isinstance(hw, (int, float)) or not (
            math.isfinite(hw) and hw >= 0
        ):
            raise ConfigError(f"hand_weight must be a finite number >= 0, got {hw!r}")
        if self.search not in _SEARCHES:
            raise ConfigError(f"unknown search {self.search!r}; valid: {', '.join(_SEARCHES)}")
        if self.search == "image" and self.dynamics != "mixture":
            raise ConfigError("search 'image' re-draws the mixture's arms: it needs dynamics "
                              f"'mixture', got {self.dynamics!r}")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
            raise ConfigError(f"seed must be an int in [0, 2**63), got {s!r}")
        if self.fps is not None and not (math.isfinite(self.fps) and self.fps > 0):
            raise ConfigError(f"fps must be a positive number, got {self.fps}")
        if not isinstance(self.report, bool):
            raise ConfigError(f"report must be True or False, got {self.report!r}")


def add_track_options(parser: argparse.ArgumentParser, *, many: bool = False) -> None:
    """Add the options of :class:`TrackOptions` to ``track`` or (``many``) ``track-many``."""
    from torchballet.commands import _io

    each = "each video's " if many else ""
    parser.add_argument(
        "--particles",
        type=_io.int_at_least(1, MAX_PARTICLES),
        default=512,
        help="particles (default 512)",
    )
    parser.add_argument(
        "--dynamics",
        choices=_DYNAMICS,
        default="mixture",
        help="particle dynamics (default mixture: the learned primitives)",
    )
    parser.add_argument(
        "--yaw", type=_io.finite_float, default=0.0, help="camera yaw in degrees (0 = frontal)"
    )
    parser.add_argument("--no-distortion", action="store_true", help="drop the distortion factor")
    parser.add_argument(
        "--hand-weight",
        type=_io.non_negative_float,
        default=2.0,
        help="weight of the hands' colour term (default 2; 0 drops it, e.g. for clothes "
        "with skin- or glove-coloured parts)",
    )
    parser.add_argument(
        "--search",
        choices=_SEARCHES,
        default="model",
        help="model: the learned mixture's proposals (default); image: also re-draw arms by "
        "the frame's likelihood (better with distinct hands or gloves, 0.75x the speed)",
    )
    parser.add_argument(
        "--seed", type=_io.seed_int, default=0, help="seed of the tracker (default 0)"
    )
    parser.add_argument(
        "--fps",
        type=_io.positive_float,
        default=None,
        help=f"frame rate of {each}overlay video (default: the video's)",
    )
    parser.add_argument(
        "--no-report",
        action="store_true",
        help=f"do not write {each}report.html and its figures",
    )


def options_from_args(args: argparse.Namespace) -> TrackOptions:
    """The :class:`TrackOptions` of parsed :func:`add_track_options` arguments."""
    return TrackOptions(
        n_particles=args.particles,
        dynamics=args.dynamics,
        yaw_degrees=args.yaw,
        distortion=not args.no_distortion,
        hand_weight=args.hand_weight,
        search=args.search,
        seed=args.seed,
        fps=args.fps,
        report=not args.no_report,
    )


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


def track_video(
    folder: Path,
    video: VideoSource,
    model: MotionModel,
    init: torch.Tensor,
    camera: Camera,
    body: ArmBody,
    options: TrackOptions,
    *,
    source: str,
    init_info: dict[str, Any],
    tracked_frames: Iterable[torch.Tensor] | None = None,
    progress: bool | None = False,
) -> tuple[TrackResult, list[str]]:
    """Track one video and write what ``torchballet track`` writes into ``folder``.

    Writes ``track.npz`` and ``track.json``
    (:meth:`~torchballet.track.result.TrackResult.save`, with the options as keys),
    then, reading the video again, either the HTML report
    (:func:`~torchballet.report.html.write_html_report`: the overlay video, the
    figures and ``report.html``) or, with ``options.report`` false, only the overlay
    video and ``primitive_probs.png``.

    Args:
        folder: the (staged, empty) output folder.
        video: the video, read once to track and once to draw.
        model: the motion model.
        init: the first frame's angles, radians, :math:`(A, J)`.
        camera: the video's camera.
        body: the body model.
        options: how to track.
        source: the video as the user named it (``track.json``'s ``"video"``).
        init_info: how the first pose was found (``track.json``'s ``"init"``).
        tracked_frames: the frames to track (default ``video``; ``track-many`` wraps
            it to report progress).
        progress: the tracker's progress bar (``None``: when a terminal shows it).

    Returns:
        the result and the names of the files written.
    """
    from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
    from torchballet.report.html import write_html_report
    from torchballet.report.track_figures import display_names, frame_labels, plot_primitive_probs
    from torchballet.report.video import write_overlay_video
    from torchballet.track.mixture_config import MixtureConfig
    from torchballet.track.tracker import Tracker

    o = options
    lik = ImageLikelihood(
        body, camera, ImageLikelihoodConfig(distortion=o.distortion, hand_weight=o.hand_weight)
    )
    mixture = MixtureConfig.image_search() if o.search == "image" else None
    tracker = Tracker(model, lik, n_particles=o.n_particles, dynamics=o.dynamics, seed=o.seed,
                      mixture_config=mixture)
    names = display_names(model, body)
    res = tracker.track(video if tracked_frames is None else tracked_frames, init,
                        progress=progress)
    from torchballet.commands.init import camera_to_dict

    metadata = {
        "video": source,
        "camera": camera_to_dict(camera, (video.height, video.width)),
        "dynamics": o.dynamics,
        "particles": o.n_particles,
        "yaw_degrees": o.yaw_degrees,
        "init": init_info,
        "distortion": o.distortion,
        "hand_weight": o.hand_weight,
        "search": o.search,
        "seed": o.seed,
    }
    res.save(folder, primitive_names=names, fps=video.fps, metadata=metadata)
    fps = o.fps or video.fps
    where = str(video.path)
    if o.report:
        how = "given (--init)" if init_info.get("method") == "file" else (
            f"found automatically, score {init_info.get('score', float('nan')):.2f}"
            + (" (low: check it)" if init_info.get("low_score") else ""))
        write_html_report(
            folder, video, res, model, body, camera, fps=fps, names=names,
            n_particles=o.n_particles, source=where, title=f"torchballet track: {source}",
            data_files=[("track.npz", "the per-frame arrays (angles, keypoints, primitive "
                                      "probabilities, confidence, ESS)"),
                        ("track.json", "the same as JSON with the segments and the options; "
                                       "the README's \"Output files\" says what each key holds")],
            details={"video": source, "dynamics": o.dynamics, "search": o.search,
                     "first pose": how, "distortion factor": "on" if o.distortion else "off",
                     "hands' colour term": f"weight {o.hand_weight:g}" if o.hand_weight
                     else "off", "seed": o.seed})
    else:
        conf = None if res.confidence is None else res.confidence[0]
        write_overlay_video(folder, video, res.angles[0], body, camera, fps=fps,
                            labels=frame_labels(res, names), confidence=conf, source=where)
        if res.primitive_probs is not None:
            free = None if res.free_probs is None else res.free_probs[0]
            plot_primitive_probs(folder / "primitive_probs.png", res.primitive_probs[0], names,
                                 free_probs=free, fps=fps)
    return res, sorted(p.name for p in folder.iterdir())


def _track_one(job: Job, model: MotionModel) -> int:
    """Track one video of ``track-many`` as ``torchballet track`` does; returns its frames."""
    from torchballet.body import ArmBody, Camera
    from torchballet.commands import _io
    from torchballet.commands._video import open_video

    o = job.options
    video_path = _io.input_path(job.video, "VIDEO")
    plan = _io.OutputPlan("track-many", overwrite=job.overwrite)
    out = plan.folder(job.folder, OUTPUT_FILES, "out_dir")
    video = open_video(video_path)
    init = torch.tensor(job.init, dtype=torch.float32)
    body = ArmBody()
    camera = Camera.fit_to_image(body, video.height, video.width, yaw=math.radians(o.yaw_degrees))
    report = _reporter(job, len(video) if isinstance(video, Sized) else None)
    with plan.staged() as staged:
        # track_many always has the pose (as track --init)
        res, _ = track_video(staged[out], video, model, init, camera, body, o, source=job.video,
                             init_info={"method": "file"},
                             tracked_frames=_Reporting(video, report))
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
