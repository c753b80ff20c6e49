"""Evaluate the learning stage (torchballet.evaluate.learning); prints JSON and a table.

(a) synthetic ballet, seeds not used in tests: primitives vs true moves, boundary
    precision / recall / F1 within +-4 frames at 25 fps (one-to-one matching), frame
    accuracy after Hungarian matching of primitives to true labels;
(b) CMU subject 05 (all trials together, resampled): words, primitives, time, and a
    plot of one trial's segmentation;
(c) CMU 86_01 against its human labels: boundary P/R/F1, a predicted boundary
    matching a true one inside the label file's window [a, c]; for primitive
    boundaries and for a second MDL level (behaviours = words over primitives).

Example:
    python scripts/eval_learn.py --seeds 1000 1001 --n-sequences 4 --plots eval-out
    python scripts/eval_learn.py --no-merge --skip synthetic   # CMU only, without the merge
    python scripts/eval_learn.py --no-group --threads 1   # one primitive per MDL word
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from torchballet.evaluate.learning import (
    eval_cmu05,
    eval_cmu86,
    eval_synthetic,
    learning_table,
    pooled_boundaries,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seeds", type=int, nargs="*", default=[1000, 1001, 1002, 1003, 1004])
    ap.add_argument("--n-sequences", type=int, default=10, help="synthetic clips per seed")
    ap.add_argument(
        "--cmu", default=str(Path(__file__).resolve().parents[1].parent / "shared/data/cmu")
    )
    ap.add_argument("--fps", type=float, default=25.0, help="CMU resampling rate")
    ap.add_argument("--n-clusters", type=int, default=30)
    ap.add_argument("--n-symbols", type=int, default=21)
    ap.add_argument(
        "--no-merge",
        action="store_true",
        help="skip the merge of primitives by the energy of eq. 1 (FitConfig.merge=False)",
    )
    ap.add_argument(
        "--no-group",
        action="store_true",
        help="keep every MDL word as its own primitive (FitConfig.group_moves=False, "
        "the paper's setting)",
    )
    ap.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    ap.add_argument("--seed", type=int, default=None, help="FCM seed (FitConfig.seed)")
    ap.add_argument(
        "--merge-alpha",
        type=float,
        default=None,
        help="price of a stored mean frame in the merge (default: description length)",
    )
    ap.add_argument("--skip", nargs="*", default=[], choices=["synthetic", "cmu05", "cmu86"])
    ap.add_argument("--plots", default=None, help="folder for segmentation figures")
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    plots = Path(args.plots) if args.plots else None
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)
    options: dict = {"n_clusters": args.n_clusters, "n_symbols": args.n_symbols}
    options.update(merge=not args.no_merge, merge_alpha=args.merge_alpha)
    if args.no_group:
        options["group_moves"] = False
    if args.seed is not None:
        options["seed"] = args.seed
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    results: dict = {"options": options}
    if "synthetic" not in args.skip:
        results["synthetic"] = [
            eval_synthetic(s, args.n_sequences, options, plots) for s in args.seeds
        ]
        results["synthetic_pooled"] = pooled_boundaries(results["synthetic"])
    cmu = Path(args.cmu)
    if not (cmu / "05.asf").is_file():
        print(f"CMU data not found at {cmu}; skipping (b) and (c)", file=sys.stderr)
    else:
        if "cmu05" not in args.skip:
            results["cmu05"] = eval_cmu05(cmu, args.fps, options, plots)
        if "cmu86" not in args.skip:
            results["cmu86"] = eval_cmu86(cmu, args.fps, options, plots)
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    print()
    print(learning_table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
