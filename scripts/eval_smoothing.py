"""Offline smoothing of real mocap against interpolation (torchballet.evaluate.smoothing).

CMU trials (leave-one-trial-out models) get noise and gaps; hold-last, linear,
cubic-spline and smoothing-spline interpolation, the constant-velocity and mixture
particle filters and their smoothers fill and denoise them; errors in elbow/wrist cm
with the subject's skeleton, on the missing and on the seen frames. Settings are
chosen on 05_02-05_04 (``--tune``); 05_05-05_08 and 86_01 are held out. Prints JSON
(and, with ``--markdown``, the tables).

Example:
    python scripts/eval_smoothing.py --quick
    python scripts/eval_smoothing.py --repeats 2 --markdown        # the full study
    python scripts/eval_smoothing.py --tune                        # on 05_02-05_04 only
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import torch

from torchballet.evaluate.smoothing import (
    CONDITIONS,
    HELD_OUT_TRIALS,
    METHODS,
    TUNING_TRIALS,
    smoothing_markdown,
    smoothing_study,
    tune_constant_velocity,
    tune_smoother,
)
from torchballet.evaluate.tracking import default_cache_dir
from torchballet.track import ConstantVelocityConfig, MixtureConfig
from torchballet.track.smoother import SmootherConfig

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--trials", nargs="+", default=[*TUNING_TRIALS, *HELD_OUT_TRIALS])
    ap.add_argument(
        "--conditions",
        nargs="+",
        default=[c.name for c in CONDITIONS],
        choices=[c.name for c in CONDITIONS],
    )
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--particles", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=1, help="corruptions per trial and condition")
    ap.add_argument("--max-frames", type=int, default=500)
    ap.add_argument(
        "--mixture",
        choices=("mocap", "default"),
        default="mocap",
        help="MixtureConfig.for_mocap() (default) or MixtureConfig()",
    )
    ap.add_argument("--quick", action="store_true", help="05_04 and 05_05, one condition")
    ap.add_argument("--tune", action="store_true", help="grid searches on 05_02-05_04 only")
    ap.add_argument("--markdown", action="store_true", help="also print the tables (stderr)")
    ap.add_argument("--no-cache", action="store_true", help="learn every model anew")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    cache = None if args.no_cache else default_cache_dir()

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if not (Path(args.cmu) / "05.asf").is_file():
        print(json.dumps({"skipped": f"CMU samples not found at {args.cmu}"}))
        return 0
    if args.tune:
        smoother_grid = [
            SmootherConfig(accel_std=a, velocity_damping=d)
            for a, d in itertools.product([3.0, 5.0, 8.0, 12.0, 20.0], [0.0, 5.0, 10.0, 20.0])
        ]
        cv_grid = [
            ConstantVelocityConfig(position_std=p, velocity_std=v, damping=d)
            for p, v, d in itertools.product([0.05, 0.1, 0.2], [0.02, 0.05], [0.5, 1.0])
        ]
        out = {
            "smoother": tune_smoother(args.cmu, smoother_grid, repeats=args.repeats, log=log),
            "constant_velocity": tune_constant_velocity(
                args.cmu, cv_grid, n_particles=args.particles, cache=cache, log=log
            ),
        }
        print(json.dumps(out, indent=1))
        return 0
    trials, conditions = args.trials, [c for c in CONDITIONS if c.name in args.conditions]
    if args.quick:
        trials, conditions = ["05_04", "05_05"], conditions[:1]
    mixture = MixtureConfig.for_mocap() if args.mixture == "mocap" else MixtureConfig()
    result = smoothing_study(
        args.cmu,
        trials,
        conditions,
        n_particles=args.particles,
        repeats=args.repeats,
        max_frames=args.max_frames,
        mixture=mixture,
        methods=args.methods,
        cache=cache,
        log=log,
    )
    result["settings"]["command"] = "python scripts/eval_smoothing.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    print(json.dumps(result, indent=1))
    if args.markdown:
        print(smoothing_markdown(result), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
