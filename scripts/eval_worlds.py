"""Tune on one world, report on others: tracking across rendering styles (issue 10).

Synthetic ballet clips and real CMU dance (leave-one-trial-out over subject 05; 86_01
gets the model of all 05 trials) are rendered in several worlds (see
``torchballet.evaluate.worlds``; ``studio`` is the tuning world, the others are held
out), frontal and at 45 degrees, and tracked by each preset with several seeds.
Prints the JSON of ``torchballet.evaluate.tracking.world_study``; ``--markdown``
also writes its tables.

    python scripts/eval_worlds.py --frames 80 --particles 256
    python scripts/eval_worlds.py --presets mixture constant_velocity --worlds studio sketch
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from torchballet.evaluate.presets import PRESETS
from torchballet.evaluate.tables import world_study_markdown
from torchballet.evaluate.tracking import (
    VIEWS,
    cmu_motions,
    default_cache_dir,
    synthetic_motions,
    world_study,
)
from torchballet.evaluate.worlds import WORLDS

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", nargs="+", choices=sorted(PRESETS),
                    default=["mixture", "mixture_paper", "constant_velocity", "mocap"])
    ap.add_argument("--baseline", default="constant_velocity")
    ap.add_argument("--worlds", nargs="+", choices=list(WORLDS),
                    default=["studio", "alt_room", "sketch"])
    ap.add_argument("--views", nargs="+", choices=list(VIEWS), default=list(VIEWS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="tracker seeds")
    ap.add_argument("--synthetic-seeds", nargs="*", type=int, default=[0],
                    help="synthetic test clips (synthetic_ballet_clip seed 1000 + s)")
    ap.add_argument("--cmu-trials", nargs="*", default=["05_07", "05_08"])
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--frames", type=int, default=80)
    ap.add_argument("--particles", type=int, default=256)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--cache", default=str(default_cache_dir()),
                    help="learned-model cache ('' disables)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--keep-runs", action="store_true", help="keep per-run rows in the JSON")
    ap.add_argument("--json", default=None, help="also write the JSON here")
    ap.add_argument("--markdown", default=None, help="write the tables here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    cache = Path(args.cache) if args.cache else None
    t0 = time.perf_counter()
    motions = synthetic_motions(args.synthetic_seeds, args.frames, fps=args.fps, cache=cache)
    if args.cmu_trials:
        if (Path(args.cmu) / "05.asf").is_file():
            motions += cmu_motions(args.cmu, args.cmu_trials, args.frames, fps=args.fps,
                                   cache=cache)
        else:
            print(f"CMU data not found at {args.cmu}; synthetic motion only", file=sys.stderr)
    result = world_study(
        motions,
        worlds=args.worlds,
        views=args.views,
        presets=args.presets,
        seeds=args.seeds,
        n_particles=args.particles,
        height=args.height,
        width=args.width,
        baseline=args.baseline if args.baseline in args.presets else None,
        log=lambda line: print(line, file=sys.stderr, flush=True),
    )
    result["seconds"] = round(time.perf_counter() - t0, 1)
    result["command"] = "python scripts/eval_worlds.py " + " ".join(sys.argv[1:] if argv is None
                                                                    else argv)
    if not args.keep_runs:
        result.pop("runs")
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    if args.markdown:
        Path(args.markdown).write_text(world_study_markdown(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
