"""Real motion as video: CMU subject-05 dance rendered and tracked.

A model is learned on CMU trials 05_02 to 05_06 (both arms, resampled); the held-out
trials 05_07 and 05_08 are rendered frontally with ``render_video`` and tracked with
512 particles by the mixture dynamics and by constant velocity (``--trials`` adds others,
e.g. 86_01 of another subject). Reported per tracker seed: mean 2-D keypoint error of
elbows and wrists in pixels and in % of the arm length, and the share of frames lost
(error > 15% of arm length); the summary gives the mean and range over the seeds.
Prints JSON.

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

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.data import load_amc
from torchballet.learn import fit_clips
from torchballet.likelihood import ImageLikelihood
from torchballet.render import render_video
from torchballet.report.demo import keypoint_errors
from torchballet.track import Tracker
from torchballet.track.dynamics import MixtureConfig

REPO = Path(__file__).resolve().parents[1]

# name -> (Tracker dynamics, mixture config or None for the default)
METHODS: dict[str, tuple[str, MixtureConfig | None]] = {
    "mixture": ("mixture", None),
    "mixture_mocap": ("mixture", MixtureConfig.for_mocap()),
    "constant_velocity": ("constant_velocity", None),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--particles", type=int, default=512)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--methods",
        nargs="+",
        default=["mixture", "constant_velocity"],
        choices=sorted(METHODS),
        help="dynamics variants to track with (mixture_mocap: MixtureConfig.for_mocap())",
    )
    ap.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        default=[0, 1, 2],
        help="tracker seeds; a single run on real video swings widely, so rows are per "
        "seed and the summary gives the mean and range",
    )
    ap.add_argument(
        "--trials", nargs="+", default=["05_07", "05_08"], help="held-out trials to render"
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cmu = Path(args.cmu)
    if not (cmu / "05.asf").is_file():
        print(json.dumps({"skipped": f"CMU samples not found at {cmu}"}))
        return
    asf = cmu / "05.asf"
    train_ids = ["05_02", "05_03", "05_04", "05_05", "05_06"]
    t0 = time.perf_counter()
    model = fit_clips([load_amc(asf, cmu / f"{i}.amc").resample(args.fps) for i in train_ids])
    t_fit = time.perf_counter() - t0
    print(f"learned {model.n_primitives} primitives in {t_fit:.1f} s", file=sys.stderr)
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320)
    arm_px = body.arm_length * cam.scale
    rows = []
    for tid in args.trials:
        subject = tid.split("_")[0]
        clip = load_amc(cmu / f"{subject}.asf", cmu / f"{tid}.amc").resample(args.fps)
        truth = clip.angles[: args.frames]
        frames = render_video(truth, body, cam, seed=0)
        truth_kp = keypoints_2d(truth, body, cam)
        for method in args.methods:
            dyn, mcfg = METHODS[method]
            for seed in args.seeds:
                tracker = Tracker(
                    model,
                    ImageLikelihood(body, cam),
                    n_particles=args.particles,
                    dynamics=dyn,
                    mixture_config=mcfg,
                    seed=seed,
                )
                res = tracker.track(frames, truth[0], progress=False)
                assert res.keypoints is not None
                err = keypoint_errors(res.keypoints[0], truth_kp)
                row = {
                    "trial": tid,
                    "frames": int(truth.shape[0]),
                    "method": method,
                    "seed": seed,
                    "mean_error_px": round(float(err.mean()), 2),
                    "mean_error_pct_arm": round(100 * float(err.mean()) / arm_px, 2),
                    "lost_frames_pct": round(100 * float((err > 0.15 * arm_px).float().mean()), 1),
                }
                rows.append(row)
                print(row, file=sys.stderr, flush=True)
    summary = []
    for tid in args.trials:
        for method in args.methods:
            sel = [r for r in rows if r["trial"] == tid and r["method"] == method]
            entry: dict[str, object] = {"trial": tid, "method": method, "seeds": len(sel)}
            for key in ("mean_error_pct_arm", "lost_frames_pct"):
                vals = [float(r[key]) for r in sel]  # type: ignore[arg-type]
                entry[key] = round(sum(vals) / len(vals), 2)
                entry[key + "_range"] = [min(vals), max(vals)]
            summary.append(entry)
    out = {
        "train": train_ids,
        "fps": args.fps,
        "primitives": model.n_primitives,
        "fit_s": round(t_fit, 1),
        "particles": args.particles,
        "summary": summary,
        "rows": rows,
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)


if __name__ == "__main__":
    main()
