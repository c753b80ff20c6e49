"""Tracking evaluation: synthetic ballet videos and noisy, gappy CMU mocap; prints JSON.

1. Video (``torchballet.evaluate.tracking.world_study`` in the ``studio`` world): a
   model learned from synthetic ballet tracks held-out clips (``synthetic_ballet_clip``
   seeds 1000 + s) frontally and at 45 degrees with each preset: mean elbow/wrist
   error (% of the arm length), lost frames, runs with a loss, and the segmentation
   frame accuracy of the primitive argmax. ``--cv-sweep`` adds a particle sweep.
2. Mocap (``torchballet.evaluate.mocap.mocap_study``): held-out CMU trials with noise
   and 30% of frames removed, filled in by each preset.

    python scripts/eval_track.py --quick
    python scripts/eval_track.py            # 5 clips, 300 frames, 512 particles
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import torch

from torchballet.evaluate.mocap import mocap_study
from torchballet.evaluate.presets import PRESETS
from torchballet.evaluate.tracking import (
    VIEWS,
    default_cache_dir,
    particle_sweep,
    synthetic_motions,
    world_study,
)

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 clip, 60 frames, 128 particles")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="synthetic test clips")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--fps", type=float, default=25.0, help="frame rate of the synthetic data")
    ap.add_argument("--train-sequences", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=1, help="tracker seeds 0, 1000, ... per clip")
    ap.add_argument("--methods", nargs="+", choices=sorted(PRESETS),
                    default=["mixture", "constant_velocity", "mixture_no_distortion",
                             "mixture_paper"])
    ap.add_argument("--cv-sweep", type=int, nargs="*", default=None, help="particle counts")
    ap.add_argument("--cv-sweep-seeds", type=int, default=3, help="clips in the sweep")
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--mocap-fps", type=float, nargs="+", default=[30.0])
    ap.add_argument("--noise", type=float, default=0.1, help="mocap noise std, radians")
    ap.add_argument("--missing", type=float, default=0.3, help="share of mocap frames removed")
    ap.add_argument("--mocap-methods", nargs="+", choices=sorted(PRESETS),
                    default=["mixture", "constant_velocity", "mocap", "random_walk"])
    ap.add_argument("--skip-video", action="store_true")
    ap.add_argument("--skip-mocap", action="store_true")
    ap.add_argument("--cache", default=str(default_cache_dir()), help="model cache ('' = none)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    seeds = args.seeds or ([0] if args.quick else [0, 1, 2, 3, 4])
    frames = args.frames or (60 if args.quick else 300)
    particles = args.particles or (128 if args.quick else 512)
    cache = Path(args.cache) if args.cache else None
    log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    out: dict[str, Any] = {"seeds": seeds, "frames": frames, "particles": particles,
                           "image_size": [args.height, args.width]}
    if not args.skip_video:
        motions = synthetic_motions(seeds, frames, fps=args.fps, cache=cache,
                                    n_train=4 if args.quick else args.train_sequences)
        out["primitives"] = motions[0].model.n_primitives
        rows, seg = [], {}
        for view in VIEWS:
            res = world_study(motions, worlds=["studio"], views=[view], presets=args.methods,
                              seeds=[1000 * r for r in range(args.repeats)],
                              n_particles=particles, height=args.height, width=args.width,
                              baseline=None, log=log)
            rows += [{"view": view, **{k: v for k, v in r.items() if k not in ("world", "role")}}
                     for r in res["table"]]
            seg[view] = res["segmentation_frame_accuracy"]
        out["video"] = {"rows": rows, "segmentation_frame_accuracy": seg}
        if args.cv_sweep:
            out["video"]["cv_particle_sweep"] = particle_sweep(
                motions[: args.cv_sweep_seeds], args.cv_sweep, height=args.height,
                width=args.width, log=log)
    if not args.skip_mocap:
        if (Path(args.cmu) / "05.asf").is_file():
            out["mocap"] = mocap_study(
                args.cmu, trials=["05_07"] if args.quick else ["05_07", "05_08", "86_01"],
                fps_values=args.mocap_fps, noise=args.noise, missing=args.missing,
                presets=args.mocap_methods, n_particles=particles,
                max_frames=300 if args.quick else None, cache=cache, log=log)
        else:
            out["mocap"] = {"skipped": f"CMU samples not found at {args.cmu}"}
    out["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
