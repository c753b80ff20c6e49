"""Real motion as video: CMU subject-05 dance rendered and tracked; prints JSON.

A model is learned on CMU trials 05_02 to 05_06 (``--train``; ``--leave-one-out``
learns each trial's model on the other 05 trials instead); the held-out trials
(``--trials``, e.g. 86_01 of another subject too) are rendered in the tuning world
(``--worlds`` adds others) and tracked with each preset and tracker seed by
``torchballet.evaluate.tracking.world_study``. ``summary``: per trial and preset the
mean over seeds and the range; ``rows``: per seed.

    python scripts/eval_cmu_video.py                 # needs ../shared/data/cmu
    python scripts/eval_cmu_video.py --frames 100 --particles 256
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from torchballet.evaluate.presets import PRESETS
from torchballet.evaluate.tracking import VIEWS, cmu_motions, default_cache_dir, world_study
from torchballet.evaluate.worlds import WORLDS

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--particles", type=int, default=512)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--methods", nargs="+", default=["mixture", "constant_velocity"],
                    choices=sorted(PRESETS), help="tracker presets")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="tracker seeds")
    ap.add_argument("--trials", nargs="+", default=["05_07", "05_08"], help="held-out trials")
    ap.add_argument("--train", nargs="+", default=["05_02", "05_03", "05_04", "05_05", "05_06"])
    ap.add_argument("--leave-one-out", action="store_true",
                    help="learn each trial's model on the other subject-05 trials")
    ap.add_argument("--worlds", nargs="+", choices=list(WORLDS), default=["studio"])
    ap.add_argument("--views", nargs="+", choices=list(VIEWS), default=["frontal"])
    ap.add_argument("--cache", default=str(default_cache_dir()), help="model cache ('' = none)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    if not (Path(args.cmu) / "05.asf").is_file():
        print(json.dumps({"skipped": f"CMU samples not found at {args.cmu}"}))
        return 0
    t0 = time.perf_counter()
    train = None if args.leave_one_out else args.train
    motions = cmu_motions(args.cmu, args.trials, args.frames, fps=args.fps, train=train,
                          cache=Path(args.cache) if args.cache else None)
    res = world_study(
        motions, worlds=args.worlds, views=args.views, presets=args.methods, seeds=args.seeds,
        n_particles=args.particles,
        baseline="constant_velocity" if "constant_velocity" in args.methods else None,
        log=lambda line: print(line, file=sys.stderr, flush=True),
    )
    out = {
        "train": "leave-one-trial-out" if train is None else train,
        "fps": args.fps,
        "primitives": {m.name: m.model.n_primitives for m in motions},
        "particles": args.particles,
        "summary": [{"trial": v["motion"].removeprefix("cmu_"), **v} for v in res["videos"]],
        "confidence": res["confidence"],
        "rows": [{"trial": r["motion"].removeprefix("cmu_"), **r} for r in res["runs"]],
        "seconds": round(time.perf_counter() - t0, 1),
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
