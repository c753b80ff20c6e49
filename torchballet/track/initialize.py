"""Automatic first-frame initialisation: the dancer's camera and first pose (issue 12).

:func:`initialize` finds where the dancer stands, how large she is and how her arms
are held in one frame, without user input:

1. **Foreground.** A colour model of the frame border (histogram back-projection)
   gives every pixel the log-odds of being the dancer rather than the backdrop; a
   second pass adds a colour model of the dancer's own torso and head.
2. **Camera.** A box template of the parts that do not move (head, neck, torso,
   shoulders, legs) is scored against the log-odds by summed-area tables, for every
   centre on a search grid and a range of scales; the best distinct cameras go on.
3. **Pose.** For each of those cameras, per arm, every learned pose (the frames of
   each primitive's mean trajectory, static poses included) is scored by the
   foreground its silhouette adds to the rest of the body plus the image
   likelihood's edge term (:class:`~torchballet.likelihood.image.ImageLikelihood`);
   the two arms are chosen by coordinate ascent.
4. **Refinement.** Gradient steps on the angles and the camera (a soft silhouette is
   differentiable in both), then on the angles with the edge term at the final camera.

The score is the Dice overlap of the fitted silhouette and the foreground near it, in
``[0, 1]``; a fit below ``InitConfig.min_score`` is flagged ``low_score``.
:func:`initialize_from_keypoints` turns clicked or detected 2-D shoulder, elbow and
wrist pixels into angles and a camera by a differentiable inverse-kinematics fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError, InitializationError, ShapeError
from torchballet.learn.model import MotionModel
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig

__all__ = [
    "InitConfig",
    "Initialization",
    "initialize",
    "initialize_from_keypoints",
    "candidate_poses",
    "foreground_logit",
]

_NECK_TOP = 0.07  # metres above the neck base, as drawn by the renderer
_HEAD_RISE = 0.85  # head centre at _NECK_TOP + _HEAD_RISE * head_radius
_LEG_LENGTH = 0.8
_LOGIT_CLAMP = 3.0


@dataclass(frozen=True)
class InitConfig:
    """Hyper-parameters of :func:`initialize` (chosen on synthetic-ballet renders).

    Attributes:
        grid_size: longer side of the search grid in pixels (the frame is area-averaged
            down to it).
        border: width of the border strip that models the backdrop, fraction of the
            shorter image side.
        colour_bins: histogram bins per RGB channel of the colour models.
        prior_logit: log prior odds of a pixel being the dancer.
        n_scales: camera scales tried, log-spaced over ``scale_range``.
        scale_range: camera scales relative to :meth:`Camera.fit_to_image`'s.
        n_cameras: distinct cameras from the template search passed to the pose search.
        n_poses: most candidate poses per arm (farthest-point subset of the learned poses).
        edge_weight: weight of the edge term against the silhouette term.
        ascent_rounds: coordinate-ascent rounds over the two arms.
        n_refine: best (camera, pose) candidates refined by gradient steps.
        refine_steps: gradient steps of each refinement phase.
        learning_rate: Adam step on the angles (radians); the camera steps are scaled.
        min_score: scores below this are flagged ``low_score``.
        min_size: smallest frame side accepted, pixels.
        min_contrast: smallest standard deviation of a frame's pixel values accepted.
        min_person_area: smallest share of the frame the dancer's template may cover.
        likelihood: the image-likelihood configuration used for the edge term.
    """

    grid_size: int = 128
    border: float = 0.04
    colour_bins: int = 16
    prior_logit: float = -0.5
    n_scales: int = 28
    scale_range: tuple[float, float] = (0.3, 1.6)
    n_cameras: int = 6
    n_poses: int = 192
    edge_weight: float = 0.5
    ascent_rounds: int = 2
    n_refine: int = 3
    refine_steps: int = 40
    learning_rate: float = 0.03
    min_score: float = 0.5
    min_size: int = 32
    min_contrast: float = 0.01
    min_person_area: float = 0.003
    likelihood: ImageLikelihoodConfig = field(default_factory=ImageLikelihoodConfig)

    def __post_init__(self) -> None:
        ints = {
            "grid_size": (self.grid_size, 16), "colour_bins": (self.colour_bins, 2),
            "n_scales": (self.n_scales, 1), "n_cameras": (self.n_cameras, 1),
            "n_poses": (self.n_poses, 1), "n_refine": (self.n_refine, 1),
            "ascent_rounds": (self.ascent_rounds, 1), "refine_steps": (self.refine_steps, 0),
            "min_size": (self.min_size, 8),
        }
        for name, (v, lo) in ints.items():
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"InitConfig.{name} must be an int >= {lo}, got {v!r}")
        lo, hi = self.scale_range
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ConfigError(f"InitConfig.scale_range must be 0 < low <= high, got {lo, hi}")
        if not 0 < self.border < 0.5:
            raise ConfigError(f"InitConfig.border must be in (0, 0.5), got {self.border}")
        for name in ("edge_weight", "learning_rate", "min_contrast", "min_person_area"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"InitConfig.{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Initialization:
    """The first frame's pose and camera found by :func:`initialize`.

    Attributes:
        angles: joint angles, radians, shape :math:`(A=2, J=4)` (arm 0 right, arm 1
            left mirrored).
        camera: the camera of the video.
        score: agreement of the fitted silhouette with the foreground, in ``[0, 1]``.
        low_score: ``score`` is below the threshold: check the pose before tracking.
        keypoints: shoulder, elbow and wrist pixels, shape :math:`(A=2, 3, 2)`.
        terms: the parts of the fit (silhouette, edge, precision, recall, ...).
        foreground: the foreground log-odds map, shape :math:`(H, W)`, or ``None``.
    """

    angles: torch.Tensor
    camera: Camera
    score: float
    low_score: bool
    keypoints: torch.Tensor
    terms: dict[str, float] = field(default_factory=dict)
    foreground: torch.Tensor | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``init.json`` content (angles in radians, pixels)."""
        return {
            "angles": self.angles.tolist(),
            "units": "rad",
            "score": round(self.score, 4),
            "low_score": self.low_score,
            "keypoints": self.keypoints.tolist(),
            "terms": {k: round(v, 4) for k, v in self.terms.items()},
        }


# ----------------------------------------------------------------------------- inputs
def _as_frame(frame: Any, cfg: InitConfig) -> torch.Tensor:
    x = frame if isinstance(frame, torch.Tensor) else torch.as_tensor(np.asarray(frame))
    if x.dtype == torch.uint8:
        x = x.float() / 255.0
    x = as_float_tensor(x, "frame").to(torch.float32)
    check_shape(x, (3, None, None), "frame")
    h, w = int(x.shape[1]), int(x.shape[2])
    if min(h, w) < cfg.min_size:
        raise ShapeError(
            f"frame is {h}x{w} pixels; initialisation needs at least "
            f"{cfg.min_size}x{cfg.min_size} (InitConfig.min_size)"
        )
    check_finite(x, "frame")
    std = float(x.std())
    if std < cfg.min_contrast:
        raise InitializationError(
            f"the frame is constant (pixel standard deviation {std:.4f} < "
            f"{cfg.min_contrast}): an all-black, blank or faded frame shows no dancer"
        )
    return x.clamp(0.0, 1.0)


def candidate_poses(model: MotionModel, max_poses: int = 192) -> torch.Tensor:
    """The learned poses tried for each arm: frames of every primitive's mean trajectory.

    Static primitives' means are their held poses. When there are more than
    ``max_poses`` frames, a farthest-point subset (deterministic, starting from the
    first frame of the first primitive) keeps the spread.

    Args:
        model: the learned motion model.
        max_poses: most poses returned.

    Returns:
        poses of one arm, radians, shape :math:`(N, J)`.
    """
    table = model.stacked()
    means, lengths = table["means"], table["lengths"]  # (K, L, J), (K,)
    valid = torch.arange(means.shape[1])[None, :] < lengths[:, None]
    poses = means[valid]  # (M, J)
    if poses.shape[0] <= max_poses:
        return poses
    chosen = [0]
    dist = (poses - poses[0]).norm(dim=-1)
    for _ in range(max_poses - 1):  # farthest-point sampling: one vector op per pick
        i = int(dist.argmax())
        chosen.append(i)
        dist = torch.minimum(dist, (poses - poses[i]).norm(dim=-1))
    return poses[torch.tensor(chosen)]


# ------------------------------------------------------------------------- foreground
def _quantise(rgb_u8: np.ndarray, bins: int) -> np.ndarray:
    q = (rgb_u8.astype(np.int64) * bins) // 256
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


def _colour_hist(idx: np.ndarray, bins: int) -> np.ndarray:
    """Normalised joint histogram of quantised colours, spread to neighbouring bins."""
    h = np.bincount(idx.ravel(), minlength=bins**3).astype(np.float64).reshape(bins, bins, bins)
    k = np.array([0.25, 0.5, 0.25])
    for axis in range(3):  # separable [1 2 1] spread: neighbouring shades count too
        h = np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), axis, h)
    return (h / max(h.sum(), 1e-12)).ravel()


def foreground_logit(
    frame: torch.Tensor,
    *,
    bins: int = 16,
    border: float = 0.04,
    prior_logit: float = -0.5,
    person: torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-pixel log-odds that a pixel shows the dancer rather than the backdrop.

    The backdrop's colours are those of a strip along the frame border; a colour seen
    rarely there is likely the dancer. With ``person`` (a mask of pixels known to be
    the dancer) the dancer's own colour histogram replaces the uniform one.

    Args:
        frame: RGB in ``[0, 1]``, shape :math:`(3, H, W)`.
        bins: histogram bins per channel.
        border: strip width as a fraction of the shorter side.
        prior_logit: log prior odds of the dancer.
        person: optional bool mask :math:`(H, W)` of dancer pixels.

    Returns:
        log-odds clamped to ``[-3, 3]``, shape :math:`(H, W)`.

    Example:
        >>> frame = torch.zeros(3, 40, 40); frame[:, 10:30, 15:25] = 1.0
        >>> lo = foreground_logit(frame)
        >>> bool(lo[20, 20] > 0 > lo[2, 2])
        True
    """
    check_shape(frame, (3, None, None), "frame")
    rgb = (frame.detach().clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(1, 2, 0).numpy()
    idx = _quantise(rgb, bins)
    h, w = idx.shape
    b = max(2, int(round(border * min(h, w))))
    strip = np.concatenate([idx[:b].ravel(), idx[-b:].ravel(), idx[:, :b].ravel(),
                            idx[:, -b:].ravel()])
    n_bins = bins**3
    p_bg = _colour_hist(strip, bins) + 0.1 / n_bins
    p_fg = np.full(n_bins, 1.0 / n_bins)
    if person is not None and bool(person.any()):
        p_fg = 0.3 * p_fg + 0.7 * _colour_hist(idx[person.numpy().astype(bool)], bins)
    table = np.clip(np.log(p_fg) - np.log(p_bg) + prior_logit, -_LOGIT_CLAMP, _LOGIT_CLAMP)
    return torch.from_numpy(table[idx].astype(np.float32))


class _Grid:
    """The search grid: the log-odds area-averaged by an integer factor ``f``."""

    def __init__(self, logit: torch.Tensor, grid_size: int) -> None:
        h, w = logit.shape
        self.f = max(1, math.ceil(max(h, w) / grid_size))
        hg, wg = h // self.f, w // self.f
        crop = logit[: hg * self.f, : wg * self.f].numpy()
        self.values = torch.from_numpy(cv2.resize(crop, (wg, hg), interpolation=cv2.INTER_AREA))
        self.shape = (hg, wg)
        # Full-resolution coordinates of the grid pixel centres.
        off = (self.f - 1) / 2.0
        self.u = torch.arange(wg, dtype=torch.float32) * self.f + off
        self.v = torch.arange(hg, dtype=torch.float32) * self.f + off

    def points(self, v0: int = 0, v1: int | None = None, u0: int = 0,
               u1: int | None = None) -> torch.Tensor:
        """Pixel centres ``(G, 2)`` of a window of the grid (full-resolution ``u, v``)."""
        vv, uu = torch.meshgrid(self.v[v0:v1], self.u[u0:u1], indexing="ij")
        return torch.stack([uu.reshape(-1), vv.reshape(-1)], dim=-1)


# -------------------------------------------------------------------- stage 1: camera
def _template_boxes(body: ArmBody, yaw: float) -> torch.Tensor:
    """Disjoint boxes ``(n, 4)`` ``(x0, x1, y0, y1)`` metres of the parts that do not move."""
    tw, td = body.torso_half_width, 0.62 * body.torso_half_width
    hw = math.hypot(tw * math.cos(yaw), td * math.sin(yaw))
    sw = body.shoulder_half_width * abs(math.cos(yaw)) + 0.8 * body.upper_arm_radius
    hr = body.head_radius
    head_c = _NECK_TOP + _HEAD_RISE * hr
    boxes = [
        (-0.8 * hr, 0.8 * hr, head_c - 0.8 * hr, head_c + 0.8 * hr),  # head
        (-0.04, 0.04, 0.0, head_c - 0.8 * hr),  # neck
        (-hw, hw, -body.torso_height, 0.0),  # torso
        (-sw, -hw, -0.06, 0.02),  # shoulders beside the torso
        (hw, sw, -0.06, 0.02),
        (-0.85 * hw, 0.85 * hw, -body.torso_height - _LEG_LENGTH, -body.torso_height),  # legs
    ]
    return torch.tensor(boxes, dtype=torch.float64)


def _box_scores(sat: torch.Tensor, boxes: torch.Tensor, scales: torch.Tensor) -> torch.Tensor:
    """Template sums for every grid centre and scale, shape ``(n_scales, Hg, Wg)``.

    ``sat`` is the summed-area table ``(Hg + 1, Wg + 1)`` of the log-odds; ``scales``
    are grid pixels per metre. Parts of boxes outside the frame count zero.
    """
    hg, wg = sat.shape[0] - 1, sat.shape[1] - 1
    cy = torch.arange(hg, dtype=torch.float64).view(1, hg, 1)
    cx = torch.arange(wg, dtype=torch.float64).view(1, 1, wg)
    s = scales.view(-1, 1, 1)
    total = torch.zeros(len(scales), hg, wg, dtype=torch.float64)
    for x0, x1, y0, y1 in boxes.tolist():  # a handful of boxes
        u0 = (cx + s * x0 + 0.5).floor().clamp(0, wg).long()
        u1 = (cx + s * x1 + 0.5).floor().clamp(0, wg).long()
        v0 = (cy - s * y1 + 0.5).floor().clamp(0, hg).long()
        v1 = (cy - s * y0 + 0.5).floor().clamp(0, hg).long()
        u0, u1, v0, v1 = torch.broadcast_tensors(u0, u1, v0, v1)
        total += sat[v1, u1] - sat[v0, u1] - sat[v1, u0] + sat[v0, u0]
    return total


def _camera_candidates(
    grid: _Grid, body: ArmBody, yaw: float, base_scale: float, cfg: InitConfig, n: int
) -> list[tuple[float, float, float, float]]:
    """The best ``n`` distinct ``(score, scale, cx, cy)`` (full-resolution pixels)."""
    sat = torch.zeros(grid.shape[0] + 1, grid.shape[1] + 1, dtype=torch.float64)
    sat[1:, 1:] = grid.values.double().cumsum(0).cumsum(1)
    lo, hi = cfg.scale_range
    rel = torch.logspace(math.log10(lo), math.log10(hi), cfg.n_scales, dtype=torch.float64)
    scales = rel * base_scale / grid.f
    scores = _box_scores(sat, _template_boxes(body, yaw), scales)
    # Grid-pixel sums in units of 0.01 m^2 of body at each scale's own size: a larger
    # template may win only by covering more foreground, not by being larger.
    order = torch.argsort(scores.reshape(-1), descending=True)[: 20000].tolist()
    hg, wg = grid.shape
    picked: list[tuple[float, float, float, float]] = []
    for i in order:  # non-maximum suppression over the sorted candidates
        k, rem = divmod(i, hg * wg)
        y, x = divmod(rem, wg)
        s = float(scales[k])
        if any(abs(math.log(s / ps)) < 0.12 and math.hypot(x - px, y - py) < 0.06 * s
               for _, ps, px, py in picked):
            continue
        picked.append((float(scores.reshape(-1)[i]), s, float(x), float(y)))
        if len(picked) == n:
            break
    off = (grid.f - 1) / 2.0
    return [(sc, s * grid.f, x * grid.f + off, y * grid.f + off) for sc, s, x, y in picked]


# ---------------------------------------------------------------- soft silhouettes
def _capsule(points: torch.Tensor, a: torch.Tensor, b: torch.Tensor, r0: Any, r1: Any,
             tau: float, caps: bool = True) -> torch.Tensor:
    """Soft inside-indicator of tapered capsules ``(..., G)`` for ends ``a, b (..., 2)``."""
    ab = b - a
    len2 = (ab * ab).sum(-1, keepdim=True).clamp_min(1e-6)  # (..., 1)
    rel = points - a.unsqueeze(-2)  # (..., G, 2)
    t_raw = (rel * ab.unsqueeze(-2)).sum(-1) / len2  # (..., G)
    t = t_raw.clamp(0.0, 1.0)
    closest = a.unsqueeze(-2) + t.unsqueeze(-1) * ab.unsqueeze(-2)
    d = ((points - closest).pow(2).sum(-1) + 1e-6).sqrt()
    r0 = torch.as_tensor(r0, dtype=points.dtype)
    r1 = torch.as_tensor(r1, dtype=points.dtype)
    r = r0.unsqueeze(-1) + (r1 - r0).unsqueeze(-1) * t if r0.dim() else r0 + (r1 - r0) * t
    inside = torch.sigmoid((r - d) / tau)
    if not caps:
        length = len2.sqrt()
        inside = inside * torch.sigmoid(t_raw * length / tau) * torch.sigmoid(
            (1 - t_raw) * length / tau)
    return inside


def _project(points: torch.Tensor, scale: torch.Tensor, center: torch.Tensor,
             yaw: float) -> torch.Tensor:
    """Body-frame points ``(R, ..., 3)`` to pixels ``(R, ..., 2)`` for per-row cameras.

    The same map as :func:`torchballet.body.camera.project_points`, with the scale
    ``(R,)`` and centre ``(R, 2)`` as tensors so that gradients reach them.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    x = c * points[..., 0] + s * points[..., 2]
    y = points[..., 1]
    extra = (1,) * (points.dim() - 2)
    sc = scale.view(-1, *extra)
    u = center[:, 0].view(-1, *extra) + sc * x
    v = center[:, 1].view(-1, *extra) - sc * y
    return torch.stack([u, v], dim=-1)


def _static_parts(body: ArmBody, yaw: float) -> tuple[torch.Tensor, torch.Tensor, list[bool]]:
    """Body-frame ends ``(n, 2, 3)``, radii ``(n, 2)`` metres and caps of the fixed parts."""
    tw, td = body.torso_half_width, 0.62 * body.torso_half_width
    hw = math.hypot(tw * math.cos(yaw), td * math.sin(yaw))
    w, h, hr = body.shoulder_half_width, body.torso_height, body.head_radius
    head = _NECK_TOP + _HEAD_RISE * hr
    yoke = 1.1 * body.upper_arm_radius
    ends = torch.tensor([
        [[0, -0.01, 0], [0, -h, 0]],  # torso
        [[0, -h, 0], [0, -h - _LEG_LENGTH, 0]],  # legs
        [[-w, 0, 0], [w, 0, 0]],  # shoulder yoke
        [[0, 0, 0], [0, _NECK_TOP, 0]],  # neck
        [[0, head, 0], [0, head, 0]],  # head
    ], dtype=torch.float32)
    radii = torch.tensor([[hw, hw], [0.95 * hw, 0.8 * hw], [yoke, yoke], [0.045, 0.042],
                          [hr, hr]], dtype=torch.float32)
    return ends, radii, [False, False, True, True, True]


def _arm_points(angles: torch.Tensor, body: ArmBody) -> torch.Tensor:
    """Shoulder, elbow, wrist and hand centre ``(..., A, 4, 3)`` in the body frame."""
    fk = forward_kinematics(angles, body)  # (..., A, 3, 3)
    d = fk[..., 2, :] - fk[..., 1, :]
    d = d / (d.norm(dim=-1, keepdim=True) + 1e-9)
    hand = fk[..., 2, :] + 0.55 * body.hand_length * d
    return torch.cat([fk, hand.unsqueeze(-2)], dim=-2)


def _arm_masks(pix: torch.Tensor, px: torch.Tensor, body: ArmBody, scale: torch.Tensor,
               tau: float) -> torch.Tensor:
    """Soft silhouettes of arms from projected points ``px (..., 4, 2)`` -> ``(..., G)``."""
    s = scale.view(-1, *(1,) * (px.dim() - 3)) if scale.dim() else scale
    hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end)
    upper = _capsule(pix, px[..., 0, :], px[..., 1, :], s * body.upper_arm_radius,
                     s * body.upper_arm_radius_end, tau)
    fore = _capsule(pix, px[..., 1, :], px[..., 2, :], s * body.forearm_radius,
                    s * body.forearm_radius_end, tau)
    hand = _capsule(pix, px[..., 3, :], px[..., 3, :], s * hand_r, s * hand_r, tau)
    return 1.0 - (1.0 - upper) * (1.0 - fore) * (1.0 - hand)


def _static_outside(scale: torch.Tensor, center: torch.Tensor, body: ArmBody, yaw: float,
                    pix: torch.Tensor, tau: float, shrink: float = 1.0) -> torch.Tensor:
    """``1 -`` the soft silhouette of the fixed parts, ``(R, G)``, for cameras ``(R,)``."""
    ends, radii, caps = _static_parts(body, yaw)
    e = _project(ends.unsqueeze(0).expand(len(scale), -1, -1, -1), scale, center, yaw)
    outside = torch.ones(len(scale), pix.shape[0])
    for i, cap in enumerate(caps):  # five fixed parts
        r = shrink * radii[i] * scale.view(-1, 1)
        part = _capsule(pix, e[:, i, 0], e[:, i, 1], r[:, 0], r[:, 1], tau, caps=cap)
        outside = outside * (1.0 - part)
    return outside


def _silhouette(angles: torch.Tensor, scale: torch.Tensor, center: torch.Tensor,
                body: ArmBody, yaw: float, pix: torch.Tensor, tau: float) -> torch.Tensor:
    """Soft silhouette of the whole model ``(R, G)`` for poses ``(R, A, J)`` and cameras."""
    outside = _static_outside(scale, center, body, yaw, pix, tau)
    px = _project(_arm_points(angles, body), scale, center, yaw)  # (R, A, 4, 2)
    arms = _arm_masks(pix, px, body, scale.view(-1, 1), tau)  # (R, A, G)
    return 1.0 - outside * (1.0 - arms).prod(dim=1)


# ---------------------------------------------------------------------- stage 2: pose
@dataclass
class _Fit:
    """One candidate fit: camera, poses and its objective."""

    objective: float
    camera: Camera
    angles: torch.Tensor  # (A, J)


def _edge_terms(frame: torch.Tensor, angles: torch.Tensor, body: ArmBody, camera: Camera,
                cfg: InitConfig) -> torch.Tensor:
    """Edge log-likelihood per arm ``(R, A)`` of poses ``(R, A, J)`` (differentiable)."""
    lik = ImageLikelihood(body, camera, cfg.likelihood)
    # The texture term needs a reference appearance; only the edge term is read here.
    lik.fit_appearance(frame, torch.zeros(2, 4))
    obs = lik.prepare(frame[None])
    limbs = lik.terms(angles[None], obs).edge_limbs[0]  # (R, 4)
    return limbs.reshape(-1, 2, 2).sum(-1)


def _pose_search(frame: torch.Tensor, grid: _Grid, camera: Camera, poses: torch.Tensor,
                 body: ArmBody, cfg: InitConfig) -> _Fit:
    """Best pose of each arm for one camera by coordinate ascent (see module docstring)."""
    f, (hg, wg) = grid.f, grid.shape
    tau = 0.5 * f
    s = torch.tensor([camera.scale])
    c = torch.tensor([camera.center], dtype=torch.float32)
    norm = (0.1 * camera.scale / f) ** 2  # grid pixels per 0.01 m^2 of body
    n = poses.shape[0]
    both = poses.unsqueeze(1).expand(n, 2, poses.shape[1])  # the same pose for both arms
    with torch.no_grad():
        px = _project(_arm_points(both, body)[None], s, c, camera.yaw)[0]  # (N, A, 4, 2)
        edge = _edge_terms(frame, both, body, camera, cfg)  # (N, A)
        sh = keypoints_2d(torch.zeros(2, 4), body, camera)[:, 0]  # shoulders (A, 2)
        reach = (body.arm_length + body.hand_length + 0.06) * camera.scale
        windows, masks, logits, static = [], [], [], []
        for a in range(2):  # the two arms' windows of the grid
            u0 = int(np.clip((float(sh[a, 0]) - reach) / f, 0, wg))
            u1 = int(np.clip((float(sh[a, 0]) + reach) / f + 1, 0, wg))
            v0 = int(np.clip((float(sh[a, 1]) - reach) / f, 0, hg))
            v1 = int(np.clip((float(sh[a, 1]) + reach) / f + 1, 0, hg))
            pix = grid.points(v0, v1, u0, u1)
            windows.append(pix)
            logits.append(grid.values[v0:v1, u0:u1].reshape(-1))
            static.append(_static_outside(s, c, body, camera.yaw, pix, tau)[0])
            masks.append(_arm_masks(pix, px[:, a], body, torch.tensor(camera.scale), tau))
        chosen = [-1, -1]
        for _ in range(cfg.ascent_rounds):
            for a in range(2):
                base = static[a]
                if chosen[1 - a] >= 0:
                    other = px[chosen[1 - a], 1 - a]
                    base = base * (1.0 - _arm_masks(windows[a], other, body,
                                                    torch.tensor(camera.scale), tau))
                gain = masks[a] @ (base * logits[a]) / norm  # (N,)
                chosen[a] = int((gain + cfg.edge_weight * edge[:, a]).argmax())
        angles = torch.stack([poses[chosen[0]], poses[chosen[1]]])
        pix_all = grid.points()
        sil = _silhouette(angles[None], s, c, body, camera.yaw, pix_all, tau)[0]
        objective = float((sil * grid.values.reshape(-1)).sum() / norm) + cfg.edge_weight * float(
            edge[chosen[0], 0] + edge[chosen[1], 1])
    return _Fit(objective, camera, angles)


# ------------------------------------------------------------------------ refinement
def _refine(frame: torch.Tensor, grid: _Grid, fits: list[_Fit], body: ArmBody,
            cfg: InitConfig, fixed_camera: bool) -> list[_Fit]:
    """Gradient steps: silhouette on angles and camera, then silhouette + edges on angles."""
    yaw = fits[0].camera.yaw
    tau = 0.5 * grid.f
    pix = grid.points()
    logit = grid.values.reshape(-1)
    s0 = torch.tensor([ft.camera.scale for ft in fits])
    c0 = torch.tensor([ft.camera.center for ft in fits], dtype=torch.float32)
    norm = (0.1 * s0 / grid.f) ** 2
    angles = torch.stack([ft.angles for ft in fits]).clone().requires_grad_(True)
    log_s = torch.zeros(len(fits), requires_grad=True)
    shift = torch.zeros(len(fits), 2, requires_grad=True)  # metres at the initial scale
    lr = cfg.learning_rate

    def camera_of() -> tuple[torch.Tensor, torch.Tensor]:
        return s0 * log_s.exp(), c0 + s0.unsqueeze(-1) * shift

    groups: list[dict[str, Any]] = [{"params": [angles], "lr": lr}]
    if not fixed_camera:
        groups += [{"params": [log_s], "lr": 0.3 * lr}, {"params": [shift], "lr": 0.1 * lr}]
    opt = torch.optim.Adam(groups)
    for _ in range(cfg.refine_steps):
        opt.zero_grad()
        s, c = camera_of()
        sil = (_silhouette(angles, s, c, body, yaw, pix, tau) * logit).sum(-1) / norm
        (-sil.sum()).backward()
        opt.step()
    with torch.no_grad():
        s, c = camera_of()
    cams = [Camera(scale=float(s[r]), center=(float(c[r, 0]), float(c[r, 1])), yaw=yaw)
            for r in range(len(fits))]
    out: list[_Fit] = []
    for r, cam in enumerate(cams):  # the edge term needs each row's own camera
        a = angles[r : r + 1].detach().clone().requires_grad_(True)
        opt = torch.optim.Adam([a], lr=0.5 * lr)
        sr, cr = s[r : r + 1], c[r : r + 1]
        for _ in range(cfg.refine_steps // 2):
            opt.zero_grad()
            sil = (_silhouette(a, sr, cr, body, yaw, pix, tau) * logit).sum() / norm[r]
            edge = _edge_terms(frame, a, body, cam, cfg).sum()
            (-(sil + cfg.edge_weight * edge)).backward()
            opt.step()
        with torch.no_grad():
            sil = (_silhouette(a, sr, cr, body, yaw, pix, tau) * logit).sum() / norm[r]
            edge = _edge_terms(frame, a, body, cam, cfg).sum()
        out.append(_Fit(float(sil + cfg.edge_weight * edge), cam, a.detach()[0]))
    return out


def _agreement(grid: _Grid, fit: _Fit, body: ArmBody) -> dict[str, float]:
    """Dice, precision and recall of the fitted silhouette against the foreground near it."""
    cam = fit.camera
    pix = grid.points()
    with torch.no_grad():
        sil = _silhouette(fit.angles[None], torch.tensor([cam.scale]),
                          torch.tensor([cam.center], dtype=torch.float32), body, cam.yaw,
                          pix, 0.5 * grid.f)[0]
    model = sil > 0.5
    fg = grid.values.reshape(-1) > 0
    # "Near": the model's bounding box widened by the arm's reach at this scale.
    pad = 0.25 * body.arm_length * cam.scale
    if bool(model.any()):
        lo = pix[model].amin(0) - pad
        hi = pix[model].amax(0) + pad
        near = ((pix >= lo) & (pix <= hi)).all(-1)
    else:
        near = torch.zeros_like(fg)
    inter = float((model & fg).sum())
    n_model, n_fg = float(model.sum()), float((fg & near).sum())
    return {
        "dice": 2 * inter / max(n_model + n_fg, 1.0),
        "precision": inter / max(n_model, 1.0),
        "recall": inter / max(n_fg, 1.0),
    }


# --------------------------------------------------------------------------- public
def initialize(
    frame: Any,
    model: MotionModel,
    body: ArmBody | None = None,
    camera: Camera | None = None,
    yaw: float = 0.0,
    config: InitConfig | None = None,
) -> Initialization:
    """Find the camera and the first pose of the dancer in one frame.

    Args:
        frame: RGB, shape :math:`(3, H, W)`, float in ``[0, 1]`` or uint8.
        model: the learned motion model; its poses are the candidates.
        body: the body model; adult defaults when ``None``.
        camera: a known camera (then only the pose is searched); ``None`` searches
            the scale and centre too.
        yaw: the camera's yaw in radians when ``camera`` is ``None`` (0 = frontal).
        config: hyper-parameters.

    Returns:
        the :class:`Initialization`; check ``low_score`` before trusting it.

    Raises:
        ShapeError: the frame is not ``(3, H, W)`` or smaller than ``config.min_size``.
        ValueRangeError: NaN or infinite pixels.
        InitializationError: a constant (e.g. all-black) frame, or no dancer-sized
            foreground anywhere in the frame.

    Example:
        >>> from torchballet.learn.model import Primitive
        >>> prim = Primitive("a", "static", torch.zeros(3, 4), torch.eye(4),
        ...                  torch.zeros(4), 0.01 * torch.eye(4), 5.0, 1.0)
        >>> model = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=25.0)
        >>> frame = torch.rand(3, 64, 64)
        >>> init = initialize(frame, model, config=InitConfig(refine_steps=0))
        >>> init.angles.shape, init.keypoints.shape
        (torch.Size([2, 4]), torch.Size([2, 3, 2]))
    """
    cfg = config or InitConfig()
    body = body or ArmBody()
    x = _as_frame(frame, cfg)
    h, w = int(x.shape[1]), int(x.shape[2])
    if camera is not None:
        yaw = camera.yaw
    base = Camera.fit_to_image(body, h, w, yaw=yaw).scale
    poses = candidate_poses(model, cfg.n_poses).to(torch.float32)
    logit = foreground_logit(x, bins=cfg.colour_bins, border=cfg.border,
                             prior_logit=cfg.prior_logit)
    grid = _Grid(logit, cfg.grid_size)
    if camera is None:
        cams = _camera_candidates(grid, body, yaw, base, cfg, 1)
        person = _person_mask(cams[0], body, yaw, h, w)
        logit = foreground_logit(x, bins=cfg.colour_bins, border=cfg.border,
                                 prior_logit=cfg.prior_logit, person=person)
        grid = _Grid(logit, cfg.grid_size)
        found = _camera_candidates(grid, body, yaw, base, cfg, cfg.n_cameras)
        _check_person(found[0], grid, body, cfg)
        cameras = [Camera(scale=s, center=(cx, cy), yaw=yaw) for _, s, cx, cy in found]
    else:
        cameras = [camera]
    fits = sorted((_pose_search(x, grid, cam, poses, body, cfg) for cam in cameras),
                  key=lambda ft: -ft.objective)[: cfg.n_refine]
    if cfg.refine_steps > 0:
        fits = sorted(_refine(x, grid, fits, body, cfg, camera is not None),
                      key=lambda ft: -ft.objective)
    best = fits[0]
    terms = _agreement(grid, best, body)
    terms["objective"] = best.objective
    score = terms["dice"]
    return Initialization(
        angles=best.angles.detach().clone(),
        camera=best.camera,
        score=score,
        low_score=score < cfg.min_score,
        keypoints=keypoints_2d(best.angles.detach(), body, best.camera),
        terms=terms,
        foreground=logit,
    )


def _person_mask(found: tuple[float, float, float, float], body: ArmBody, yaw: float,
                 h: int, w: int) -> torch.Tensor:
    """Pixels surely inside the fixed parts of a template camera, bool ``(H, W)``."""
    _, s, cx, cy = found
    vv, uu = torch.meshgrid(torch.arange(h, dtype=torch.float32),
                            torch.arange(w, dtype=torch.float32), indexing="ij")
    pix = torch.stack([uu.reshape(-1), vv.reshape(-1)], -1)
    out = _static_outside(torch.tensor([s]), torch.tensor([[cx, cy]]), body, yaw, pix, 0.5,
                          shrink=0.7)[0]
    return (out < 0.5).reshape(h, w)


def _check_person(found: tuple[float, float, float, float], grid: _Grid, body: ArmBody,
                  cfg: InitConfig) -> None:
    score, s, _, _ = found
    if score <= 0:
        raise InitializationError(
            "no person found: no place in the frame where a dancer-sized figure stands "
            "out from the colours of the frame border (is the dancer in view and "
            "different in colour from the backdrop?)"
        )
    del grid, body, cfg
