"""Behaviour-level settings on their tuning data (synthetic ballet in changing styles); JSON.

A shell over ``torchballet.evaluate.learning.behaviour_sweep``: the clips of
``ballet_behaviour_clips`` (seeds 1000-1003, 8 clips each) are learned once, each
from itself, and every setting runs the behaviour level on them; stationary
synthetic ballet (seeds 1000, 1001) counts the clips left whole. Settings are
``BehaviourConfig`` fields over the defaults; ``--grid`` adds every combination
of the values given per field. Held-out data (CMU 86_01, the exercise family) is
never read here.

Example:
    python scripts/study_behaviours.py
    python scripts/study_behaviours.py --grid '{"penalty_scale": [0.2, 0.25, 0.3]}'
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys

import torch

from torchballet.evaluate.learning import behaviour_sweep

#: Named settings compared by default (over ``BehaviourConfig()``'s defaults).
SETTINGS: dict[str, dict] = {
    "default": {},
    "previous_defaults": {
        "context_s": 0.1,
        "features": ["pose", "primitives"],
        "calibration": "shuffle",
        "block_s": 1.0,
    },
    "shuffle_null_largest": {"calibration": "shuffle", "start_quantile": 1.0, "recalibrate": 0},
    "with_pose": {"features": ["pose", "motion", "primitives", "symmetry", "tempo"]},
    "without_tempo": {"features": ["motion", "primitives", "symmetry"]},
    "without_symmetry": {"features": ["motion", "primitives", "tempo"]},
    "no_clustering": {"cluster": False},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002, 1003])
    ap.add_argument("--n-clips", type=int, default=8)
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument(
        "--grid", default=None, help="JSON: field -> list of values (replaces SETTINGS)"
    )
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    settings = dict(SETTINGS)
    if args.grid:
        grid = json.loads(args.grid)
        keys = list(grid)
        settings |= {
            json.dumps(dict(zip(keys, vals))): dict(zip(keys, vals))
            for vals in itertools.product(*(grid[k] for k in keys))
        }
    settings = {
        name: {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
        for name, kw in settings.items()
    }
    res = behaviour_sweep(settings, seeds=tuple(args.seeds), n_clips=args.n_clips, fps=args.fps)
    text = json.dumps(res, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
