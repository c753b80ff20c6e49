"""``torchballet track VIDEO --model model.pt [--init ANGLES.json]``: track both arms in a video.

Writes into ``--out`` (a folder written as a unit: it appears complete or not at all)
the files the README's "Output files" lists: ``track.npz`` and ``track.json``
(posterior-mean angles, keypoints, primitive probabilities, confidence, segments,
ESS, degenerate frames), the overlay video (``overlay.webm``: the model on the frames
beside a top view, with each arm's primitive and confidence), ``primitive_probs.png``
(the paper's Fig. 6) and, unless ``--no-report``, ``report.html`` with its other
figures (:func:`torchballet.report.html.write_html_report`). The video is read frame
by frame, twice (to track, then to draw), so memory does not grow with its length.
An existing ``--out`` is replaced only with ``--overwrite``, and only when it holds
nothing but these files. ``track-many`` writes the same per video through the same
function, :func:`torchballet.commands._track_job.track_video`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.commands import _io
from torchballet.commands._track_job import (
    MAX_PARTICLES,
    OUTPUT_FILES,
    add_track_options,
    options_from_args,
    track_video,
)
from torchballet.errors import ParseError

__all__ = ["register", "run", "load_init_angles", "OUTPUT_FILES", "MAX_PARTICLES"]

#: Largest ``--init`` file read (a pose is a few hundred bytes).
MAX_INIT_BYTES = 1 << 20
#: Largest magnitude of an initial angle, radians; beyond it the file is probably in degrees.
MAX_INIT_RADIANS = 2 * math.pi


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``track`` subcommand to ``subparsers`` (sets ``func`` to :func:`run`)."""
    p = subparsers.add_parser(
        "track",
        help="track both arms in a video with a learned motion model",
        description="Track both arms of a dancer in VIDEO with the CONDENSATION tracker.",
    )
    p.add_argument("video", help="video file, folder of images, or one image")
    p.add_argument("--model", required=True, help="model file written by `torchballet learn`")
    p.add_argument(
        "--init",
        default=None,
        help="JSON with the first frame's pose: [[4 right-arm angles], [4 left-arm]] in "
        'radians, or {"angles": [[...], [...]], "units": "deg"} (init.json of '
        "`torchballet init`); without it the pose is found automatically",
    )
    p.add_argument(
        "--camera",
        default=None,
        help="camera.json of `torchballet init`; without it the camera is found "
        "automatically (no --init) or framed to the image (--init)",
    )
    p.add_argument("--out", default="track-out", help="output folder (default ./track-out)")
    add_track_options(p)
    p.add_argument("--overwrite", action="store_true", help="replace a previous run's --out")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)
    return p


def _strict_numbers(data: Any) -> bool:
    """True when ``data`` is a 2 x 4 nested list of ints and floats (no bools, strings)."""
    return (
        isinstance(data, list)
        and len(data) == 2
        and all(
            isinstance(arm, list)
            and len(arm) == 4
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in arm)
            for arm in data
        )
    )


def load_init_angles(path: str | Path) -> torch.Tensor:
    """Read the initial pose from a JSON file.

    Args:
        path: a JSON file (UTF-8, a byte-order mark allowed) holding
            ``[[rx, ry, rz, elbow], [rx, ry, rz, elbow]]`` (right arm, then the mirrored
            left arm, radians), or an object ``{"angles": ..., "units": "rad" | "deg"}``.

    Returns:
        angles with shape :math:`(A=2, J=4)` (radians), each within ``+-2 pi``.

    Raises:
        ParseError: when the file is missing, a folder, unreadable, larger than 1 MiB,
            not UTF-8, not JSON, not a 2 x 4 array of numbers, has unknown keys or units,
            or holds an angle that is not finite or beyond ``+-2 pi`` radians.
    """
    p = Path(path)
    src = str(p)
    if not p.exists():
        raise ParseError("init file not found", path=src)
    if not p.is_file():
        raise ParseError("init file is a folder or not a regular file", path=src)
    if p.stat().st_size > MAX_INIT_BYTES:
        raise ParseError(f"init file is larger than {MAX_INIT_BYTES} bytes; not a pose", path=src)
    with _io.reading(p):
        text = p.read_bytes().decode("utf-8-sig")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParseError(f"not valid JSON: {exc.msg}", path=src, line=exc.lineno) from None
    except RecursionError:
        raise ParseError("not valid JSON: nested too deeply", path=src) from None
    units = "rad"
    if isinstance(data, dict):
        unknown = sorted(set(data) - {"angles", "units"})
        if unknown:
            raise ParseError(
                f'unknown key(s) {", ".join(map(repr, unknown))}; expected "angles" and '
                f'optionally "units"',
                path=src,
            )
        if "angles" not in data:
            raise ParseError('the object has no "angles" key', path=src)
        units = data.get("units", "rad")
        if units not in ("rad", "deg"):
            raise ParseError(f'units must be "rad" or "deg", got {units!r}', path=src)
        data = data["angles"]
    if not _strict_numbers(data):
        shape = np.shape(data) if isinstance(data, list) else type(data).__name__
        raise ParseError(
            "angles must be a 2 x 4 array of numbers (right arm, left arm; rx ry rz elbow), "
            f"got {shape}",
            path=src,
        )
    try:
        arr = np.asarray(data, dtype=np.float64)
    except OverflowError:
        raise ParseError("an angle is too large", path=src) from None
    if not np.isfinite(arr).all():
        raise ParseError("angles must be finite numbers", path=src)
    if units == "deg":
        arr = np.radians(arr)
    if np.abs(arr).max() > MAX_INIT_RADIANS:
        hint = ' (degrees? add "units": "deg")' if units == "rad" else ""
        raise ParseError(
            f"an angle is beyond +-2 pi radians: {float(np.abs(arr).max()):.4g}{hint}", path=src
        )
    return torch.as_tensor(arr, dtype=torch.float32)


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet track`` with parsed arguments; returns the exit code.

    Every user mistake is one line on stderr and exit code 2
    (:func:`~torchballet.commands._io.run_command`).
    """
    return _io.run_command("track", _run, args)


def _run(args: argparse.Namespace) -> int:
    from torchballet.body import ArmBody, Camera
    from torchballet.commands._video import open_video
    from torchballet.learn.model import MotionModel

    # 1. Check every path and the output target before any work.
    video_path = _io.input_path(args.video, "VIDEO")
    model_path = _io.input_file(args.model, "--model")
    init_path = None if args.init is None else _io.input_file(args.init, "--init")
    camera_path = None if args.camera is None else _io.input_file(args.camera, "--camera")
    plan = _io.OutputPlan("track", overwrite=args.overwrite)
    out = plan.folder(args.out, OUTPUT_FILES, "--out")
    # 2. Parse the inputs (cheap): the pose, the model, the video's first frame.
    init = None if init_path is None else load_init_angles(init_path)
    with _io.reading(model_path):
        model = _io.load_quietly(lambda: MotionModel.load(model_path))
    video = open_video(video_path)
    body = ArmBody()
    camera = None
    if camera_path is not None:
        from torchballet.commands.init import read_camera_json

        camera = read_camera_json(camera_path)
    init_info: dict[str, object] = {"method": "file" if init is not None else "auto"}
    if init is None:
        # No pose given: find the camera (unless given) and the first pose (issue 12).
        from torchballet.initialize import initialize

        first = next(iter(video))
        found = initialize(first, model, body, camera=camera, yaw=math.radians(args.yaw))
        init, camera = found.angles, found.camera
        init_info.update(score=round(float(found.score), 4), low_score=bool(found.low_score))
        if found.low_score:
            print(
                f"torchballet track: warning: the automatic first pose fits poorly (score "
                f"{found.score:.2f}); check it with `torchballet init` and pass --init",
                file=sys.stderr,
            )
    if camera is None:
        camera = Camera.fit_to_image(body, video.height, video.width, yaw=math.radians(args.yaw))
    options = options_from_args(args)
    # 3. Track and write, all into a temporary folder that becomes --out when complete.
    with plan.staged() as staged:
        res, written = track_video(
            staged[out], video, model, init, camera, body, options, source=str(args.video),
            init_info=init_info, progress=False if args.no_progress else None)
    print(f"tracked {res.n_frames} frames; wrote {', '.join(str(out / f) for f in written)}")
    if options.report:
        print(f"report: {out / 'report.html'}")
    return 0
