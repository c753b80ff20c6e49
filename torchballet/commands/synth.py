"""``torchballet synth``: new motion and video from a random walk on a learned model.

Writes ``angles.npz``, ``angles.json`` and ``video.mp4`` into ``--out``, a folder
written as a unit (complete or not at all); an existing ``--out`` is replaced only with
``--overwrite`` and only when it holds nothing but these files.
"""

from __future__ import annotations

import argparse
import json

from torchballet.commands import _io

__all__ = ["register", "run", "OUTPUT_FILES", "MAX_FRAMES"]

#: The files ``synth`` writes into ``--out``.
OUTPUT_FILES = ("angles.npz", "angles.json", "video.mp4")
#: Most frames of one ``synth`` run: the renderer holds the whole video in memory
#: (about 0.9 MiB per 320 x 240 frame).
MAX_FRAMES = 10_000


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``synth`` subcommand."""
    p = subparsers.add_parser(
        "synth", help="synthesise new motion and video by a random walk on a model"
    )
    p.add_argument("--model", required=True, help="a model file written by `torchballet learn`")
    p.add_argument(
        "--frames",
        type=_io.int_at_least(1, MAX_FRAMES),
        default=200,
        help="number of frames (default 200)",
    )
    p.add_argument("--out", default="torchballet-synth", help="output folder")
    p.add_argument("--seed", type=_io.seed_int, default=0)
    p.add_argument(
        "--yaw",
        type=_io.finite_float,
        default=0.0,
        help="camera yaw in degrees (0 frontal, 45 side)",
    )
    p.add_argument("--coupled", action="store_true", help="both arms perform the same walk")
    p.add_argument("--overwrite", action="store_true", help="replace a previous run's --out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet synth``; returns the exit code (one stderr line and 2 on a mistake)."""
    return _io.run_command("synth", _run, args)


def _run(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from torchballet.body import ArmBody, Camera
    from torchballet.learn import MotionModel
    from torchballet.render.io import write_video
    from torchballet.synth import synthesize_video

    model_path = _io.input_file(args.model, "--model")
    plan = _io.OutputPlan("synth", overwrite=args.overwrite)
    out = plan.folder(args.out, OUTPUT_FILES, "--out")
    with _io.reading(model_path):
        model = _io.load_quietly(lambda: MotionModel.load(model_path))
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320, yaw=math.radians(args.yaw))
    with plan.staged() as staged:
        d = staged[out]
        res = synthesize_video(
            model, args.frames, body=body, camera=cam, seed=args.seed, coupled=args.coupled
        )
        with open(d / OUTPUT_FILES[0], "wb") as fh:
            np.savez(fh, angles=res.angles.numpy(), keypoints=res.keypoints.numpy(), fps=model.fps)
        (d / OUTPUT_FILES[1]).write_text(
            json.dumps({"fps": model.fps, "angles": res.angles.tolist()})
        )
        write_video(d / OUTPUT_FILES[2], res.frames, model.fps, overwrite=True)
    print(f"wrote {args.frames} frames of new motion to {out}")
    return 0
