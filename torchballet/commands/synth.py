"""``torchballet synth``: new motion and video from a random walk on a learned model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``synth`` subcommand."""
    p = subparsers.add_parser(
        "synth", help="synthesise new motion and video by a random walk on a model"
    )
    p.add_argument("--model", required=True, help="a model file written by `torchballet learn`")
    p.add_argument("--frames", type=int, default=200, help="number of frames (default 200)")
    p.add_argument("--out", default="torchballet-synth", help="output folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--yaw", type=float, default=0.0, help="camera yaw in degrees (0 frontal, 45 side)"
    )
    p.add_argument("--coupled", action="store_true", help="both arms perform the same walk")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet synth``."""
    import math

    import numpy as np

    from torchballet.body import ArmBody, Camera
    from torchballet.errors import ConfigError
    from torchballet.learn import MotionModel
    from torchballet.render.io import write_video
    from torchballet.synth import synthesize_video

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    targets = [out / "angles.npz", out / "angles.json", out / "video.mp4"]
    existing = [str(t) for t in targets if t.exists()]
    if existing and not args.overwrite:
        raise ConfigError(
            f"would overwrite {', '.join(existing)}; pass --overwrite or another --out"
        )
    model = MotionModel.load(args.model)
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320, yaw=math.radians(args.yaw))
    res = synthesize_video(
        model, args.frames, body=body, camera=cam, seed=args.seed, coupled=args.coupled
    )
    np.savez(targets[0], angles=res.angles.numpy(), keypoints=res.keypoints.numpy(), fps=model.fps)
    targets[1].write_text(json.dumps({"fps": model.fps, "angles": res.angles.tolist()}))
    write_video(targets[2], res.frames, model.fps, overwrite=True)
    print(f"wrote {args.frames} frames of new motion to {out}")
    return 0
