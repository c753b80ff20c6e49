"""Why are the MDL words short? Symbol strings of repeated true moves; prints JSON.

A shell over ``torchballet.evaluate.words`` (see its docstring for every figure):
per synthetic ballet seed the symbol strings of the true moves, the truth parsed as
words, and the screened MDL vocabulary's alignment with the moves.

Example:
    python scripts/study_words.py --threads 1
    python scripts/study_words.py --seeds 1000 --symbolize '{"n_symbols": 12}'
"""

from __future__ import annotations

import argparse
import json
import sys

import torch

from torchballet.evaluate.words import study_seed, summarise_words


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seeds", type=int, nargs="*", default=[1000, 1001, 1002, 1003, 1004])
    ap.add_argument("--n-sequences", type=int, default=10, help="synthetic clips per seed")
    ap.add_argument("--symbolize", default="{}", help="JSON of extra symbolize() keyword arguments")
    ap.add_argument("--no-mdl", action="store_true", help="skip the MDL vocabulary")
    ap.add_argument(
        "--exact-s",
        type=float,
        default=None,
        help="also run the exact (unscreened) MDL search with this time limit, seconds",
    )
    ap.add_argument("--brief", action="store_true", help="leave out per-move and per-hold tables")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    sym_options = json.loads(args.symbolize)
    results = [
        study_seed(s, args.n_sequences, sym_options, not args.no_mdl, args.exact_s)
        for s in args.seeds
    ]
    summary = summarise_words(results, not args.no_mdl)
    if args.brief:
        for r in results:
            r.pop("per_move")
            r.pop("per_hold")
    print(json.dumps({"symbolize": sym_options, "summary": summary, "seeds": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
