"""Segmentation against human labels and a held-out synthetic family; prints JSON.

Runs in one process, on the same features, torchballet's behaviours and primitives
and the change-point library ruptures (Pelt, rbf, penalty 10; KernelCPD, rbf, told
the true number of boundaries):

* ``cmu86``: CMU 86_01 learned from itself, boundaries matched one to one inside
  the HACA label windows [a, c], frame accuracy after Hungarian matching;
* ``exercises``: the exercise family (torchballet.data.synthetic_moves), never used
  for tuning: primitive boundaries within +-5 frames and the number of primitives,
  behaviours against the exercises;
* ``cmu05``: CMU subject 05, all trials: primitives and instances per primitive
  (tuning data);
* ``ballet``: synthetic ballet (tuning data): primitives within +-5 frames, words;
* ``ballet_behaviours``: the tuning data of the behaviour level (synthetic ballet
  danced in changing styles, torchballet.evaluate.learning.ballet_behaviour_clips),
  each clip learned from itself, with the peers.

``--behaviours previous`` runs the behaviour level's previous defaults instead
(torchballet.evaluate.learning.BEHAVIOUR_CONFIGS).

Example:
    python scripts/eval_segmentation.py --data cmu86 exercises --json out.json
    python scripts/eval_segmentation.py --data exercises --seeds 2000 2001 --lexicon-bits
    python scripts/eval_segmentation.py --data ballet_behaviours --behaviour-seeds 1000 1001
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from torchballet.evaluate.learning import BEHAVIOUR_CONFIGS, eval_ballet_behaviours
from torchballet.evaluate.segmentation import (
    evaluate_ballet,
    evaluate_cmu05,
    evaluate_cmu86,
    evaluate_exercises,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--data",
        nargs="+",
        default=["cmu86", "exercises"],
        choices=["cmu86", "exercises", "cmu05", "ballet", "ballet_behaviours"],
    )
    ap.add_argument(
        "--cmu", default=str(Path(__file__).resolve().parents[1].parent / "shared/data/cmu")
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[2000], help="exercise family seeds")
    ap.add_argument("--n-sequences", type=int, default=4, help="exercise clips per seed")
    ap.add_argument("--ballet-seeds", type=int, nargs="+", default=[1000, 1001])
    ap.add_argument(
        "--behaviour-seeds", type=int, nargs="+", default=[1000, 1001], help="ballet_behaviours"
    )
    ap.add_argument("--behaviour-clips", type=int, default=8, help="ballet_behaviours clips/seed")
    ap.add_argument("--behaviour-fps", type=float, default=25.0, help="ballet_behaviours fps")
    ap.add_argument(
        "--behaviours",
        default="default",
        choices=sorted(BEHAVIOUR_CONFIGS),
        help="behaviour-level settings (BEHAVIOUR_CONFIGS)",
    )
    ap.add_argument("--fps86", type=float, default=30.0, help="CMU 86 resampling rate")
    ap.add_argument("--fps05", type=float, default=25.0, help="CMU 05 resampling rate")
    ap.add_argument("--words", action="store_true", help="MDL words as primitives (no grouping)")
    ap.add_argument("--symbol-holds", action="store_true", help="FitConfig.symbol_holds")
    ap.add_argument("--lexicon-bits", action="store_true", help="FitConfig.lexicon_bits")
    ap.add_argument("--seed", type=int, default=0, help="FitConfig.seed (FCM)")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    options = {
        "group_moves": not args.words,
        "symbol_holds": args.symbol_holds,
        "lexicon_bits": args.lexicon_bits,
        "seed": args.seed,
        "behaviour_config": BEHAVIOUR_CONFIGS[args.behaviours],
    }
    results: dict = {"options": {**options, "behaviour_config": args.behaviours}}
    cmu = Path(args.cmu)
    if "cmu86" in args.data:
        if (cmu / "86_01_labels.txt").is_file():
            results["cmu86"] = evaluate_cmu86(cmu, fps=args.fps86, options=options)
        else:
            print(f"CMU 86 data not found at {cmu}; skipping cmu86", file=sys.stderr)
    if "exercises" in args.data:
        results["exercises"] = [
            evaluate_exercises(s, args.n_sequences, options=options) for s in args.seeds
        ]
    if "ballet" in args.data:
        results["ballet"] = [evaluate_ballet(s, 10, options=options) for s in args.ballet_seeds]
    if "ballet_behaviours" in args.data:
        results["ballet_behaviours"] = [
            eval_ballet_behaviours(s, args.behaviour_clips, fps=args.behaviour_fps, options=options)
            for s in args.behaviour_seeds
        ]
    if "cmu05" in args.data:
        if (cmu / "05.asf").is_file():
            results["cmu05"] = evaluate_cmu05(cmu, fps=args.fps05, options=options)
        else:
            print(f"CMU 05 data not found at {cmu}; skipping cmu05", file=sys.stderr)
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
