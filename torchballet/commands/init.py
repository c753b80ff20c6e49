"""``torchballet init VIDEO --model M.pt --out DIR``: the first pose and the camera, automatically.

Finds the dancer in one frame of ``VIDEO`` (the first unless ``--frame``) with
:func:`torchballet.initialize.initialize`, or fits the 2-D keypoints a user
clicked (``--keypoints kp.json``) with
:func:`~torchballet.initialize.initialize_from_keypoints`, and writes into
``--out``:

* ``init.json``: ``{"angles": [[4 right-arm], [4 left-arm]], "units": "rad"}``, the
  package's convention (arm 0 right, arm 1 left mirrored; shoulder rx, ry, rz,
  elbow), exactly what ``torchballet track --init`` reads;
* ``init_fit.json``: how the pose was found: ``frame``, ``method`` (``"auto"`` or
  ``"keypoints"``), ``score`` in ``[0, 1]``, ``low_score``, ``keypoints`` (shoulder,
  elbow, wrist pixels per arm) and ``terms`` (the fit's parts);
* ``camera.json``: ``{"scale": pixels per metre, "center": [cx, cy] pixels of the
  neck base, "yaw_degrees", "image_size": [H, W]}`` (:func:`read_camera_json`);
* ``init.png``: the frame with the fitted model drawn on it, to check by eye.

A fit whose score is below the threshold is still written, with a warning on stderr
naming the file to check; no dancer at all is an error (exit code 2).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.body.camera import Camera
from torchballet.commands import _io
from torchballet.errors import ParseError

__all__ = [
    "register",
    "run",
    "OUTPUT_FILES",
    "camera_to_dict",
    "read_camera_json",
    "read_keypoints_json",
]

#: The files ``init`` writes into ``--out``.
OUTPUT_FILES = ("init.json", "init_fit.json", "camera.json", "init.png")
#: Largest keypoint or camera file read (a few numbers).
MAX_JSON_BYTES = 100_000
_JOINTS = ("shoulder", "elbow", "wrist")
_ARMS = ("right", "left")


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``init`` subcommand to ``subparsers`` (sets ``func`` to :func:`run`)."""
    p = subparsers.add_parser(
        "init",
        help="find the first frame's pose and the camera (init.json, camera.json)",
        description=(
            "Find the dancer's camera (scale, centre) and first pose in a video, "
            "automatically or from clicked 2-D keypoints; writes init.json and "
            "camera.json for `torchballet track` and init.png to check them."
        ),
    )
    p.add_argument("video", help="video file, folder of images, or one image")
    p.add_argument("--model", required=True, help="model file written by `torchballet learn`")
    p.add_argument("--out", default="init-out", help="output folder (default ./init-out)")
    p.add_argument(
        "--keypoints",
        default=None,
        help='JSON with pixel positions {"right": {"shoulder": [u, v], "elbow": [u, v], '
        '"wrist": [u, v]}, "left": {...}} (the dancer\'s right and left), or a 2 x 3 x 2 '
        "array; fitted by inverse kinematics instead of the automatic search",
    )
    p.add_argument(
        "--frame", type=_io.int_at_least(0), default=0, help="frame to initialise on (default 0)"
    )
    p.add_argument(
        "--yaw", type=_io.finite_float, default=0.0, help="camera yaw in degrees (0 = frontal)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.set_defaults(func=run)
    return p


def camera_to_dict(camera: Camera, image_size: tuple[int, int]) -> dict[str, Any]:
    """``camera.json`` content for a camera of an ``(H, W)`` video."""
    return {
        "scale": camera.scale,
        "center": [camera.center[0], camera.center[1]],
        "yaw_degrees": math.degrees(camera.yaw),
        "image_size": [int(image_size[0]), int(image_size[1])],
        "units": {"scale": "pixels per metre", "center": "pixels (u right, v down)"},
    }


def _read_json(path: str | Path, what: str) -> Any:
    p = _io.input_file(path, what)
    if p.stat().st_size > MAX_JSON_BYTES:
        raise ParseError(f"larger than {MAX_JSON_BYTES} bytes; not a {what} file", path=str(p))
    with _io.reading(p):
        text = p.read_text()
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParseError(f"not valid JSON: {exc.msg}", path=str(p), line=exc.lineno) from None


def read_camera_json(path: str | Path) -> Camera:
    """Read a ``camera.json`` written by ``torchballet init`` (or by hand).

    Args:
        path: the file: ``{"scale": s, "center": [cx, cy], "yaw_degrees": d}``.

    Returns:
        the camera.

    Raises:
        ParseError: missing file, not JSON, missing or non-finite fields.
    """
    data = _read_json(path, "camera")
    if not isinstance(data, dict):
        raise ParseError('must be an object {"scale": ..., "center": [cx, cy]}', path=str(path))
    try:
        scale = float(data["scale"])
        cx, cy = (float(v) for v in data["center"])
        yaw = math.radians(float(data.get("yaw_degrees", 0.0)))
    except (KeyError, TypeError, ValueError):
        raise ParseError(
            'needs "scale" (a number) and "center" ([cx, cy] numbers); "yaw_degrees" optional',
            path=str(path),
        ) from None
    if not all(math.isfinite(v) for v in (scale, cx, cy, yaw)) or scale <= 0:
        raise ParseError(f"scale must be > 0 and all values finite, got {data!r}", path=str(path))
    return Camera(scale=scale, center=(cx, cy), yaw=yaw)


def read_keypoints_json(path: str | Path) -> torch.Tensor:
    """Read 2-D shoulder, elbow and wrist pixels of both arms.

    Args:
        path: a JSON file holding ``{"right": {"shoulder": [u, v], "elbow": [u, v],
            "wrist": [u, v]}, "left": {...}}`` (the dancer's own right and left: on a
            frontal view her right arm is on the image's left) or the array
            ``[[[u, v] x 3], [[u, v] x 3]]``, right arm first.

    Returns:
        pixels with shape :math:`(A=2, 3, 2)`.

    Raises:
        ParseError: missing file, not JSON, missing joints or non-finite numbers.
    """
    data = _read_json(path, "keypoints")
    if isinstance(data, dict):
        try:
            data = [[data[arm][j] for j in _JOINTS] for arm in _ARMS]
        except (KeyError, TypeError):
            raise ParseError(
                'needs "right" and "left", each with "shoulder", "elbow" and "wrist" as '
                "[u, v] pixels",
                path=str(path),
            ) from None
    try:
        arr = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParseError("keypoints must be numbers", path=str(path)) from None
    if arr.shape != (2, 3, 2):
        raise ParseError(
            f"keypoints must be 2 arms x 3 joints (shoulder, elbow, wrist) x (u, v), got "
            f"shape {arr.shape}",
            path=str(path),
        )
    if not np.isfinite(arr).all():
        raise ParseError("keypoints must be finite numbers", path=str(path))
    return torch.as_tensor(arr, dtype=torch.float32)


def _frame(video: Path, index: int) -> tuple[torch.Tensor, int]:
    """Frame ``index`` of the video ``(3, H, W)`` and the number of frames read."""
    from torchballet.data.video import iter_frames

    n = 0
    for n, frame in enumerate(iter_frames(video)):
        if n == index:
            return frame, n + 1
    raise ParseError(f"--frame {index} asked, but the video has only {n + 1} frames",
                     path=str(video))


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet init`` with parsed arguments; returns the exit code."""
    import sys

    from torchballet.body import ArmBody
    from torchballet.initialize import initialize, initialize_from_keypoints
    from torchballet.learn.model import MotionModel
    from torchballet.render.io import write_image
    from torchballet.render.overlay import draw_overlay

    plan = _io.OutputPlan("init", overwrite=args.overwrite)
    out = plan.folder(args.out, OUTPUT_FILES, "--out")
    video = _io.input_path(args.video, "VIDEO")
    model_path = _io.input_file(args.model, "--model")
    keypoints = read_keypoints_json(args.keypoints) if args.keypoints else None
    model = _io.load_quietly(lambda: MotionModel.load(model_path))
    frame, _ = _frame(video, args.frame)
    h, w = int(frame.shape[1]), int(frame.shape[2])
    body = ArmBody()
    yaw = math.radians(args.yaw)
    if keypoints is None:
        init = initialize(frame, model, body, yaw=yaw)
        method = "auto"
    else:
        init = initialize_from_keypoints(keypoints, body, (h, w), yaw=yaw, model=model)
        method = "keypoints"
    fit = {"frame": args.frame, "method": method, "video": str(video), **init.to_dict()}
    pose = {"angles": fit.pop("angles"), "units": fit.pop("units")}
    overlay = draw_overlay(frame[None], init.angles, body, init.camera)[0]
    with plan.staged() as staged:
        d = staged[out]
        (d / "init.json").write_text(json.dumps(pose, indent=1))
        (d / "init_fit.json").write_text(json.dumps(fit, indent=1))
        (d / "camera.json").write_text(json.dumps(camera_to_dict(init.camera, (h, w)), indent=1))
        write_image(d / "init.png", overlay)
    print(f"initialised on frame {args.frame} ({method}): score {init.score:.2f}; wrote "
          f"{', '.join(str(out / f) for f in OUTPUT_FILES)}")
    if init.low_score:
        print(
            f"torchballet init: warning: low score {init.score:.2f} (the fit may be wrong); "
            f"check {out / 'init.png'} and correct {out / 'init.json'} or give --keypoints",
            file=sys.stderr,
        )
    return 0
