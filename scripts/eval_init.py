"""Automatic initialisation on rendered videos with the camera off the default framing.

Prints JSON: per case the drawn and found camera, the first frame's elbow/wrist error
(% of arm length) of the initialisation and of the baseline (default framing, the
model's most likely first pose), and the tracking error from the initialisation, the
baseline and the truth (oracle) over ``--frames`` frames; then a summary.

    python scripts/eval_init.py --data synthetic --cases 8 --methods auto oracle
    python scripts/eval_init.py --data cmu --cases 6 --methods auto oracle   # ../shared/data/cmu
    python scripts/eval_init.py --data cmu --style alt --no-track

``synthetic``: the model is learned on synthetic ballet seeds 0-9, the test clips are
held-out seeds 1000+; ``cmu``: learned on CMU 05_02-05_06, tested on 05_07, 05_08 and
86_01 (another subject). Each case starts at a random frame of its clip.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from torchballet.evaluate.init_eval import InitEvalConfig, evaluate_init, study_clips, summarise
from torchballet.evaluate.tracking import default_cache_dir

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", choices=("synthetic", "cmu"), default="synthetic")
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--particles", type=int, default=256)
    ap.add_argument("--style", choices=("default", "alt"), default="default")
    ap.add_argument("--methods", nargs="+", default=["auto", "baseline", "oracle"])
    ap.add_argument("--no-track", action="store_true", help="first frame only")
    ap.add_argument("--scale-range", type=float, nargs=2, default=(0.85, 1.2),
                    metavar=("LO", "HI"),
                    help="camera scales relative to the default framing (0.5 0.7: whole body)")
    ap.add_argument("--no-cache", action="store_true", help="learn the model afresh")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    found = study_clips(args.data, args.cases, args.frames,
                        torch.Generator().manual_seed(10_000 + args.seed), cmu_dir=args.cmu,
                        seed=args.seed, cache=None if args.no_cache else default_cache_dir())
    if found is None:
        print(json.dumps({"skipped": f"CMU samples not found at {args.cmu}"}))
        return
    model, clips, names = found
    print(f"model: {model.n_primitives} primitives", file=sys.stderr)
    cfg = InitEvalConfig(frames=args.frames, particles=args.particles, style=args.style,
                         track=not args.no_track, methods=tuple(args.methods),
                         scale_range=tuple(args.scale_range))
    rows = evaluate_init(model, clips, cfg, seed=args.seed, names=names)
    settings = {k: v for k, v in vars(cfg).items() if k != "init"}
    out = {"data": args.data, "seed": args.seed, "config": settings,
           "summary": summarise(rows, cfg), "rows": rows,
           "wall_s": round(time.perf_counter() - t0, 1)}
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)


if __name__ == "__main__":
    main()
