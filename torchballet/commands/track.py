"""``torchballet track VIDEO --model model.pt --init ANGLES.json``: track both arms in a video.

Writes into ``--out``: ``track.npz`` and ``track.json`` (posterior-mean angles,
keypoints, primitive probabilities, segments, ESS, degenerate frames), ``overlay.mp4``
(the projected model on the frames beside a top-view stick figure, when the overlay
renderer is available) and ``primitive_probs.png`` (the paper's Fig. 6). Existing
outputs are never replaced without ``--overwrite``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.errors import ConfigError, ParseError, TorchballetError

__all__ = ["register", "run", "load_init_angles", "OUTPUT_FILES"]

#: The files ``track`` writes into ``--out``.
OUTPUT_FILES = ("track.npz", "track.json", "overlay.mp4", "primitive_probs.png")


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
        required=True,
        help="JSON with the first frame's pose: [[4 right-arm angles], [4 left-arm]] in "
        'radians, or {"angles": [[...], [...]], "units": "deg"}',
    )
    p.add_argument("--out", default="track-out", help="output folder (default ./track-out)")
    p.add_argument("--particles", type=int, default=512, help="particles (default 512)")
    p.add_argument(
        "--dynamics",
        choices=("mixture", "constant_velocity"),
        default="mixture",
        help="particle dynamics (default mixture: the learned primitives)",
    )
    p.add_argument("--yaw", type=float, default=0.0, help="camera yaw in degrees (0 = frontal)")
    p.add_argument("--no-distortion", action="store_true", help="drop the distortion factor")
    p.add_argument("--seed", type=int, default=0, help="seed of the tracker (default 0)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of overlay.mp4")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)
    return p


def load_init_angles(path: str | Path) -> torch.Tensor:
    """Read the initial pose from a JSON file.

    Args:
        path: a JSON file holding ``[[rx, ry, rz, elbow], [rx, ry, rz, elbow]]`` (right
            arm, then the mirrored left arm, radians), or an object
            ``{"angles": ..., "units": "rad" | "deg"}``.

    Returns:
        angles with shape :math:`(A=2, J=4)` (radians).

    Raises:
        ParseError: when the file is missing, not JSON, or not a 2 x 4 array of numbers.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise ParseError("init file not found", path=str(p)) from None
    except json.JSONDecodeError as exc:
        raise ParseError(f"not valid JSON: {exc.msg}", path=str(p), line=exc.lineno) from None
    units = "rad"
    if isinstance(data, dict):
        units = str(data.get("units", "rad"))
        data = data.get("angles")
    try:
        arr = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParseError("angles must be numbers", path=str(p)) from None
    if arr.shape != (2, 4):
        raise ParseError(
            f"angles must be a 2 x 4 array (right arm, left arm; rx ry rz elbow), got shape "
            f"{arr.shape}",
            path=str(p),
        )
    if not np.isfinite(arr).all():
        raise ParseError("angles must be finite numbers", path=str(p))
    if units not in ("rad", "deg"):
        raise ParseError(f'units must be "rad" or "deg", got {units!r}', path=str(p))
    if units == "deg":
        arr = np.radians(arr)
    return torch.as_tensor(arr, dtype=torch.float32)


def _plot_primitive_probs(path: Path, probs: torch.Tensor, names: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = probs.shape[-1]
    fig, axes = plt.subplots(2, 1, figsize=(10, 1.5 + 0.25 * k * 2), sharex=True)
    for arm, ax in enumerate(axes):
        ax.imshow(
            probs[:, arm].T.numpy(),
            aspect="auto",
            origin="lower",
            cmap="viridis",
            vmin=0.0,
            vmax=1.0,
            interpolation="nearest",
        )
        ax.set_yticks(range(k))
        ax.set_yticklabels(names, fontsize=6)
        ax.set_ylabel(("right", "left")[arm] + " arm")
    axes[0].set_title("share of particles per primitive (Fig. 6)")
    axes[-1].set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _write_overlay(
    path: Path, frames: torch.Tensor, angles: torch.Tensor, body: Any, camera: Any, fps: float
) -> bool:
    """Overlay video beside a top view; ``False`` when the overlay renderer is missing."""
    try:
        from torchballet.render.io import write_video
        from torchballet.render.overlay import draw_overlay, top_view
    except ImportError:
        return False
    over = draw_overlay(frames, angles, body, camera)  # (T, 3, H, W)
    h = int(over.shape[-2])
    top = top_view(angles, body, size=(h, h), camera_yaw=camera.yaw)
    write_video(path, torch.cat([over, top], dim=-1).clamp(0, 1), fps, overwrite=True)
    return True


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet track`` with parsed arguments; returns the exit code."""
    try:
        return _run(args)
    except TorchballetError as exc:
        print(f"torchballet track: error: {exc}")
        return 2


def _run(args: argparse.Namespace) -> int:
    from torchballet.body import ArmBody, Camera
    from torchballet.learn.model import MotionModel
    from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
    from torchballet.render.io import read_video
    from torchballet.track import Tracker

    out = Path(args.out)
    existing = [f for f in OUTPUT_FILES if (out / f).exists()]
    if existing and not args.overwrite:
        raise ConfigError(
            f"{out} already holds {', '.join(existing)}; pass --overwrite to replace them "
            f"or choose another --out"
        )
    if args.particles < 1:
        raise ConfigError(f"--particles must be >= 1, got {args.particles}")
    init = load_init_angles(args.init)
    model = MotionModel.load(args.model)
    frames, fps = read_video(args.video)
    t, _, h, w = frames.shape
    body = ArmBody()
    camera = Camera.fit_to_image(body, h, w, yaw=math.radians(args.yaw))
    lik = ImageLikelihood(body, camera, ImageLikelihoodConfig(distortion=not args.no_distortion))
    tracker = Tracker(
        model, lik, n_particles=args.particles, dynamics=args.dynamics, seed=args.seed
    )
    res = tracker.track(frames, init, progress=False if args.no_progress else None)
    out.mkdir(parents=True, exist_ok=True)

    arrays: dict[str, np.ndarray] = {
        "angles": res.angles[0].numpy(),
        "ess": res.ess[0].numpy(),
        "degenerate": res.degenerate[0].numpy(),
    }
    if res.keypoints is not None:
        arrays["keypoints"] = res.keypoints[0].numpy()
    if res.primitive_probs is not None:
        arrays["primitive_probs"] = res.primitive_probs[0].numpy()
    np.savez_compressed(out / "track.npz", **arrays)  # type: ignore[arg-type]
    names = [p.name for p in model.primitives]
    doc = {
        "video": str(args.video),
        "frames": t,
        "fps": fps,
        "dynamics": args.dynamics,
        "particles": args.particles,
        "yaw_degrees": args.yaw,
        "distortion": not args.no_distortion,
        "angles": res.angles[0].tolist(),
        "keypoints": None if res.keypoints is None else res.keypoints[0].tolist(),
        "primitives": names,
        "segments": [
            [{"start": s, "end": e, "primitive": k, "name": names[k]} for s, e, k in arm]
            for arm in res.segments[0]
        ],
        "log_evidence": float(res.log_evidence[0]),
        "degenerate_frames": res.degenerate[0].nonzero().flatten().tolist(),
    }
    (out / "track.json").write_text(json.dumps(doc, indent=1))
    written = ["track.npz", "track.json"]
    if _write_overlay(out / "overlay.mp4", frames, res.angles[0], body, camera, args.fps or fps):
        written.append("overlay.mp4")
    if res.primitive_probs is not None:
        _plot_primitive_probs(out / "primitive_probs.png", res.primitive_probs[0], names)
        written.append("primitive_probs.png")
    print(f"tracked {t} frames; wrote {', '.join(str(out / f) for f in written)}")
    return 0
