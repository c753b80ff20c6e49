"""Does the adaptive image likelihood peak at the true pose, old and new configuration?

A shell over ``torchballet.evaluate.likelihood_peak`` (its perturbations, pixel-motion
rule and summary) and ``torchballet.evaluate.worlds``: for each world, view and named
configuration, the share of one-angle perturbations (10, 15, 20 degrees, visible ones)
that score below the true pose. Two protocols:

* ``spread`` (that module's own): frames spread over a 400-frame clip, the likelihood
  initialised on frame 0 and never updated;
* ``tracking``: a contiguous clip; the likelihood is initialised on frame 0 at the truth
  and, as the tracker does, updated after every frame with an estimate (the truth plus
  ``--noise-deg`` degrees of Gaussian noise per angle) and a confidence; every
  ``--every``-th frame is studied before its update.

Configurations: ``old`` (the paper's terms: KL texture, unweighted edges, body-model
widths), ``new`` (the defaults), and ablations of each new part.

``--track`` instead tracks real CMU motion and a synthetic clip in the worlds with the
tracker itself (``torchballet.evaluate.tracking.world_study``; the tracker calls
``update`` after every frame), each preset with the ``new`` and the ``old``
likelihood (presets ``*_old_likelihood``), and prints its table.

``--real-video PATH --png OUT`` instead writes a diagnostic of a real video (the
shared ``dancer_part1.avi``): the background model learned from frame 0 at a pose
fitted to hand-clicked shoulder, elbow and wrist pixels (:data:`REAL_KEYPOINTS`), and
the foreground probability of a later frame, side by side with the frames.

    .venv/bin/python scripts/study_likelihood_adaptive.py --quick
    .venv/bin/python scripts/study_likelihood_adaptive.py --protocol tracking --seeds 0,1
    .venv/bin/python scripts/study_likelihood_adaptive.py \
        --real-video ../shared/data/real/dancer_part1.avi --png fg.png
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch

from torchballet.body import ArmBody, Camera
from torchballet.data.synthetic import synthetic_ballet_clip
from torchballet.evaluate import likelihood_peak as peak
from torchballet.evaluate.worlds import TUNING_WORLD, WORLDS, World, render_world
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig

#: A harder variant of the tuning world (the same renderer and style, with motion blur
#: and more noise), for choosing hyper-parameters where "studio" itself is saturated.
TUNING_VARIANTS = {
    "studio_noisy": World("studio_noisy", "dancer", "default", motion_blur=True, noise_std=0.06,
                          description="render_video default, motion blur, noise 0.06 (tuning)"),
}

_NEW = ImageLikelihoodConfig()
CONFIGS: dict[str, ImageLikelihoodConfig] = {
    "old": replace(_NEW, texture_model="kl", edge_contrast=False, fit_widths=False,
                   hand_weight=0.0),
    "new": _NEW,
    "new_no_hands": replace(_NEW, hand_weight=0.0),
    "new_kl_texture": replace(_NEW, texture_model="kl"),
    "new_ratio_texture": replace(_NEW, texture_model="ratio", ratio_weight=1.0),
    "new_ratio_weight_1": replace(_NEW, ratio_weight=1.0),
    "new_contrast": replace(_NEW, edge_contrast=True),
    "new_no_widths": replace(_NEW, fit_widths=False),
    "new_torso_in_background": replace(_NEW, bg_exclude_torso=False),
    "new_full_res": replace(_NEW, model_stride=1),
}


@functools.lru_cache(maxsize=4)
def _clip(world: str, yaw_deg: float, seed: int, n_frames: int, height: int,
          width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Poses ``(T, 2, 4)`` of a synthetic ballet clip and its frames in a world (cached)."""
    body = ArmBody()
    camera = Camera.fit_to_image(body, height, width, yaw=math.radians(yaw_deg))
    poses = synthetic_ballet_clip(n_frames, seed=seed, noise_std=0.0).angles[:n_frames].float()
    w = TUNING_VARIANTS.get(world, world)
    return poses, render_world(w, poses, body, camera, height=height, width=width, seed=seed)


def tracking_condition(
    cond: peak.Condition,
    config: ImageLikelihoodConfig,
    *,
    n_frames: int,
    every: int,
    deltas: torch.Tensor,
    seed: int,
    noise_deg: float,
    confidence: float,
    update: bool,
    height: int,
    width: int,
) -> peak.StudyResult:
    """Score perturbations on every ``every``-th frame of a contiguous, updated clip."""
    body = ArmBody()
    camera = Camera.fit_to_image(body, height, width, yaw=math.radians(cond.yaw_deg))
    poses, frames = _clip(cond.world, cond.yaw_deg, seed, n_frames, height, width)
    g = torch.Generator().manual_seed(1000 + seed)
    estimate = poses + math.radians(noise_deg) * torch.randn(poses.shape, generator=g)
    lik = ImageLikelihood(body, camera, config)
    lik.initialize(frames[:1], poses[:1])
    zero = int(torch.nonzero(deltas == 0)[0])
    n_d = deltas.shape[0]
    diffs: dict[str, list[torch.Tensor]] = {t: [] for t in peak.TERMS}
    moved = []
    conf = torch.full((1, 2), confidence)
    for f in range(1, n_frames):
        if f % every == 0:
            pert = peak.perturbations(poses[f], deltas).reshape(1, 8 * n_d, 2, 4)
            obs = lik.prepare(frames[f : f + 1])
            with torch.no_grad():
                vals = {
                    "combined": lik.log_likelihood(pert, obs).reshape(8, n_d),
                }
                terms = lik.terms(pert, obs, distortion=False)
            vals["edge"] = terms.edge.reshape(8, n_d)
            vals["texture"] = terms.texture.reshape(8, n_d)
            for t in peak.TERMS:
                diffs[t].append(vals[t] - vals[t][:, zero : zero + 1])
            moved.append(peak.pixel_motion(poses[f], pert.reshape(8, n_d, 2, 4), body, camera,
                                           1.0))
        if update:
            lik.update(frames[f : f + 1], estimate[f : f + 1], conf)
    res = peak.StudyResult(cond, deltas)
    res.diff = {t: torch.stack(v) for t, v in diffs.items()}
    res.moved = torch.stack(moved)
    return res


#: Frame 0 of ``dancer_part1.avi``, clicked by hand: per arm (right = image left)
#: shoulder, elbow, wrist pixels ``(x, y)``; and the camera chosen to match them.
REAL_KEYPOINTS = torch.tensor([[[218.0, 185.0], [212.0, 245.0], [215.0, 295.0]],
                               [[308.0, 185.0], [312.0, 245.0], [310.0, 298.0]]])
REAL_CAMERA = Camera(scale=215.0, center=(263.0, 181.0))


def fit_pose_to_keypoints(keypoints: torch.Tensor, body: ArmBody, camera: Camera,
                          steps: int = 300) -> torch.Tensor:
    """Angles ``(2, 4)`` whose projected elbows and wrists best match ``keypoints (2, 3, 2)``.

    Least squares on the directions by Adam from the arms hanging down (the arm
    lengths in the image need not match the body model's).
    """
    from torchballet.body.camera import keypoints_2d

    angles = torch.tensor([[0.0, 0.0, -1.5, 0.0], [0.0, 0.0, -1.5, 0.0]], requires_grad=True)
    opt = torch.optim.Adam([angles], lr=0.05)
    target = keypoints - keypoints[:, :1]
    for _ in range(steps):
        kp = keypoints_2d(angles, body, camera)
        rel = kp - kp[:, :1]
        d_model = rel[:, 1:] / rel[:, 1:].norm(dim=-1, keepdim=True).clamp(min=1e-6)
        d_true = target[:, 1:] / target[:, 1:].norm(dim=-1, keepdim=True)
        loss = (d_model - d_true).square().sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return angles.detach()


def real_video_diagnostic(path: str, png: str, later: int, n_frames: int) -> dict[str, object]:
    """Foreground probability of frame ``later`` from the background of frame 0; a PNG."""
    import cv2
    import numpy as np

    from torchballet.data.video import iter_frames

    body = ArmBody()
    frames = []
    for i, frame in enumerate(iter_frames(path)):
        if i >= n_frames:
            break
        frames.append(frame)
    video = torch.stack(frames)
    pose = fit_pose_to_keypoints(REAL_KEYPOINTS, body, REAL_CAMERA)
    lik = ImageLikelihood(body, REAL_CAMERA)
    lik.initialize(video[:1], pose[None])
    probs = lik.foreground_probability(video[[0, later]])  # at the models' resolution
    probs = torch.nn.functional.interpolate(probs, size=video.shape[-2:], mode="nearest")
    rgb = (video[[0, later]].permute(0, 2, 3, 1).numpy() * 255).astype(np.uint8)
    grey = (probs[:, 0].numpy() * 255).astype(np.uint8)
    tiles = [np.concatenate([rgb[k][..., ::-1], np.repeat(grey[k][..., None], 3, -1)], 1)
             for k in range(2)]
    sheet = np.concatenate(tiles, 0)
    for k, label in enumerate(("frame 0 (fit)", f"frame {later}")):
        y = 20 + k * rgb.shape[1]
        cv2.putText(sheet, label, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
        cv2.putText(sheet, "P(arm)", (rgb.shape[2] + 8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (0, 0, 255), 1)
    cv2.imwrite(png, cv2.resize(sheet, None, fx=0.6, fy=0.6, interpolation=cv2.INTER_AREA))
    assert lik.radius_scale_ is not None
    from torchballet.likelihood.background import limb_masks

    h, w = video.shape[-2:]
    arms = limb_masks(pose[None], body, REAL_CAMERA, h, w, grow=-1.0,
                      radius_scale=lik.radius_scale_)[0, :4].any(0)
    border = torch.ones(h, w, dtype=torch.bool)
    border[h // 5 : -h // 5, w // 5 : -w // 5] = False
    return {
        "video": path, "png": png, "frames": [0, later], "pose_frame0": pose.tolist(),
        "radius_scale": lik.radius_scale_[0].tolist(),
        "mean_probability": [round(float(p.mean()), 4) for p in probs],
        "arm_probability_frame0": round(float(probs[0, 0][arms].mean()), 4),
        "border_probability": [round(float(p[0][border].mean()), 4) for p in probs],
    }


OLD_LIKELIHOOD = {"texture_model": "kl", "edge_contrast": False, "fit_widths": False,
                  "hand_weight": 0.0}


def tracking_check(args: argparse.Namespace) -> dict[str, object]:
    """``world_study`` of constant velocity and the mixture with the old and new likelihood."""
    from torchballet.evaluate.presets import PRESETS, TrackerPreset, register
    from torchballet.evaluate.tracking import (
        cmu_motions,
        default_cache_dir,
        synthetic_motions,
        world_study,
    )

    names = []
    for base in args.presets.split(","):
        preset = PRESETS[base]
        old = f"{base}_old_likelihood"
        if old not in PRESETS:
            register(TrackerPreset(
                old, preset.dynamics, mixture=preset.mixture,
                constant_velocity=preset.constant_velocity,
                likelihood={**preset.likelihood, **OLD_LIKELIHOOD},
                tracker_options=preset.tracker_options,
                description=f"{base} with the paper's likelihood terms",
            ))
        names += [base, old]
    cache = default_cache_dir()
    motions = list(synthetic_motions([0], args.track_frames, cache=cache))
    cmu = Path(args.cmu)
    if (cmu / "05.asf").is_file():
        motions += list(cmu_motions(cmu, args.cmu_trials.split(","), args.track_frames,
                                    cache=cache))
    res = world_study(
        motions, worlds=args.worlds.split(","), views=("frontal", "45deg"), presets=names,
        seeds=[int(x) for x in args.seeds.split(",")], n_particles=args.particles,
        baseline=names[0], log=lambda line: print(line, file=sys.stderr, flush=True),
    )
    return {"table": res["table"], "by_role": res["by_role"], "videos": res["videos"],
            "motions": res["motions"]}


def _parse_overrides(items: list[str]) -> dict[str, object]:
    """``FIELD=VALUE`` strings to typed ImageLikelihoodConfig overrides."""
    out: dict[str, object] = {}
    for item in items:
        key, _, value = item.partition("=")
        default = getattr(_NEW, key)
        if isinstance(default, bool):
            out[key] = value.lower() in ("1", "true", "yes")
        elif isinstance(default, tuple):
            out[key] = tuple(float(v) for v in value.split(":"))
        else:
            out[key] = type(default)(value)
    return out


def _row(summary: dict[str, object]) -> dict[str, object]:
    out: dict[str, object] = {"n_cases": summary["n_cases"],
                              "n_unobservable": summary["n_unobservable"]}
    for term in peak.TERMS:
        t = summary[term]
        assert isinstance(t, dict)
        out[term] = {m: v["share_observable"] for m, v in t["by_magnitude"].items()}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--protocol", choices=("tracking", "spread"), default="tracking")
    ap.add_argument("--worlds", default=",".join(WORLDS))
    ap.add_argument("--yaws", default="0,45")
    ap.add_argument("--configs", default="old,new")
    ap.add_argument("--seeds", default="0", help="clip and rendering seeds")
    ap.add_argument("--frames", type=int, default=121, help="clip length (tracking)")
    ap.add_argument("--every", type=int, default=10, help="studied frame spacing (tracking)")
    ap.add_argument("--study-frames", type=int, default=12, help="studied frames (spread)")
    ap.add_argument("--noise-deg", type=float, default=3.0, help="estimate noise (tracking)")
    ap.add_argument("--confidence", type=float, default=0.9, help="update confidence")
    ap.add_argument("--no-update", action="store_true", help="tracking without updates")
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override an ImageLikelihoodConfig field in every configuration "
                         "but 'old' (repeatable)")
    ap.add_argument("--quick", action="store_true", help="studio and sketch, frontal, 41 frames")
    ap.add_argument("--track", action="store_true", help="track with the tracker instead")
    ap.add_argument("--presets", default="constant_velocity,mixture", help="--track presets")
    ap.add_argument("--track-frames", type=int, default=80, help="--track frames per motion")
    ap.add_argument("--particles", type=int, default=256, help="--track particles")
    ap.add_argument("--cmu", default=str(Path(__file__).resolve().parents[1].parent / "shared"
                                         / "data" / "cmu"), help="--track CMU folder")
    ap.add_argument("--cmu-trials", default="05_07", help="--track CMU trials")
    ap.add_argument("--real-video", default=None, help="write a diagnostic of this video")
    ap.add_argument("--png", default="foreground.png", help="the diagnostic's file")
    ap.add_argument("--later", type=int, default=300, help="the diagnostic's later frame")
    args = ap.parse_args(argv)
    if args.track:
        torch.set_num_threads(1)
        print(json.dumps(tracking_check(args), indent=1))
        return 0
    if args.real_video is not None:
        torch.set_num_threads(1)
        print(json.dumps(real_video_diagnostic(args.real_video, args.png, args.later,
                                               args.later + 1), indent=1))
        return 0
    if args.quick:
        args.worlds, args.yaws, args.frames = f"{TUNING_WORLD},sketch", "0", 41
    torch.set_num_threads(1)
    deltas = torch.tensor([-20.0, -15.0, -10.0, 0.0, 10.0, 15.0, 20.0])
    t0 = time.perf_counter()
    overrides = _parse_overrides(args.set)
    rows = []
    for world in args.worlds.split(","):
        for yaw in (float(y) for y in args.yaws.split(",")):
            for name in args.configs.split(","):
                config = CONFIGS[name] if name == "old" else replace(CONFIGS[name], **overrides)
                results = []
                for seed in (int(s) for s in args.seeds.split(",")):
                    cond = peak.Condition(world, yaw)
                    if args.protocol == "spread" and world in TUNING_VARIANTS:
                        raise SystemExit("the spread protocol renders registered worlds only")
                    if args.protocol == "spread":
                        poses, _ = peak.study_poses(args.study_frames, seed)
                        res = peak.run_condition(cond, poses, deltas, height=args.height,
                                                 width=args.width, seed=seed, config=config)
                    else:
                        res = tracking_condition(
                            cond, config, n_frames=args.frames, every=args.every,
                            deltas=deltas, seed=seed, noise_deg=args.noise_deg,
                            confidence=args.confidence, update=not args.no_update,
                            height=args.height, width=args.width,
                        )
                    results.append(res)
                merged = peak.StudyResult(results[0].condition, deltas)
                merged.diff = {t: torch.cat([r.diff[t] for r in results]) for t in peak.TERMS}
                merged.moved = torch.cat([r.moved for r in results if r.moved is not None])
                row = {"config": name, "world": world, "yaw_deg": yaw,
                       "held_out": world != TUNING_WORLD and world not in TUNING_VARIANTS}
                row.update(_row(peak.summarise(merged)))
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
    report = {
        "protocol": args.protocol,
        "args": vars(args),
        "overrides": {k: str(v) for k, v in overrides.items()},
        "tuning_world": TUNING_WORLD,
        "rows": rows,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    json.dump(report, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
