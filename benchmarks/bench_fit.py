"""Time ``fit_clips`` on about 6,000 frames, with baselines in the same run.

Data: ``synthetic_ballet(10, fps=25, seed=1000)`` (5,845 frames, both arms: 11,690
arm-frames). Rows, each the best of ``--repeats`` runs on one torch thread:

* ``fit_clips`` with the defaults (symbols, MDL, refinement, merge, dynamics,
  readable names and the behaviour level of every clip);
* the same with ``behaviours=False`` (what the behaviour level costs);
* the default fit with the fuzzy C-means distances of before (the broadcast
  difference ``(X[:, None] - C[None]) ** 2``), the baseline of the FCM speed-up;
* ``find_behaviours`` alone on one clip.

Prints one JSON document.

    python benchmarks/bench_fit.py --repeats 3
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

import torchballet.learn.fcm as fcm  # noqa: E402
from torchballet.data.synthetic import synthetic_ballet  # noqa: E402
from torchballet.learn import fit_clips  # noqa: E402
from torchballet.learn.behaviours import find_behaviours  # noqa: E402


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _broadcast(X: torch.Tensor, centers: torch.Tensor) -> torch.Tensor:
    return (X[:, None, :] - centers[None, :, :]).pow(2).sum(-1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n-sequences", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(1)
    clips = synthetic_ballet(args.n_sequences, fps=25.0, seed=1000)
    rows: dict[str, Any] = {}
    t, model = _best(lambda: fit_clips(clips), args.repeats)
    rows["fit_clips_default_s"] = t
    rows["primitives"] = model.n_primitives
    t, _ = _best(lambda: fit_clips(clips, behaviours=False), args.repeats)
    rows["fit_clips_no_behaviours_s"] = t
    fast = fcm._sq_dists
    fcm._sq_dists = _broadcast  # the distances of before, same results
    try:
        t, old = _best(lambda: fit_clips(clips), args.repeats)
    finally:
        fcm._sq_dists = fast
    rows["fit_clips_broadcast_fcm_s"] = t
    rows["same_primitives_as_default"] = old.n_primitives == model.n_primitives
    c = clips[0]
    t, res = _best(
        lambda: find_behaviours(c.angles, model.segments[:2], model.n_primitives, c.fps),
        args.repeats,
    )
    rows["find_behaviours_one_clip_s"] = t
    rows["one_clip_frames"] = c.n_frames
    out = {
        "frames": int(sum(x.n_frames for x in clips)),
        "repeats": args.repeats,
        "threads": 1,
        "machine": platform.processor() or platform.machine(),
        **rows,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
