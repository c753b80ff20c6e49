"""Automatic initialisation on rendered videos with the camera off the default framing.

Prints JSON: per case the drawn and found camera, the first frame's elbow/wrist error
(% of arm length) of the initialisation and of the baseline (default framing, the
model's most likely first pose), and the tracking error from the initialisation, the
baseline and the truth (oracle) over ``--frames`` frames; then a summary.

    python scripts/eval_init.py --data synthetic --cases 8
    python scripts/eval_init.py --data cmu --cases 6          # needs ../shared/data/cmu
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

from torchballet.evaluate.init_eval import InitEvalConfig, evaluate_init, summarise

REPO = Path(__file__).resolve().parents[1]


def _clips(args: argparse.Namespace, gen: torch.Generator) -> tuple[object, list, list]:
    from torchballet.data import load_amc, synthetic_ballet
    from torchballet.learn import fit_clips

    need = args.frames + 1
    if args.data == "synthetic":
        model = fit_clips(synthetic_ballet(n_sequences=10, fps=25.0, seed=0))
        pool = [(f"ballet_{1000 + i}", c.angles)
                for i, c in enumerate(synthetic_ballet(n_sequences=args.cases, fps=25.0,
                                                       seed=1000 + args.seed))]
    else:
        cmu = Path(args.cmu)
        if not (cmu / "05.asf").is_file():
            return None, [], []
        train = ["05_02", "05_03", "05_04", "05_05", "05_06"]
        model = fit_clips([load_amc(cmu / "05.asf", cmu / f"{t}.amc").resample(25.0)
                           for t in train])
        trials = ["05_07", "05_08", "86_01"]
        loaded = [(t, load_amc(cmu / f"{t.split('_')[0]}.asf", cmu / f"{t}.amc")
                   .resample(25.0).angles) for t in trials]
        pool = [loaded[i % len(loaded)] for i in range(args.cases)]
    names, clips = [], []
    for name, angles in pool[: args.cases]:
        t0 = int(torch.randint(0, max(1, angles.shape[0] - need), (1,), generator=gen))
        names.append(f"{name}@{t0}")
        clips.append(angles[t0 : t0 + args.frames])
    return model, clips, names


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
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    gen = torch.Generator().manual_seed(10_000 + args.seed)
    t0 = time.perf_counter()
    model, clips, names = _clips(args, gen)
    if model is None:
        print(json.dumps({"skipped": f"CMU samples not found at {args.cmu}"}))
        return
    print(f"model: {model.n_primitives} primitives ({time.perf_counter() - t0:.0f} s)",
          file=sys.stderr)
    cfg = InitEvalConfig(frames=args.frames, particles=args.particles, style=args.style,
                         track=not args.no_track, methods=tuple(args.methods))
    rows = evaluate_init(model, clips, cfg, seed=args.seed, names=names)
    for r in rows:
        print(r, file=sys.stderr)
    out = {"data": args.data, "style": args.style, "seed": args.seed, "frames": args.frames,
           "particles": args.particles, "scale_range": list(cfg.scale_range),
           "max_shift_px": cfg.max_shift, "summary": summarise(rows, cfg), "rows": rows,
           "wall_s": round(time.perf_counter() - t0, 1)}
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)


if __name__ == "__main__":
    main()
