"""Tracking evaluation: synthetic ballet videos and noisy, gappy CMU mocap.

1. Video. A model is learned from synthetic ballet (``synthetic_ballet``); held-out
   clips (``synthetic_ballet_clip``, one per seed) are rendered frontal and at 45
   degrees (``render_video``) and tracked with 512 particles by: the mixture dynamics,
   constant velocity, and the mixture without the distortion factor. Reported: mean
   2-D keypoint error of elbows and wrists (pixels and % of the arm length in pixels),
   share of frames lost (error > 15% of arm length), and the frame accuracy of the
   video segmentation into primitives (argmax of the primitive probabilities, Hungarian
   matching to the ground-truth labels, pooled over arms and seeds).
2. Mocap. A model is learned from CMU subject 05 trials (at each ``--mocap-fps``);
   held-out trials (05_07, on which the variants' settings were chosen, 05_08, and
   86_01 of another subject) get Gaussian noise and 30% of frames removed; the
   tracker with ``AngleLikelihood`` fills them in. Reported per trial, over all frames
   and over the missing ones: the mean elbow/wrist error in cm (forward kinematics,
   free of the angle convention) and the joint-angle RMSE (wrapped, nearer Euler
   branch of the shoulder), for the mixture, constant velocity and two variants
   (``MOCAP_METHODS``), beside the raw observations (seen frames) and the causal
   hold-last-observation baseline (missing frames).

Prints JSON and a markdown table.

    python scripts/eval_track.py --quick
    python scripts/eval_track.py            # 5 seeds, 300 frames, 512 particles
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.learn.model import MotionModel
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.report.demo import keypoint_errors
from torchballet.track import ConstantVelocityConfig, MixtureConfig, Tracker

REPO = Path(__file__).resolve().parents[1]
#: (name, dynamics, distortion factor, mixture config or None for the defaults)
METHODS: tuple[tuple[str, str, bool, MixtureConfig | None], ...] = (
    ("mixture", "mixture", True, None),
    ("constant_velocity", "constant_velocity", True, None),
    ("mixture_no_distortion", "mixture", False, None),
    # the paper's mixture: branches only at a primitive's end, no re-entry jumps
    ("mixture_paper", "mixture", True, MixtureConfig(jump_fraction=0.0, relocate_fraction=0.0)),
)


def synthetic_model(n_sequences: int, fps: float, seed: int) -> MotionModel:
    from torchballet.data import synthetic_ballet
    from torchballet.learn.estimator import fit_clips

    return fit_clips(synthetic_ballet(n_sequences=n_sequences, fps=fps, seed=seed))


def eval_video(model: MotionModel, args: argparse.Namespace) -> dict[str, Any]:
    from torchballet.data import synthetic_ballet_clip
    from torchballet.learn.estimator import frame_accuracy
    from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
    from torchballet.render import render_video

    body = ArmBody()
    rows: list[dict[str, Any]] = []
    pred_labels: list[list[int]] = []
    true_labels: list[list[str]] = []
    for view, yaw in (("frontal", 0.0), ("45deg", math.pi / 4)):
        cam = Camera.fit_to_image(body, args.height, args.width, yaw=yaw)
        arm_px = body.arm_length * cam.scale
        methods = [m for m in METHODS if m[0] in args.methods]
        per_method: dict[str, list[torch.Tensor]] = {m[0]: [] for m in methods}
        fps_seen: dict[str, list[float]] = {m[0]: [] for m in methods}
        for seed in args.seeds:
            clip = synthetic_ballet_clip(args.frames, fps=model.fps, seed=1000 + seed)
            truth = clip.angles
            frames = render_video(truth, body, cam, height=args.height, width=args.width, seed=seed)
            truth_kp = keypoints_2d(truth, body, cam)
            for (name, dyn, dist, mix_cfg), rep in itertools.product(methods, range(args.repeats)):
                tracker = Tracker(
                    model,
                    ImageLikelihood(body, cam, ImageLikelihoodConfig(distortion=dist)),
                    n_particles=args.particles,
                    dynamics=dyn,
                    seed=seed + 1000 * rep,
                    mixture_config=mix_cfg,
                )
                t0 = time.perf_counter()
                res = tracker.track(frames, truth[0], progress=False)
                fps_seen[name].append(args.frames / (time.perf_counter() - t0))
                assert res.keypoints is not None
                err = keypoint_errors(res.keypoints[0], truth_kp)
                per_method[name].append(err)
                print(
                    f"  {view:7s} seed {seed}/{rep} {name:22s} {float(err.mean()):6.2f} px "
                    f"({100 * float(err.mean()) / arm_px:5.2f}% arm) "
                    f"lost {100 * float((err > 0.15 * arm_px).float().mean()):5.1f}%",
                    file=sys.stderr,
                    flush=True,
                )
                if (
                    name == "mixture"
                    and view == "frontal"
                    and rep == 0
                    and res.primitive_probs is not None
                ):
                    best = res.primitive_probs[0].argmax(-1)  # (T, A)
                    for arm in range(2):
                        pred_labels.append(best[:, arm].tolist())
                        true_labels.append(clip.labels(arm))
        for name, _, _, _ in methods:
            err = torch.cat(per_method[name])
            lost_runs = [bool((e > 0.15 * arm_px).any()) for e in per_method[name]]
            rows.append(
                {
                    "view": view,
                    "dynamics": name,
                    "mean_error_px": round(float(err.mean()), 2),
                    "mean_error_pct_arm": round(100 * float(err.mean()) / arm_px, 2),
                    "lost_frames_pct": round(100 * float((err > 0.15 * arm_px).float().mean()), 2),
                    "runs": len(per_method[name]),
                    "runs_with_lost_frames": sum(lost_runs),
                    "worst_seed_error_pct_arm": round(
                        max(100 * float(e.mean()) / arm_px for e in per_method[name]), 2
                    ),
                    "frames_per_s": round(sum(fps_seen[name]) / len(fps_seen[name]), 1),
                }
            )
    acc = frame_accuracy(pred_labels, true_labels) if pred_labels else float("nan")
    out: dict[str, Any] = {"rows": rows, "segmentation_frame_accuracy_frontal": round(acc, 3)}
    if args.cv_sweep:
        out["cv_particle_sweep"] = cv_particle_sweep(model, args)
    return out


def cv_particle_sweep(model: MotionModel, args: argparse.Namespace) -> list[dict[str, Any]]:
    """Constant velocity (and the mixture) at several particle counts, frontal view.

    Per count: mean error (% arm), lost frames, and the first lost frame per seed next
    to the end of the clip's first primitive (the paper: constant velocity drifts after
    the first pose at any particle count).
    """
    from torchballet.data import synthetic_ballet_clip
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.render import render_video

    body = ArmBody()
    cam = Camera.fit_to_image(body, args.height, args.width)
    arm_px = body.arm_length * cam.scale
    seeds = args.seeds[: args.cv_sweep_seeds]
    clips = [synthetic_ballet_clip(args.frames, fps=model.fps, seed=1000 + s) for s in seeds]
    videos = [
        render_video(c.angles, body, cam, height=args.height, width=args.width, seed=s)
        for c, s in zip(clips, seeds)
    ]
    rows = []
    for n_particles in args.cv_sweep:
        for dyn in ("constant_velocity", "mixture"):
            errs, first_lost, first_end = [], [], []
            for seed, clip, frames in zip(seeds, clips, videos):
                res = Tracker(
                    model,
                    ImageLikelihood(body, cam),
                    n_particles=n_particles,
                    dynamics=dyn,
                    seed=seed,
                ).track(frames, clip.angles[0], progress=False)
                assert res.keypoints is not None
                err = keypoint_errors(res.keypoints[0], keypoints_2d(clip.angles, body, cam))
                errs.append(err)
                lost = (err > 0.15 * arm_px).nonzero().flatten()
                first_lost.append(int(lost[0]) if len(lost) else None)
                first_end.append(min(int(seg[0][1]) for seg in clip.segments))
            e = torch.cat(errs)
            rows.append(
                {
                    "particles": n_particles,
                    "dynamics": dyn,
                    "mean_error_pct_arm": round(100 * float(e.mean()) / arm_px, 2),
                    "lost_frames_pct": round(100 * float((e > 0.15 * arm_px).float().mean()), 2),
                    "first_lost_frame": first_lost,
                    "first_primitive_end": first_end,
                }
            )
            print(f"  sweep {rows[-1]}", file=sys.stderr, flush=True)
    return rows


#: Mocap methods: name -> (dynamics, Tracker keyword arguments). The two variants were
#: chosen on trial 05_07 (3 tracker seeds, mean elbow/wrist error) only; 05_08 and
#: 86_01 are held out.
MOCAP_METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "mixture": ("mixture", {}),
    "constant_velocity": ("constant_velocity", {}),
    # no pull towards the mean trajectories of the training trials, 30% of the
    # particle-arms random-walking 0.2 rad per frame, 10% re-located to a near primitive
    # (jump_fraction pinned at the value the selection ran with)
    "mixture_mocap": ("mixture", {"mixture_config": MixtureConfig.for_mocap()}),
    # a plain random walk of 0.2 rad per frame (dance at 30 fps moves 0.16-0.25 rad per
    # joint and frame at the 90th percentile, far beyond the default 0.03)
    "random_walk": (
        "constant_velocity",
        {"cv_config": ConstantVelocityConfig(position_std=0.2, velocity_std=0.0, damping=0.0)},
    ),
}
#: Per held-out trial: ASF subject and role (settings were chosen on "selection" only).
MOCAP_TRIALS = {"05_07": "selection", "05_08": "held-out", "86_01": "held-out, subject 86"}


def hold_last(obs: torch.Tensor, init: torch.Tensor) -> torch.Tensor:
    """The causal baseline: a missing value repeats the last seen one (or ``init``).

    ``obs`` (T, A, J) with NaN = missing, ``init`` (A, J) the pose the tracker starts
    from; returns (T, A, J).
    """
    out = obs.clone()
    out[0] = torch.where(torch.isnan(out[0]), init, out[0])
    for t in range(1, out.shape[0]):
        out[t] = torch.where(torch.isnan(out[t]), out[t - 1], out[t])
    return out


def mocap_errors(
    est: torch.Tensor, truth: torch.Tensor, frames: torch.Tensor, body: ArmBody
) -> dict[str, float]:
    """Angle RMSE (rad) and mean elbow/wrist distance (cm) over ``frames`` (bool (T,)).

    The angle residual is wrapped and takes the nearer Euler representation of the
    shoulder (``angle_residual(..., euler_alias=True)``), so it measures poses, not
    branches; the distance (forward kinematics with the subject's skeleton) is free of
    any angle convention.
    """
    from torchballet.body.kinematics import forward_kinematics
    from torchballet.likelihood.angles import angle_residual

    r = angle_residual(est[frames], truth[frames], euler_alias=True)
    fk_e = forward_kinematics(est[frames], body)[..., 1:, :]
    fk_t = forward_kinematics(truth[frames], body)[..., 1:, :]
    return {
        "rmse": round(float(r.pow(2).mean().sqrt()), 4),
        "cm": round(100 * float((fk_e - fk_t).norm(dim=-1).mean()), 2),
    }


def eval_mocap(args: argparse.Namespace) -> dict[str, Any]:
    from torchballet.data.asf_amc import body_from_asf, load_amc
    from torchballet.learn.estimator import fit_clips

    cmu = Path(args.cmu)
    if not (cmu / "05.asf").is_file():
        return {"skipped": f"CMU samples not found at {cmu}"}
    train_ids = ["05_02", "05_03", "05_04", "05_05", "05_06"]
    test_ids = (
        ["05_07"] if args.quick else [t for t in MOCAP_TRIALS if (cmu / f"{t}.amc").is_file()]
    )
    rows = []
    primitives = {}
    for fps in args.mocap_fps:
        train = [load_amc(cmu / "05.asf", cmu / f"{i}.amc").resample(fps) for i in train_ids]
        model = fit_clips(train)
        primitives[str(fps)] = model.n_primitives
        g = torch.Generator().manual_seed(0)
        for tid in test_ids:
            asf = cmu / f"{tid.split('_')[0]}.asf"
            body = body_from_asf(asf)
            truth = load_amc(asf, cmu / f"{tid}.amc").resample(fps).angles
            if args.quick:
                truth = truth[:300]
            obs = truth + args.noise * torch.randn(truth.shape, generator=g)
            missing = torch.rand(truth.shape[0], generator=g) < args.missing
            obs[missing] = float("nan")
            seen, every = ~missing, torch.ones_like(missing)
            row: dict[str, Any] = {
                "trial": tid,
                "role": MOCAP_TRIALS.get(tid, "held-out"),
                "fps": fps,
                "frames": int(truth.shape[0]),
                "missing_frames": int(missing.sum()),
                "raw_seen": mocap_errors(torch.nan_to_num(obs), truth, seen, body),
                "hold_last_missing": mocap_errors(hold_last(obs, truth[0]), truth, missing, body),
            }
            for name, (dyn, extra) in MOCAP_METHODS.items():
                res = Tracker(
                    model,
                    AngleLikelihood(args.noise),
                    n_particles=args.particles,
                    dynamics=dyn,
                    seed=0,
                    **extra,
                ).track(obs, truth[0], progress=False)
                est = res.angles[0]
                row[name] = {
                    "all": mocap_errors(est, truth, every, body),
                    "seen": mocap_errors(est, truth, seen, body),
                    "missing": mocap_errors(est, truth, missing, body),
                }
            rows.append(row)
            print(f"  mocap {tid} {fps} fps: {row}", file=sys.stderr, flush=True)
    return {
        "fps": args.mocap_fps,
        "noise_rad": args.noise,
        "missing": args.missing,
        "train": train_ids,
        "primitives": primitives,
        "methods": {
            k: [v[0], {a: repr(b) for a, b in v[1].items()}] for k, v in MOCAP_METHODS.items()
        },
        "rows": rows,
    }


def _row(cells: list[Any]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def markdown(result: dict[str, Any]) -> str:
    lines = []
    if "video" in result:
        v = result["video"]
        head = [
            "view",
            "dynamics",
            "error (px)",
            "error (% arm)",
            "lost frames (%)",
            "runs with a loss",
            "worst run (% arm)",
            "frames/s",
        ]
        keys = [
            "view",
            "dynamics",
            "mean_error_px",
            "mean_error_pct_arm",
            "lost_frames_pct",
            "losses",
            "worst_seed_error_pct_arm",
            "frames_per_s",
        ]
        lines += [_row(head), _row(["---"] * len(head))]
        for r in v["rows"]:
            r = {**r, "losses": f"{r['runs_with_lost_frames']} of {r['runs']}"}
            lines.append(_row([r[k] for k in keys]))
        acc = v["segmentation_frame_accuracy_frontal"]
        lines += ["", f"Segmentation frame accuracy (frontal, mixture): {acc}", ""]
        if "cv_particle_sweep" in v:
            head = ["particles", "dynamics", "error (% arm)", "lost (%)", "first lost frame"]
            lines += [_row(head), _row(["---"] * len(head))]
            for r in v["cv_particle_sweep"]:
                cells = [r["particles"], r["dynamics"], r["mean_error_pct_arm"]]
                cells += [r["lost_frames_pct"], r["first_lost_frame"]]
                lines.append(_row(cells))
            ends = v["cv_particle_sweep"][0]["first_primitive_end"]
            lines += ["", f"First primitive ends at frames {ends} (per seed, arm 0 or 1).", ""]
    if "mocap" in result and "rows" in result["mocap"]:
        names = list(MOCAP_METHODS)
        head = ["trial", "fps", "raw obs (seen)", "hold last (missing)"] + names
        for unit, key in (("cm", "cm"), ("rad", "rmse")):
            lines += [_row(head), _row(["---"] * len(head))]
            for r in result["mocap"]["rows"]:
                cells = [f"{r['trial']} ({r['role']})", r["fps"]]
                cells += [r["raw_seen"][key], r["hold_last_missing"][key]]
                cells += [f"{r[n]['all'][key]} ({r[n]['missing'][key]})" for n in names]
                lines.append(_row(cells))
            what = (
                "Mean elbow and wrist error in cm (forward kinematics, subject's skeleton)"
                if unit == "cm"
                else "Joint-angle RMSE in radians (wrapped, nearer Euler branch)"
            )
            lines += ["", f"{what} over all frames (in brackets: the missing frames).", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description="Tracking evaluation (synthetic video, noisy mocap).")
    ap.add_argument("--quick", action="store_true", help="1 seed, 60 frames, 128 particles")
    ap.add_argument("--seeds", type=int, nargs="+", default=None)
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--fps", type=float, default=25.0, help="frame rate of the synthetic data")
    ap.add_argument("--train-sequences", type=int, default=10)
    ap.add_argument(
        "--model", default=None, help="load (or, if missing, save) the synthetic model here"
    )
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--mocap-fps", type=float, nargs="+", default=[30.0])
    ap.add_argument("--noise", type=float, default=0.1, help="mocap noise std, radians")
    ap.add_argument("--missing", type=float, default=0.3, help="share of mocap frames removed")
    ap.add_argument(
        "--cv-sweep",
        type=int,
        nargs="*",
        default=None,
        help="also track frontal videos with constant velocity and the mixture at these "
        "particle counts",
    )
    ap.add_argument("--cv-sweep-seeds", type=int, default=3, help="seeds in the sweep")
    ap.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="tracker runs per video (tracker seeds seed, seed + 1000, ...): a rare loss "
        "of track depends on the exact random draws and even on the CPU's rounding, so "
        "repeats measure it better than one run",
    )
    ap.add_argument(
        "--methods",
        nargs="+",
        default=[m[0] for m in METHODS],
        choices=[m[0] for m in METHODS],
        help="video methods to run",
    )
    ap.add_argument("--skip-video", action="store_true")
    ap.add_argument("--skip-mocap", action="store_true")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    args.seeds = args.seeds or ([0] if args.quick else [0, 1, 2, 3, 4])
    args.frames = args.frames or (60 if args.quick else 300)
    args.particles = args.particles or (128 if args.quick else 512)
    t0 = time.perf_counter()
    result: dict[str, Any] = {
        "seeds": args.seeds,
        "frames": args.frames,
        "particles": args.particles,
        "image_size": [args.height, args.width],
    }
    if not args.skip_video:
        if args.model and Path(args.model).is_file():
            model = MotionModel.load(args.model)
        else:
            model = synthetic_model(4 if args.quick else args.train_sequences, args.fps, 0)
            if args.model:
                model.save(args.model)
        result["primitives"] = model.n_primitives
        result["video"] = eval_video(model, args)
    if not args.skip_mocap:
        result["mocap"] = eval_mocap(args)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(result, indent=2)
    print(text)
    print()
    print(markdown(result))
    if args.json:
        Path(args.json).write_text(text)


if __name__ == "__main__":
    main()
