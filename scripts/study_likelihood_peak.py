"""Does the image likelihood peak at the true pose? Prints JSON.

A shell over ``torchballet.evaluate.likelihood_peak.peak_study`` (see its docstring):
in each world and view, each joint angle perturbed by -30..30 degrees on evenly
spaced frames of a synthetic ballet clip; the share of cases where the true pose
scores strictly higher (combined likelihood, edges alone, texture alone).

    .venv/bin/python scripts/study_likelihood_peak.py --out study-out
    .venv/bin/python scripts/study_likelihood_peak.py --worlds studio,alt_room,sketch
    .venv/bin/python scripts/study_likelihood_peak.py --quick
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from torchballet.evaluate.likelihood_peak import peak_study


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=16, help="frames studied per condition")
    ap.add_argument("--clip-frames", type=int, default=400,
                    help="length of the synthetic ballet clip the frames are spread over")
    ap.add_argument("--worlds", default="studio,alt_room", help="comma-separated world names")
    ap.add_argument("--yaws", default="0,45", help="camera yaws in degrees")
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--step", type=float, default=2.5, help="perturbation step (deg)")
    ap.add_argument("--out", type=Path, default=None, help="folder for the PNG plots")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (small tensors: 1 is fastest on a shared machine)")
    ap.add_argument("--quick", action="store_true", help="4 frames, step 5 deg, frontal only")
    args = ap.parse_args(argv)
    if args.quick:
        args.frames, args.step, args.yaws = 4, 5.0, "0"
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    report = peak_study(
        worlds=args.worlds.split(","),
        yaws_deg=[float(y) for y in args.yaws.split(",")],
        n_frames=args.frames,
        clip_frames=args.clip_frames,
        height=args.height,
        width=args.width,
        seed=args.seed,
        step_deg=args.step,
        out=args.out,
    )
    report["seconds"] = round(time.perf_counter() - t0, 1)
    json.dump(report, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
