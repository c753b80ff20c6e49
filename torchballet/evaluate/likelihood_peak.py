"""Does the image likelihood peak at the true pose?

In rendered worlds (:mod:`torchballet.evaluate.worlds`: the tuning world
``"studio"`` and held-out ones, frontal and 45-degree views) with poses from the
synthetic ballet generator, the appearance is fitted on the first frame at its true
pose; then, on every studied frame, each of the 8 joint angles is perturbed on its
own by -30..30 degrees and the log-likelihood of the perturbed pose is compared with
that of the truth.

A case (frame, angle, delta) succeeds when ``log L(truth) > log L(perturbed)``
(strictly). A perturbation that moves no keypoint and no limb outline by 0.5 pixel
or more (e.g. the shoulder twist ``ry`` of a straight arm) cannot be seen in any
image; such cases are counted separately ("unobservable") and left out of the
``share_observable`` figures. :func:`peak_study` returns the shares (combined
likelihood with the distortion factor, edges alone, texture alone) for
``|delta|`` = 10, 15 and 20 degrees, and writes PNG plots of the log-likelihood
against the perturbation per angle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import torch

from torchballet.body import ArmBody, Camera
from torchballet.evaluate.worlds import render_world
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
from torchballet.render import limb_outlines

__all__ = ["Condition", "StudyResult", "peak_study", "run_condition", "summarise"]

ANGLE_NAMES = [
    f"{arm}.{j}" for arm in ("right", "left") for j in ("shoulder_rx", "shoulder_ry", "shoulder_rz",
                                                         "elbow_rx")
]
TERMS = ("combined", "edge", "texture")
TARGET = 0.95


@dataclass
class Condition:
    """One studied video: world (see :mod:`torchballet.evaluate.worlds`) and yaw (degrees)."""

    world: str
    yaw_deg: float


@dataclass
class StudyResult:
    """Raw per-case log-likelihood differences of one condition.

    ``deltas`` (D,) degrees; per term ``diff[term]`` with shape (F, 8, D):
    ``log L(perturbed) - log L(truth)``; ``moved`` (F, 8, D): the largest pixel shift
    of a keypoint or outline end point caused by the perturbation.
    """

    condition: Condition
    deltas: torch.Tensor
    diff: dict[str, torch.Tensor] = field(default_factory=dict)
    moved: torch.Tensor | None = None


def study_poses(n_frames: int, seed: int, clip_frames: int = 400) -> tuple[torch.Tensor, str]:
    """Poses ``(n_frames, 2, 4)`` evenly spaced over a synthetic ballet clip.

    Frame 0 is the clip's first frame (where the appearance is fitted); the others
    spread over holds and moves of the whole clip.
    """
    try:
        from torchballet.data.synthetic import synthetic_ballet_clip

        clip = synthetic_ballet_clip(clip_frames, seed=seed, noise_std=0.0)
        idx = torch.linspace(0, clip_frames - 1, n_frames).round().long()
        return clip.angles[idx].clone(), "synthetic_ballet_clip"
    except ImportError:  # fallback: random plausible poses
        g = torch.Generator().manual_seed(seed)
        lo = torch.tensor([-0.6, -0.4, -1.2, 0.1])
        hi = torch.tensor([1.2, 0.4, 1.2, 1.8])
        return lo + (hi - lo) * torch.rand(n_frames, 2, 4, generator=g), "random"


def perturbations(truth: torch.Tensor, deltas_deg: torch.Tensor) -> torch.Tensor:
    """Every one-angle perturbation of ``truth (2, 4)``: shape ``(8, D, 2, 4)``."""
    n_d = deltas_deg.shape[0]
    out = truth.reshape(1, 1, 8).repeat(8, n_d, 1)
    idx = torch.arange(8)
    out[idx, :, idx] += torch.deg2rad(deltas_deg).unsqueeze(0)
    return out.reshape(8, n_d, 2, 4)


def pixel_motion(
    truth: torch.Tensor, pert: torch.Tensor, body: ArmBody, camera: Camera, thickness: float
) -> torch.Tensor:
    """Largest shift (pixels) of any outline end point; ``pert (..., 2, 4)`` -> ``(...)``."""
    _, lines_t, _ = limb_outlines(truth, body, camera, thickness)
    _, lines_p, _ = limb_outlines(pert, body, camera, thickness)
    return (lines_p - lines_t).norm(dim=-1).flatten(-3).amax(-1)


def run_condition(
    cond: Condition,
    poses: torch.Tensor,
    deltas_deg: torch.Tensor,
    *,
    height: int,
    width: int,
    seed: int,
    config: ImageLikelihoodConfig | None = None,
) -> StudyResult:
    """Render one video of ``poses`` and score all perturbations on every frame."""
    body = ArmBody()
    camera = Camera.fit_to_image(body, height, width, yaw=math.radians(cond.yaw_deg))
    # one render per pose: the studied poses are not consecutive frames, so a world's
    # motion blur must not smear one pose into the next (same seed: same room)
    frames = torch.cat([
        render_world(cond.world, poses[f : f + 1], body, camera, height=height, width=width,
                     seed=seed)
        for f in range(poses.shape[0])
    ])
    lik = ImageLikelihood(body, camera, config)
    lik.fit_appearance(frames[0], poses[0])
    n_d = deltas_deg.shape[0]
    res = StudyResult(cond, deltas_deg)
    diffs: dict[str, list[torch.Tensor]] = {t: [] for t in TERMS}
    moved = []
    zero = int(torch.nonzero(deltas_deg == 0)[0])
    thickness = 1.0  # the likelihood's model radii, not the rendered ones
    for f in range(poses.shape[0]):
        pert = perturbations(poses[f], deltas_deg)  # (8, D, 2, 4)
        parts = pert.reshape(1, 8 * n_d, 2, 4)
        obs = lik.prepare(frames[f : f + 1])
        with torch.no_grad():
            comb = lik.log_likelihood(parts, obs).reshape(8, n_d)
            terms = lik.terms(parts, obs, distortion=False)
        vals = {
            "combined": comb,
            "edge": terms.edge.reshape(8, n_d),
            "texture": terms.texture.reshape(8, n_d),
        }
        for t in TERMS:
            diffs[t].append(vals[t] - vals[t][:, zero : zero + 1])
        moved.append(pixel_motion(poses[f], pert, body, camera, thickness))
    res.diff = {t: torch.stack(v) for t, v in diffs.items()}
    res.moved = torch.stack(moved)
    return res


def summarise(res: StudyResult, magnitudes: tuple[float, ...] = (10.0, 15.0, 20.0),
              min_motion_px: float = 0.5) -> dict[str, object]:
    """Shares of cases where the truth wins (overall, per magnitude, per angle)."""
    sel = torch.zeros_like(res.deltas, dtype=torch.bool)
    for m in magnitudes:
        sel |= res.deltas.abs() == m
    assert res.moved is not None
    observable = res.moved[:, :, sel] >= min_motion_px  # (F, 8, D')
    out: dict[str, object] = {
        "world": res.condition.world,
        "yaw_deg": res.condition.yaw_deg,
        "n_frames": int(res.moved.shape[0]),
        "n_cases": int(observable.numel()),
        "n_unobservable": int((~observable).sum()),
    }
    for term in TERMS:
        win = res.diff[term][:, :, sel] < 0  # truth strictly higher
        by_mag = {}
        for m in magnitudes:
            msel = res.deltas[sel].abs() == m
            w, o = win[:, :, msel], observable[:, :, msel]
            by_mag[f"{m:g}"] = {
                "share": round(float(w.float().mean()), 4),
                "share_observable": round(float(w[o].float().mean()) if o.any() else math.nan, 4),
            }
        per_angle = {
            ANGLE_NAMES[j]: round(
                float(win[:, j][observable[:, j]].float().mean())
                if observable[:, j].any() else math.nan, 4)
            for j in range(8)
        }
        out[term] = {
            "share": round(float(win.float().mean()), 4),
            "share_observable": round(float(win[observable].float().mean()), 4),
            "by_magnitude": by_mag,
            "per_angle_observable": per_angle,
        }
    return out


def plot(res: StudyResult, out_dir: Path) -> list[str]:
    """One PNG per term: log L(perturbed) - log L(truth) against the perturbation per angle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    x = res.deltas.numpy()
    for term in TERMS:
        fig, axs = plt.subplots(2, 4, figsize=(14, 6), sharex=True)
        d = res.diff[term]
        for j in range(8):
            ax = axs[j // 4, j % 4]
            for f in range(d.shape[0]):
                ax.plot(x, d[f, j].numpy(), color="0.75", lw=0.6)
            ax.plot(x, d[:, j].mean(0).numpy(), color="C3", lw=2, label="mean over frames")
            ax.axvline(0, color="k", lw=0.5)
            ax.axhline(0, color="k", lw=0.5)
            ax.set_title(ANGLE_NAMES[j], fontsize=9)
            if j // 4 == 1:
                ax.set_xlabel("perturbation (deg)")
            if j % 4 == 0:
                ax.set_ylabel("log L - log L(truth)")
        c = res.condition
        fig.suptitle(f"{term} log-likelihood around the true pose: world={c.world}, "
                     f"yaw={c.yaw_deg:g} deg, {d.shape[0]} frames")
        fig.tight_layout()
        name = out_dir / f"peak_{c.world}_yaw{c.yaw_deg:g}_{term}.png"
        fig.savefig(name, dpi=80)
        plt.close(fig)
        files.append(str(name))
    return files


def peak_study(
    *,
    worlds: Sequence[str] = ("studio", "alt_room"),
    yaws_deg: Sequence[float] = (0.0, 45.0),
    n_frames: int = 16,
    clip_frames: int = 400,
    height: int = 240,
    width: int = 320,
    seed: int = 0,
    step_deg: float = 2.5,
    out: Path | None = None,
) -> dict[str, object]:
    """Run every condition and summarise it (see the module docstring).

    Args:
        worlds: world names.
        yaws_deg: camera yaws, degrees.
        n_frames: frames studied per condition.
        clip_frames: length of the synthetic clip the frames are spread over.
        height: ``H``.
        width: ``W``.
        seed: poses and rendering seed.
        step_deg: perturbation step; deltas run over -30..30 degrees.
        out: folder for the PNG plots (``None``: no plots).

    Returns:
        a plain dict: settings, per condition the shares, the plot files.
    """
    n_steps = int(round(30.0 / step_deg))
    deltas = torch.arange(-n_steps, n_steps + 1, dtype=torch.float32) * step_deg
    poses, source = study_poses(n_frames, seed, clip_frames)
    conditions: list[dict[str, object]] = []
    plots: list[str] = []
    report: dict[str, object] = {
        "target": TARGET,
        "pose_source": source,
        "frames_per_condition": n_frames,
        "image": [height, width],
        "conditions": conditions,
        "plots": plots,
    }
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    for world in worlds:
        for yaw in yaws_deg:
            res = run_condition(Condition(world, float(yaw)), poses, deltas, height=height,
                                width=width, seed=seed)
            conditions.append(summarise(res))
            if out is not None:
                plots.extend(plot(res, out))
    return report
