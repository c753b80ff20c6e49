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

The score, in ``[0, 1]``, is the Dice overlap of the fitted silhouette and the
foreground near it times how strongly its colours stand out (the segmentation score
per unit of body area against ``InitConfig.contrast_level``); a fit below
``InitConfig.min_score`` is flagged ``low_score``.
:func:`initialize_from_keypoints` turns clicked or detected 2-D shoulder, elbow and
wrist pixels into angles and a camera by a differentiable inverse-kinematics fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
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
_WAIST = 0.35  # metres below the neck base: the torso below, hips and legs, is not modelled
_LOGIT_CLAMP = 3.0
_SEG_LEVELS = 8  # colour levels per channel of the segmentation score's histograms
_EDGE_ONLY = ImageLikelihoodConfig(texture_model="kl", edge_contrast=False, fit_widths=False)
_LEG_LENGTH = 0.8  # hips to feet as the renderer draws them, metres


@dataclass(frozen=True)
class _Figure(ArmBody):
    """The body as the silhouette sees it: an :class:`ArmBody` plus its fixed parts.

    Attributes:
        legs: model hips and legs below the torso (as the renderer draws them); when
            ``False`` the column below the waist is ignored instead (a body whose
            hips, legs or skirt the model would not fit).
    """

    legs: bool = True


def _figure(body: ArmBody, legs: bool, torso_factor: float = 1.0) -> _Figure:
    fields = {f: getattr(body, f) for f in ArmBody.__dataclass_fields__}
    fields["torso_half_width"] = torso_factor * body.torso_half_width
    return _Figure(**fields, legs=legs)


@dataclass(frozen=True)
class InitConfig:
    """Hyper-parameters of :func:`initialize` (chosen on synthetic-ballet renders).

    Attributes:
        grid_size: longer side of the search grid in pixels (the frame is area-averaged
            down to it).
        refine_grid_size: longer side of the finer grid of the gradient refinement
            (a coarse grid biases the scale by a few per cent).
        border: width of the border strip that models the backdrop, fraction of the
            shorter image side.
        colour_bins: histogram bins per RGB channel of the colour models.
        prior_logit: log prior odds of a pixel being the dancer.
        n_scales: camera scales tried, log-spaced over ``scale_range``.
        scale_range: camera scales relative to :meth:`Camera.fit_to_image`'s (the
            refinement stays inside it too).
        scale_prior: standard deviation of a Gaussian prior on ``log(scale /
            fit_to_image scale)``: the dancer is assumed framed roughly as
            :meth:`Camera.fit_to_image` frames her (upper body with raised arms filling
            the frame; whole body in view is about 0.85). ``None``: no prior. The body
            model has no hips or legs, so with a dancer dressed alike from neck to
            feet the image alone barely tells the scale; the prior then decides.
        scale_prior_weight: the prior's weight, in the objective's units.
        n_cameras: distinct cameras from the template search passed to the pose search.
        torso_widths: factors on the body's torso half width tried by the template
            search (people and clothes differ; the arms' geometry is unchanged); the
            best is kept for the silhouette of that camera.
        legs: model hips and legs below the torso; ``False`` ignores the column below
            the waist instead (for bodies the model's legs would not fit).
        n_poses: most candidate poses per arm (farthest-point subset of the learned poses).
        edge_weight: weight of the edge term against the silhouette term.
        border_weight: weight of the border colour model's log-odds summed over the
            silhouette, beside the segmentation score (which alone lets a silhouette
            take in backdrop to cover the whole of a figure the model cannot fit).
        ascent_rounds: coordinate-ascent rounds over the two arms.
        n_refine: best (camera, pose) candidates refined by gradient steps.
        refine_steps: gradient steps of each refinement phase.
        refine_scale_step: the refinement moves the scale by at most this factor.
        fine_scale_starts: the fine phase starts from the coarse scale times each of
            these and keeps the best (the soft silhouette's gradient tends to grow the
            scale, where covering blurred boundary pixels pays a little).
        learning_rate: Adam step on the angles (radians); the camera steps are scaled.
        min_score: scores below this are flagged ``low_score``.
        contrast_level: segmentation score per unit of body area (nats per 0.01 m^2
            at the default framing's scale) above which the colour contrast counts
            fully in the score; below, the score falls in proportion.
        min_size: smallest frame side accepted, pixels.
        min_contrast: smallest standard deviation of a frame's pixel values accepted.
        min_contrast_nats: least template-search gain per template pixel (nats) for
            a dancer to count as found.
        likelihood: the image-likelihood configuration whose edge term is read; by
            default one that learns nothing from the frame (no width fit, no
            background contrast): at initialisation the pose it would learn at is
            what is being searched for.
    """

    grid_size: int = 128
    refine_grid_size: int = 320
    border: float = 0.04
    colour_bins: int = 16
    prior_logit: float = -0.5
    n_scales: int = 20
    scale_range: tuple[float, float] = (0.3, 1.6)
    n_cameras: int = 6
    torso_widths: tuple[float, ...] = (1.0,)
    legs: bool = True
    n_poses: int = 192
    edge_weight: float = 1.0
    border_weight: float = 0.0
    scale_prior: float | None = 0.35
    scale_prior_weight: float = 30.0
    ascent_rounds: int = 2
    n_refine: int = 3
    refine_steps: int = 40
    refine_scale_step: float = 1.15
    fine_scale_starts: tuple[float, ...] = (1.0,)
    learning_rate: float = 0.03
    min_score: float = 0.5
    contrast_level: float = 80.0
    min_size: int = 32
    min_contrast: float = 0.01
    min_contrast_nats: float = 0.3
    likelihood: ImageLikelihoodConfig = field(default_factory=lambda: _EDGE_ONLY)

    def __post_init__(self) -> None:
        ints = {
            "grid_size": (self.grid_size, 16),
            "refine_grid_size": (self.refine_grid_size, 16), "colour_bins": (self.colour_bins, 2),
            "n_scales": (self.n_scales, 1), "n_cameras": (self.n_cameras, 1),
            "n_poses": (self.n_poses, 1), "n_refine": (self.n_refine, 1),
            "ascent_rounds": (self.ascent_rounds, 1), "refine_steps": (self.refine_steps, 0),
            "min_size": (self.min_size, 8),
        }
        for name, (v, lo) in ints.items():
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"InitConfig.{name} must be an int >= {lo}, got {v!r}")
        low, high = self.scale_range
        if not (0 < low <= high and math.isfinite(high)):
            raise ConfigError(
                f"InitConfig.scale_range must be 0 < low <= high, got {low, high}")
        if not 0 < self.border < 0.5:
            raise ConfigError(f"InitConfig.border must be in (0, 0.5), got {self.border}")
        for name in ("edge_weight", "learning_rate", "min_contrast", "min_contrast_nats"):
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


def _smooth_backdrop(rgb: np.ndarray, strip: np.ndarray) -> tuple[np.ndarray, float]:
    """A smooth backdrop (a quadratic in position per channel) fitted to the strips.

    Args:
        rgb: the frame, float ``(H, W, 3)`` in ``[0, 1]``.
        strip: bool ``(H, W)``, the border strips.

    Returns:
        every pixel's distance from the fitted backdrop colour ``(H, W)`` and the
        robust spread of that distance on the strips.
    """
    h, w, _ = rgb.shape
    vv, uu = np.mgrid[0:h, 0:w]
    u, v = uu / max(w - 1, 1) - 0.5, vv / max(h - 1, 1) - 0.5
    design = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], -1)  # (H, W, 6)
    coef, *_ = np.linalg.lstsq(design[strip], rgb[strip], rcond=None)
    dist = np.linalg.norm(rgb - design @ coef, axis=-1)
    spread = max(0.05, 1.4826 * float(np.median(dist[strip])))
    return dist, spread


def foreground_logit(
    frame: torch.Tensor,
    *,
    bins: int = 16,
    border: float = 0.04,
    prior_logit: float = -0.5,
) -> torch.Tensor:
    """Per-pixel log-odds that a pixel shows the dancer rather than the backdrop.

    Two backdrop models, both from strips along the top, left and right frame
    borders (not the bottom, where a dancer framed from the hips up is cut): their
    colour histogram (a room's clutter), and a smooth colour surface, quadratic in
    position (a studio backdrop's lighting gradient); a pixel is backdrop when either
    explains it. The dancer's colours are those over-represented inside the frame
    and not explained by the smooth surface.

    Args:
        frame: RGB in ``[0, 1]``, shape :math:`(3, H, W)`.
        bins: histogram bins per channel.
        border: strip width as a fraction of the shorter side.
        prior_logit: log prior odds of the dancer.

    Returns:
        log-odds clamped to ``[-3, 3]``, shape :math:`(H, W)`.

    Example:
        >>> frame = torch.zeros(3, 40, 40); frame[:, 10:30, 15:25] = 1.0
        >>> lo = foreground_logit(frame)
        >>> bool(lo[20, 20] > 0 > lo[2, 2])
        True
    """
    check_shape(frame, (3, None, None), "frame")
    rgb_f = frame.detach().clamp(0, 1).permute(1, 2, 0).numpy().astype(np.float64)
    rgb = (rgb_f * 255.0 + 0.5).astype(np.uint8)
    idx = _quantise(rgb, bins)
    h, w = idx.shape
    b = max(2, int(round(border * min(h, w))))
    in_strip = np.zeros((h, w), bool)
    in_strip[:b] = True
    in_strip[:, :b] = True
    in_strip[:, -b:] = True
    n_bins = bins**3
    p_bg = _colour_hist(idx[in_strip], bins)
    dist, spread = _smooth_backdrop(rgb_f, in_strip)
    smooth = dist < 3.0 * spread
    # Colours over-represented inside the frame, less the backdrop's share of them.
    inner = ~in_strip & ~smooth
    p_fg = np.clip(_colour_hist(idx[inner], bins) - p_bg, 0.0, None) if inner.any() else p_bg
    p_fg = 0.9 * p_fg / max(p_fg.sum(), 1e-12) + 0.1 / n_bins
    p_bg = p_bg + 0.1 / n_bins
    # The smooth surface as a density per colour bin: a 3-D Gaussian in the distance.
    cell = (1.0 / bins) ** 3
    log_smooth = (-0.5 * (dist / spread) ** 2 - 1.5 * math.log(2 * math.pi * spread**2)
                  + math.log(cell))
    log_bg = np.maximum(np.log(p_bg)[idx], log_smooth)
    logit = np.clip(np.log(p_fg)[idx] - log_bg + prior_logit, -_LOGIT_CLAMP, _LOGIT_CLAMP)
    return torch.from_numpy(logit.astype(np.float32))


class _Grid:
    """The search grid: the log-odds area-averaged by an integer factor ``f``."""

    def __init__(self, logit: torch.Tensor, frame: torch.Tensor, grid_size: int) -> None:
        h, w = logit.shape
        self.f = max(1, math.ceil(max(h, w) / grid_size))
        hg, wg = h // self.f, w // self.f

        def shrink(x: np.ndarray) -> torch.Tensor:
            crop = np.ascontiguousarray(x[: hg * self.f, : wg * self.f])
            return torch.from_numpy(cv2.resize(crop, (wg, hg), interpolation=cv2.INTER_AREA))

        self.values = shrink(logit.numpy())
        self.colours = shrink(frame.permute(1, 2, 0).numpy()).permute(2, 0, 1)  # (3, Hg, Wg)
        self.shape = (hg, wg)
        q = (self.colours.clamp(0, 1) * (_SEG_LEVELS - 1e-3)).long()  # (3, Hg, Wg)
        self.bins = ((q[0] * _SEG_LEVELS + q[1]) * _SEG_LEVELS + q[2]).reshape(-1)  # (G,)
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
def _torso_half_width(body: ArmBody, yaw: float) -> float:
    """Image half width of the torso (an elliptic cylinder, as drawn) after the yaw turn."""
    tw, td = body.torso_half_width, 0.62 * body.torso_half_width
    return math.hypot(tw * math.cos(yaw), td * math.sin(yaw))


def _template_boxes(body: _Figure, yaw: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Boxes ``(x0, x1, y0, y1)`` in metres of the template of the parts that do not move.

    Returns ``(parts (n, 4), ignored (1, 4))``: disjoint boxes of head, neck, torso,
    the shoulders beside it and (with ``body.legs``) the legs; and the column below
    the waist that counts neither as dancer nor as backdrop (empty with legs).
    """
    hw = _torso_half_width(body, yaw)
    sw = max(hw, body.shoulder_half_width * abs(math.cos(yaw)) + 0.8 * body.upper_arm_radius)
    hr = body.head_radius
    head_c = _NECK_TOP + _HEAD_RISE * hr
    bottom = body.torso_height if body.legs else _WAIST
    parts = [
        (-0.8 * hr, 0.8 * hr, head_c - 0.8 * hr, head_c + 0.8 * hr),  # head
        (-0.04, 0.04, 0.0, head_c - 0.8 * hr),  # neck
        (-hw, hw, -bottom, 0.0),  # torso
        (-sw, -hw, -0.06, 0.02),  # shoulders beside the torso
        (hw, sw, -0.06, 0.02),
    ]
    if body.legs:
        parts.append((-0.85 * hw, 0.85 * hw, -bottom - _LEG_LENGTH, -bottom))
        ignored = [(0.0, 0.0, 0.0, 0.0)]
    else:
        ignored = [(-hw, hw, -10.0, -_WAIST)]
    return torch.tensor(parts, dtype=torch.float64), torch.tensor(ignored, dtype=torch.float64)


def _box_means(sat: torch.Tensor, boxes: torch.Tensor,
               scales: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean log-odds in each box for every grid centre and scale.

    ``sat`` is the summed-area table ``(Hg + 1, Wg + 1)`` of the log-odds; ``scales``
    are grid pixels per metre. Returns means and in-frame areas, both
    ``(n_boxes, n_scales, Hg, Wg)``; a box wholly outside the frame has area 0.
    """
    hg, wg = sat.shape[0] - 1, sat.shape[1] - 1
    cy = torch.arange(hg, dtype=torch.float64).view(1, hg, 1)
    cx = torch.arange(wg, dtype=torch.float64).view(1, 1, wg)
    s = scales.view(-1, 1, 1)
    x0, x1, y0, y1 = (boxes[:, i].view(-1, 1, 1, 1) for i in range(4))
    u0 = (cx + s * x0 + 0.5).floor().clamp(0, wg).long()
    u1 = (cx + s * x1 + 0.5).floor().clamp(0, wg).long()
    v0 = (cy - s * y1 + 0.5).floor().clamp(0, hg).long()
    v1 = (cy - s * y0 + 0.5).floor().clamp(0, hg).long()
    u0, u1, v0, v1 = torch.broadcast_tensors(u0, u1, v0, v1)
    total = sat[v1, u1] - sat[v0, u1] - sat[v1, u0] + sat[v0, u0]
    area = ((u1 - u0) * (v1 - v0)).to(torch.float64)
    return total / area.clamp_min(1.0), area


def _sat(x: torch.Tensor) -> torch.Tensor:
    """Summed-area table ``(..., Hg + 1, Wg + 1)`` of ``x (..., Hg, Wg)`` in float64."""
    out = torch.zeros(*x.shape[:-2], x.shape[-2] + 1, x.shape[-1] + 1, dtype=torch.float64)
    out[..., 1:, 1:] = x.double().cumsum(-2).cumsum(-1)
    return out


def _template_scores(grid: _Grid, body: _Figure, yaw: float, scales: torch.Tensor,
                     stride: int, border_weight: float) -> torch.Tensor:
    """Score of the fixed parts' box template ``(n_s, Hg', Wg')``.

    For every scale and every ``stride``-th grid centre: the colour log-likelihood
    gain of splitting the frame into the template's boxes and the rest (see
    :func:`_segmentation_score`) on a coarse ``4^3``-bin palette, plus
    ``border_weight`` times the border model's log-odds summed over the boxes, all
    from summed-area tables. A template whose head is not mostly in the frame is
    ruled out: the head pins the framing.
    """
    levels = 4
    q = (grid.colours.clamp(0, 1) * (levels - 1e-3)).long()
    bins = (q[0] * levels + q[1]) * levels + q[2]  # (Hg, Wg)
    onehot = torch.nn.functional.one_hot(bins, levels**3).permute(2, 0, 1).float()
    # channels: one per colour bin, then the border log-odds
    sat = _sat(torch.cat([onehot, grid.values[None]])).float()  # (n_bins + 1, Hg+1, Wg+1)
    total = onehot.sum((1, 2))  # (n_bins,)
    hg, wg = grid.shape
    boxes, ignored = _template_boxes(body, yaw)
    cy = torch.arange(0, hg, stride, dtype=torch.float64).view(-1, 1)
    cx = torch.arange(0, wg, stride, dtype=torch.float64).view(1, -1)
    eps = 1e-3

    def loglik(h: torch.Tensor) -> torch.Tensor:
        n = h.sum(0, keepdim=True)
        return (h * (torch.log(h + eps) - torch.log(n + eps))).sum(0)

    def box(s: float, x0: float, x1: float, y0: float,
            y1: float) -> tuple[torch.Tensor, torch.Tensor]:
        u0 = (cx + s * x0 + 0.5).floor().clamp(0, wg).long()
        u1 = (cx + s * x1 + 0.5).floor().clamp(0, wg).long()
        v0 = (cy - s * y1 + 0.5).floor().clamp(0, hg).long()
        v1 = (cy - s * y0 + 0.5).floor().clamp(0, hg).long()
        u0, u1, v0, v1 = torch.broadcast_tensors(u0, u1, v0, v1)
        hist = sat[:, v1, u1] - sat[:, v0, u1] - sat[:, v1, u0] + sat[:, v0, u0]
        return hist, ((u1 - u0) * (v1 - v0)).float()

    out = torch.empty(len(scales), cy.shape[0], cx.shape[1], dtype=torch.float64)
    for k, s in enumerate(scales.tolist()):  # a few dozen scales
        inside = torch.zeros(sat.shape[0], cy.shape[0], cx.shape[1])
        for x0, x1, y0, y1 in boxes.tolist():  # five boxes
            inside += box(s, x0, x1, y0, y1)[0]
        head_area = box(s, *boxes[0].tolist())[1]
        care = total.view(-1, 1, 1) - box(s, *ignored[0].tolist())[0][:-1]
        hist = inside[:-1]
        gain = loglik(hist) + loglik(care - hist) - loglik(care) + border_weight * inside[-1]
        x0, x1, y0, y1 = boxes[0].tolist()
        ok = head_area >= 0.6 * (x1 - x0) * (y1 - y0) * s * s
        out[k] = torch.where(ok, gain.double(), -math.inf)
    return out


def _camera_candidates(
    grid: _Grid, body: ArmBody, yaw: float, base_scale: float, cfg: InitConfig, n: int
) -> list[tuple[float, Camera, _Figure]]:
    """The best ``n`` distinct ``(score, camera, silhouette body)`` of the template search.

    The silhouette body is ``body`` with the best of ``cfg.torso_widths`` applied.
    """
    lo, hi = cfg.scale_range
    rel = torch.logspace(math.log10(lo), math.log10(hi), cfg.n_scales, dtype=torch.float64)
    scales = rel * base_scale / grid.f
    stride = 2
    bodies = [_figure(body, cfg.legs, f) for f in cfg.torso_widths]
    per_width = torch.stack([_template_scores(grid, b, yaw, scales, stride, cfg.border_weight)
                             for b in bodies])
    per_width = torch.nan_to_num(per_width, nan=-math.inf)
    # the prior in grid-pixel units (the template scores are not divided by a norm)
    norm = (0.1 * base_scale / grid.f) ** 2
    per_width = per_width - norm * _scale_penalty(scales * grid.f, base_scale, cfg).view(-1, 1, 1)
    scores, which = per_width.max(0)  # the best torso width of every camera
    _, hh, ww = scores.shape
    order = torch.argsort(scores.reshape(-1), descending=True)[:20000].tolist()
    flat, flat_w = scores.reshape(-1), which.reshape(-1)
    picked: list[tuple[float, float, float, float, int]] = []
    for i in order:  # non-maximum suppression over the sorted candidates
        if not math.isfinite(float(flat[i])):
            break
        k, rem = divmod(i, hh * ww)
        y, x = divmod(rem, ww)
        s, x, y = float(scales[k]), float(x * stride), float(y * stride)
        if any(abs(math.log(s / ps)) < 0.15 and math.hypot(x - px, y - py) < 0.15 * s
               for _, ps, px, py, _ in picked):
            continue
        picked.append((float(flat[i]), s, x, y, int(flat_w[i])))
        if len(picked) == n:
            break
    off = (grid.f - 1) / 2.0
    return [(sc, Camera(scale=s * grid.f, center=(x * grid.f + off, y * grid.f + off), yaw=yaw),
             bodies[j]) for sc, s, x, y, j in picked]


def _torso_for_camera(grid: _Grid, body: ArmBody, camera: Camera,
                      cfg: InitConfig) -> _Figure:
    """The silhouette body (best torso width) for a known camera."""
    f = grid.f
    scales = torch.tensor([camera.scale / f], dtype=torch.float64)
    iy = int(np.clip(round((camera.center[1] - (f - 1) / 2) / f), 0, grid.shape[0] - 1))
    ix = int(np.clip(round((camera.center[0] - (f - 1) / 2) / f), 0, grid.shape[1] - 1))
    bodies = [_figure(body, cfg.legs, w) for w in cfg.torso_widths]
    scores = [float(_template_scores(grid, b, camera.yaw, scales, 1, cfg.border_weight)[0, iy, ix])
              for b in bodies]
    return bodies[int(np.argmax(scores))]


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


def _static_parts(body: _Figure, yaw: float) -> tuple[torch.Tensor, torch.Tensor, list[bool]]:
    """Body-frame ends ``(n, 2, 3)``, radii ``(n, 2)`` metres and caps of the fixed parts.

    Torso, shoulder yoke, neck, head and (with ``body.legs``) legs, as the renderer
    draws them; without legs the torso stops at the waist (see :func:`_care`).
    """
    hw = _torso_half_width(body, yaw)
    w, hr, h = body.shoulder_half_width, body.head_radius, body.torso_height
    head = _NECK_TOP + _HEAD_RISE * hr
    yoke = 1.1 * body.upper_arm_radius
    bottom = h if body.legs else _WAIST
    ends = [
        [[0, -0.01, 0], [0, -bottom, 0]],  # torso
        [[-w, 0, 0], [w, 0, 0]],  # shoulder yoke
        [[0, 0, 0], [0, _NECK_TOP, 0]],  # neck
        [[0, head, 0], [0, head, 0]],  # head
    ]
    radii = [[hw, hw], [yoke, yoke], [0.045, 0.042], [hr, hr]]
    caps = [False, True, True, True]
    if body.legs:
        ends.append([[0, -h, 0], [0, -h - _LEG_LENGTH, 0]])
        radii.append([0.95 * hw, 0.8 * hw])
        caps.append(False)
    return (torch.tensor(ends, dtype=torch.float32), torch.tensor(radii, dtype=torch.float32),
            caps)


def _care(scale: torch.Tensor, center: torch.Tensor, body: _Figure, yaw: float,
          pix: torch.Tensor, tau: float) -> torch.Tensor:
    """Soft weight ``(R, G)`` of the pixels that count.

    All of them with legs; without, all but the column below the waist.
    """
    if body.legs:
        return torch.ones(len(scale), pix.shape[0])
    hw = _torso_half_width(body, yaw) * scale.view(-1, 1)
    u = pix[:, 0] - center[:, :1]
    v = pix[:, 1] - center[:, 1:]
    below = torch.sigmoid((v - _WAIST * scale.view(-1, 1)) / tau)
    column = torch.sigmoid((hw - u.abs()) / tau)
    return 1.0 - below * column


def _arm_points(angles: torch.Tensor, body: ArmBody) -> torch.Tensor:
    """Shoulder, elbow, wrist and hand centre ``(..., A, 4, 3)`` in the body frame."""
    fk = forward_kinematics(angles, body)  # (..., A, 3, 3)
    d = fk[..., 2, :] - fk[..., 1, :]
    d = d / (d.norm(dim=-1, keepdim=True) + 1e-9)
    hand = fk[..., 2, :] + 0.55 * body.hand_length * d
    return torch.cat([fk, hand.unsqueeze(-2)], dim=-2)


def _arm_masks(pix: torch.Tensor, px: torch.Tensor, body: ArmBody, scale: torch.Tensor,
               tau: float, grow: float = 0.0) -> torch.Tensor:
    """Soft silhouettes of arms from projected points ``px (..., 4, 2)`` -> ``(..., G)``.

    ``grow`` metres are added to every radius (the band around the arm).
    """
    s = scale.view(-1, *(1,) * (px.dim() - 3)) if scale.dim() else scale
    hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end) + grow
    upper = _capsule(pix, px[..., 0, :], px[..., 1, :], s * (body.upper_arm_radius + grow),
                     s * (body.upper_arm_radius_end + grow), tau)
    fore = _capsule(pix, px[..., 1, :], px[..., 2, :], s * (body.forearm_radius + grow),
                    s * (body.forearm_radius_end + grow), tau)
    hand = _capsule(pix, px[..., 3, :], px[..., 3, :], s * hand_r, s * hand_r, tau)
    return 1.0 - (1.0 - upper) * (1.0 - fore) * (1.0 - hand)


def _static_outside(scale: torch.Tensor, center: torch.Tensor, body: _Figure, yaw: float,
                    pix: torch.Tensor, tau: float, shrink: float = 1.0,
                    grow: float = 0.0) -> torch.Tensor:
    """``1 -`` the soft silhouette of the fixed parts, ``(R, G)``, for cameras ``(R,)``.

    Radii are multiplied by ``shrink`` and then grown by ``grow`` metres.
    """
    ends, radii, caps = _static_parts(body, yaw)
    e = _project(ends.unsqueeze(0).expand(len(scale), -1, -1, -1), scale, center, yaw)
    outside = torch.ones(len(scale), pix.shape[0])
    for i, cap in enumerate(caps):  # five fixed parts
        r = (shrink * radii[i] + grow) * scale.view(-1, 1)
        part = _capsule(pix, e[:, i, 0], e[:, i, 1], r[:, 0], r[:, 1], tau, caps=cap)
        outside = outside * (1.0 - part)
    return outside


def _silhouette(angles: torch.Tensor, scale: torch.Tensor, center: torch.Tensor,
                body: _Figure, yaw: float, pix: torch.Tensor, tau: float,
                grow: float = 0.0) -> torch.Tensor:
    """Soft silhouette of the whole model ``(R, G)`` for poses ``(R, A, J)`` and cameras."""
    outside = _static_outside(scale, center, body, yaw, pix, tau, grow=grow)
    px = _project(_arm_points(angles, body), scale, center, yaw)  # (R, A, 4, 2)
    arms = _arm_masks(pix, px, body, scale.view(-1, 1), tau, grow)  # (R, A, G)
    return 1.0 - outside * (1.0 - arms).prod(dim=1)


def _class_histograms(inside: torch.Tensor, care: torch.Tensor,
                      grid: _Grid) -> tuple[torch.Tensor, torch.Tensor]:
    """Colour histograms ``(R, n_bins)`` of soft regions and of the rest.

    Args:
        inside: soft membership ``(R, G)``.
        care: pixel weights ``(R, G)``.
        grid: the grid whose colour bins are counted.
    """
    n_bins = _SEG_LEVELS**3
    idx = grid.bins.expand(inside.shape[0], -1)
    h_in = torch.zeros(inside.shape[0], n_bins).scatter_add(1, idx, inside * care)
    h_out = torch.zeros(inside.shape[0], n_bins).scatter_add(1, idx, (1.0 - inside) * care)
    return h_in, h_out


def _segmentation_score(inside: torch.Tensor, care: torch.Tensor, grid: _Grid,
                        norm: float) -> torch.Tensor:
    """How well a silhouette splits the frame's colours, ``(R,)`` (differentiable).

    The log-likelihood of the grid's colours when the silhouette's pixels and the
    rest each follow their own (maximum-likelihood) colour histogram, above that of
    one histogram for all: the pixel count times the mutual information of colour
    and "inside". A silhouette that swallows backdrop or clutter mixes their colours
    into the dancer's and loses, one that misses part of the dancer loses too: no
    border model and no size prior are needed. Pixels weigh ``care`` (the column
    below the waist, which the model does not describe, weighs 0).
    """
    h_in, h_out = _class_histograms(inside, care, grid)
    eps = 1e-3

    def loglik(h: torch.Tensor) -> torch.Tensor:
        n = h.sum(-1, keepdim=True)
        return (h * (torch.log(h + eps) - torch.log(n + eps))).sum(-1)

    return (loglik(h_in) + loglik(h_out) - loglik(h_in + h_out)) / norm


def _fit_score(angles: torch.Tensor, scale: torch.Tensor, center: torch.Tensor, body: _Figure,
               yaw: float, grid: _Grid, norm: float, border_weight: float) -> torch.Tensor:
    """Silhouette score ``(R,)`` of whole-model silhouettes (poses ``(R, A, J)``).

    The segmentation score plus ``border_weight`` times the border model's log-odds
    summed over the silhouette (both in units of ``norm`` grid pixels).
    """
    pix, tau = grid.points(), 0.5 * grid.f
    inside = _silhouette(angles, scale, center, body, yaw, pix, tau)
    care = _care(scale, center, body, yaw, pix, tau)
    border = (inside * care * grid.values.reshape(-1)).sum(-1) / norm
    return _segmentation_score(inside, care, grid, norm) + border_weight * border


def _colour_logit(inside: torch.Tensor, care: torch.Tensor, grid: _Grid) -> torch.Tensor:
    """Per-pixel log-odds ``(G,)`` of "inside" under the two histograms of one silhouette."""
    h_in, h_out = _class_histograms(inside[None], care[None], grid)
    p_in = (h_in[0] + 0.5) / (h_in[0].sum() + 0.5 * h_in.shape[1])
    p_out = (h_out[0] + 0.5) / (h_out[0].sum() + 0.5 * h_out.shape[1])
    return (p_in.log() - p_out.log()).clamp(-_LOGIT_CLAMP, _LOGIT_CLAMP)[grid.bins]


# ---------------------------------------------------------------------- stage 2: pose
@dataclass
class _Fit:
    """One candidate fit: camera, poses, silhouette body and its objective."""

    objective: float
    camera: Camera
    angles: torch.Tensor  # (A, J)
    body: _Figure


class _Adam:
    """Plain Adam over a few tensors with per-tensor step sizes.

    (``torch.optim.Adam`` would do; this avoids its import of the compiler stack,
    seconds on a first call, for a handful of parameters.)
    """

    def __init__(self, groups: list[tuple[torch.Tensor, float]],
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.groups = groups
        self.betas, self.eps, self.t = betas, eps, 0
        self.m = [torch.zeros_like(p) for p, _ in groups]
        self.v = [torch.zeros_like(p) for p, _ in groups]

    def step(self, loss: torch.Tensor) -> None:
        """Back-propagate ``loss`` and take one step."""
        params = [p for p, _ in self.groups]
        grads = torch.autograd.grad(loss, params)
        self.t += 1
        b1, b2 = self.betas
        with torch.no_grad():
            for i, ((p, lr), g) in enumerate(zip(self.groups, grads)):
                self.m[i].mul_(b1).add_(g, alpha=1 - b1)
                self.v[i].mul_(b2).addcmul_(g, g, value=1 - b2)
                m_hat = self.m[i] / (1 - b1**self.t)
                v_hat = self.v[i] / (1 - b2**self.t)
                p.sub_(lr * m_hat / (v_hat.sqrt() + self.eps))


class _EdgeTerm:
    """The image likelihood's edge term at one camera, its frame prepared once."""

    def __init__(self, frame: torch.Tensor, body: ArmBody, camera: Camera,
                 cfg: InitConfig) -> None:
        self.lik = ImageLikelihood(body, camera, cfg.likelihood)
        # The texture term needs a reference appearance; only the edge term is read.
        self.lik.fit_appearance(frame, torch.zeros(2, 4))
        self.obs = self.lik.prepare(frame[None])

    def __call__(self, angles: torch.Tensor) -> torch.Tensor:
        """Edge log-likelihood per arm ``(R, A)`` of poses ``(R, A, J)`` (differentiable)."""
        limbs = self.lik.terms(angles[None], self.obs).edge_limbs[0]  # (R, 4)
        return limbs.reshape(-1, 2, 2).sum(-1)


def _pose_search(frame: torch.Tensor, grid: _Grid, camera: Camera, poses: torch.Tensor,
                 body: _Figure, cfg: InitConfig, norm: float, base: float) -> _Fit:
    """Best pose of each arm for one camera by coordinate ascent (see module docstring).

    ``norm`` converts summed grid-pixel log-odds to the objective's units; it is the
    same for every camera of a frame, so objectives of different cameras compare.
    """
    f, (hg, wg) = grid.f, grid.shape
    tau = 0.5 * f
    s = torch.tensor([camera.scale])
    c = torch.tensor([camera.center], dtype=torch.float32)
    n = poses.shape[0]
    both = poses.unsqueeze(1).expand(n, 2, poses.shape[1])  # the same pose for both arms
    with torch.no_grad():
        px = _project(_arm_points(both, body)[None], s, c, camera.yaw)[0]  # (N, A, 4, 2)
        edge = _EdgeTerm(frame, body, camera, cfg)(both)  # (N, A)
        # This camera's own colour model: its fixed parts against the rest of the frame.
        pix_all = grid.points()
        inside = 1.0 - _static_outside(s, c, body, camera.yaw, pix_all, tau, shrink=0.8)[0]
        care = _care(s, c, body, camera.yaw, pix_all, tau)[0]
        colour = _colour_logit(inside, care, grid) + cfg.border_weight * grid.values.reshape(-1)
        colour = (colour * care).reshape(hg, wg)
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
            logits.append(colour[v0:v1, u0:u1].reshape(-1))
            static.append(_static_outside(s, c, body, camera.yaw, pix, tau)[0])
            masks.append(_arm_masks(pix, px[:, a], body, torch.tensor(camera.scale), tau))
        chosen = [-1, -1]
        for _ in range(cfg.ascent_rounds):
            for a in range(2):
                rest = static[a]
                if chosen[1 - a] >= 0:
                    other = px[chosen[1 - a], 1 - a]
                    rest = rest * (1.0 - _arm_masks(windows[a], other, body,
                                                    torch.tensor(camera.scale), tau))
                gain = masks[a] @ (rest * logits[a]) / norm  # (N,)
                chosen[a] = int((gain + cfg.edge_weight * edge[:, a]).argmax())
        angles = torch.stack([poses[chosen[0]], poses[chosen[1]]])
        region = float(_fit_score(angles[None], s, c, body, camera.yaw, grid, norm,
                                    cfg.border_weight)[0])
        objective = region + cfg.edge_weight * float(edge[chosen[0], 0] + edge[chosen[1], 1])
        objective -= float(_scale_penalty(torch.tensor(camera.scale), base, cfg))
    return _Fit(objective, camera, angles, body)


# ------------------------------------------------------------------------ refinement
def _gradient_steps(angles: torch.Tensor, s0: torch.Tensor, c0: torch.Tensor, grid: _Grid,
                    body: _Figure, yaw: float, norm: float, steps: int, lr: float,
                    fixed_camera: bool, cfg: InitConfig, base: float,
                    edge: _EdgeTerm | None = None,
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Adam on poses ``(R, A, J)`` and cameras ``(R,)``, ``(R, 2)``; returns all three.

    A local refinement: the scale stays within ``cfg.refine_scale_step`` (a factor)
    of where the search left it, and inside ``cfg.scale_range`` (times ``base``); the
    scale prior, which chose among distant candidates, is not applied here (it would
    pull a well-fitted scale towards the default framing).
    """
    step = math.log(cfg.refine_scale_step)
    lo = torch.clamp(s0.log() - step, min=math.log(cfg.scale_range[0] * base))
    hi = torch.clamp(s0.log() + step, max=math.log(cfg.scale_range[1] * base))
    angles = angles.detach().clone().requires_grad_(True)
    log_s = torch.zeros(len(s0), requires_grad=True)
    shift = torch.zeros(len(s0), 2, requires_grad=True)  # metres at the initial scale

    limit = torch.tensor([grid.u[-1] + grid.f / 2, grid.v[-1] + grid.f / 2])

    def camera_of() -> tuple[torch.Tensor, torch.Tensor]:
        if fixed_camera:
            return s0, c0
        scale = torch.minimum(torch.maximum(s0.log() + log_s, lo), hi).exp()
        # the neck base stays in the frame (the likelihood refuses a centre outside)
        center = torch.minimum(torch.maximum(c0 + s0.unsqueeze(-1) * shift,
                                             torch.zeros(2)), limit - 1.0)
        return scale, center

    groups = [(angles, lr)]
    if not fixed_camera:
        groups += [(log_s, 0.3 * lr), (shift, 0.1 * lr)]
    opt = _Adam(groups)
    for _ in range(steps):
        s, c = camera_of()
        loss = -_fit_score(angles, s, c, body, yaw, grid, norm, cfg.border_weight).sum()
        if edge is not None:
            loss = loss - cfg.edge_weight * edge(angles).sum()
        opt.step(loss)
    with torch.no_grad():
        s, c = camera_of()
    return angles.detach(), s.detach(), c.detach()


def _scale_penalty(scale: torch.Tensor, base: float, cfg: InitConfig) -> torch.Tensor:
    """Negative log prior of camera scales (objective units), see ``InitConfig.scale_prior``."""
    if cfg.scale_prior is None:
        return torch.zeros_like(scale)
    z = torch.log(scale / base) / cfg.scale_prior
    return 0.5 * cfg.scale_prior_weight * z * z


def _objective_terms(frame: torch.Tensor, grid: _Grid, fit: _Fit, body: _Figure,
                     cfg: InitConfig, norm: float, base: float) -> dict[str, float]:
    """The objective of one fit on ``grid`` and its parts (segmentation, edge, prior)."""
    cam = fit.camera
    with torch.no_grad():
        seg = float(_fit_score(fit.angles[None], torch.tensor([cam.scale]),
                               torch.tensor([cam.center], dtype=torch.float32), body,
                               cam.yaw, grid, norm, cfg.border_weight)[0])
        edge = float(_EdgeTerm(frame, body, cam, cfg)(fit.angles[None]).sum())
    prior = float(_scale_penalty(torch.tensor(cam.scale), base, cfg))
    return {"objective": seg + cfg.edge_weight * edge - prior, "segmentation": seg,
            "edge": edge, "scale_penalty": prior}


def _objective(frame: torch.Tensor, grid: _Grid, fit: _Fit, body: _Figure, cfg: InitConfig,
               norm: float, base: float) -> float:
    """Segmentation score plus weighted edge term, less the scale prior, of one fit."""
    return _objective_terms(frame, grid, fit, body, cfg, norm, base)["objective"]


def _refine(frame: torch.Tensor, coarse: _Grid, fine: _Grid, fits: list[_Fit],
            cfg: InitConfig, fixed_camera: bool, base: float) -> _Fit:
    """Gradient refinement of the best candidates.

    Each candidate takes ``refine_steps`` steps of the segmentation score on the
    coarse grid (angles and camera); the best of them then takes ``refine_steps // 2``
    steps of it on the fine grid, where the coarse grid's few per cent of scale bias
    goes, and ``refine_steps // 2`` steps of the angles alone with the edge term
    added (the image likelihood holds its camera fixed).
    """
    norm_c, norm_f = (0.1 * base / coarse.f) ** 2, (0.1 * base / fine.f) ** 2
    rows = []
    for ft in fits:  # a few candidates, each with its own silhouette body
        cam = ft.camera
        a, s, c = _gradient_steps(ft.angles[None], torch.tensor([cam.scale]),
                                  torch.tensor([cam.center], dtype=torch.float32), coarse,
                                  ft.body, cam.yaw, norm_c, cfg.refine_steps,
                                  cfg.learning_rate, fixed_camera, cfg, base)
        row = _Fit(0.0, Camera(scale=float(s[0]), center=(float(c[0, 0]), float(c[0, 1])),
                               yaw=cam.yaw), a[0], ft.body)
        row.objective = _objective(frame, coarse, row, row.body, cfg, norm_c, base)
        rows.append(row)
    best = max(rows, key=lambda ft: ft.objective)
    local = replace(cfg, scale_prior=None)  # nearby starts: the data decide
    starts = (1.0,) if fixed_camera else cfg.fine_scale_starts
    outs = []
    for factor in starts:  # a few starts of the fine phase
        cam = best.camera
        # fine grid, silhouette only: the camera and the angles
        a, s, c = _gradient_steps(best.angles[None], torch.tensor([cam.scale * factor]),
                                  torch.tensor([cam.center], dtype=torch.float32), fine,
                                  best.body, cam.yaw, norm_f, cfg.refine_steps // 2,
                                  0.5 * cfg.learning_rate, fixed_camera, cfg, base)
        cam = Camera(scale=float(s[0]), center=(float(c[0, 0]), float(c[0, 1])), yaw=cam.yaw)
        # then the angles alone with the edge term, which needs the camera fixed
        edge = _EdgeTerm(frame, best.body, cam, cfg)
        a, _, _ = _gradient_steps(a, s, c, fine, best.body, cam.yaw, norm_f,
                                  cfg.refine_steps // 2, 0.5 * cfg.learning_rate, True, cfg,
                                  base, edge)
        out = _Fit(0.0, cam, a[0], best.body)
        out.objective = _objective(frame, fine, out, out.body, local, norm_f, base)
        outs.append(out)
    return max(outs, key=lambda ft: ft.objective)


def _agreement(grid: _Grid, fit: _Fit, body: _Figure) -> dict[str, float]:
    """Dice, precision and recall of the fitted silhouette against the foreground near it.

    The foreground is the pixels whose colour is likelier under the fitted
    silhouette's colour histogram than under the rest's; the column below the waist
    is left out.
    """
    cam = fit.camera
    pix, tau = grid.points(), 0.5 * grid.f
    s = torch.tensor([cam.scale])
    c = torch.tensor([cam.center], dtype=torch.float32)
    with torch.no_grad():
        sil = _silhouette(fit.angles[None], s, c, body, cam.yaw, pix, tau)[0]
        care = _care(s, c, body, cam.yaw, pix, tau)[0]
        fg = (_colour_logit(sil, care, grid) > 0) & (care > 0.5)
    model = (sil > 0.5) & (care > 0.5)
    # "Near": the model's bounding box widened by a quarter of the arm's length.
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
    grid = _Grid(logit, x, cfg.grid_size)
    if camera is None:
        found = _camera_candidates(grid, body, yaw, base, cfg, cfg.n_cameras)
        _check_person(found, grid, cfg)
        cameras = [(cam, b) for _, cam, b in found]
    else:
        cameras = [(camera, _torso_for_camera(grid, body, camera, cfg))]
    # Objective units: 0.01 m^2 of body at the default framing's scale, in grid pixels.
    norm = (0.1 * base / grid.f) ** 2
    fits = sorted((_pose_search(x, grid, cam, poses, b, cfg, norm, base) for cam, b in cameras),
                  key=lambda ft: -ft.objective)[: cfg.n_refine]
    best = fits[0]
    if cfg.refine_steps > 0:
        fine = _Grid(logit, x, cfg.refine_grid_size)
        best = _refine(x, grid, fine, fits, cfg, camera is not None, base)
    if camera is not None:
        best.camera = camera  # exactly the one given, not its float32 round trip
    terms = _agreement(grid, best, best.body)
    terms["torso_width"] = best.body.torso_half_width / body.torso_half_width
    fine_grid = _Grid(logit, x, cfg.refine_grid_size)
    terms.update(_objective_terms(x, fine_grid, best, best.body, cfg,
                                  (0.1 * base / fine_grid.f) ** 2, base))
    terms["edge_support"] = math.exp(terms["edge"] / 8.0)  # geometric mean over 8 lines
    terms["segmentation_per_area"] = terms["segmentation"] * (base / best.camera.scale) ** 2
    # Dice of silhouette and foreground, times how strongly the silhouette's colours
    # stand out per unit of body area (background-only renders reach about half of
    # the contrast level, dancers in synthetic and real video exceed it).
    contrast = min(1.0, max(0.0, terms["segmentation_per_area"] / cfg.contrast_level))
    score = terms["dice"] * contrast
    return Initialization(
        angles=best.angles.detach().clone(),
        camera=best.camera,
        score=score,
        low_score=score < cfg.min_score,
        keypoints=keypoints_2d(best.angles.detach(), body, best.camera),
        terms=terms,
        foreground=logit,
    )


def _check_person(found: list[tuple[float, Camera, _Figure]], grid: _Grid,
                  cfg: InitConfig) -> None:
    """Raise when no template placement separates the frame's colours.

    The template search's gain is a log-likelihood ratio in nats; per grid pixel of
    the template, a dancer who stands out gains nats (her colours are rare outside
    her), while noise or an even backdrop gains only the few nats by which any
    histogram fits its own samples.
    """
    if found:
        score, cam, fig = found[0]
        boxes, _ = _template_boxes(fig, cam.yaw)
        area = float(((boxes[:, 1] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 2])).sum())
        pixels = area * (cam.scale / grid.f) ** 2
        if score / max(pixels, 1.0) >= cfg.min_contrast_nats:
            return
    raise InitializationError(
        "no person found: no place in the frame where a dancer-sized figure (head, "
        "neck, torso) differs in colour from its surroundings; is the dancer in view "
        "and at least a tenth of the frame's height?"
    )


# ------------------------------------------------------------------ from keypoints
def _keypoint_seeds(model: MotionModel | None, n_poses: int) -> torch.Tensor:
    """Starting poses ``(S, J)`` of the inverse kinematics: a coarse grid, plus learned poses."""
    rx, ry, rz, el = torch.meshgrid(
        torch.tensor([-1.3, 0.0, 1.3]), torch.tensor([-0.9, 0.0, 0.9]),
        torch.tensor([-1.3, 0.0, 1.3]), torch.tensor([0.3, 1.4]), indexing="ij")
    seeds = torch.stack([rx, ry, rz, el], -1).reshape(-1, 4)
    if model is not None:
        seeds = torch.cat([seeds, candidate_poses(model, n_poses).float()])
    return seeds


def initialize_from_keypoints(
    keypoints: Any,
    body: ArmBody | None = None,
    image_size: tuple[int, int] | None = None,
    *,
    yaw: float = 0.0,
    model: MotionModel | None = None,
    camera: Camera | None = None,
    steps: int = 150,
    min_score: float = 0.5,
) -> Initialization:
    """Angles and camera from 2-D shoulder, elbow and wrist pixels (inverse kinematics).

    The camera's scale and centre start from the shoulders (the body-frame origin is
    midway between them) and the arm lengths; then, from many starting poses at once
    (a grid over the joint ranges, plus the model's learned poses when ``model`` is
    given), Adam minimises the squared pixel error of the projected keypoints, first
    per arm at the fixed camera, then jointly with the camera from the best start of
    each arm. A scaled orthographic view cannot tell an elbow pointing at the camera
    from one pointing away; with ``model`` the learned pose nearest the fit breaks
    the tie (a small prior term).

    Args:
        keypoints: pixels ``(u, v)`` of shoulder, elbow, wrist per arm (arm 0 the
            dancer's right), array-like of shape :math:`(A=2, 3, 2)`.
        body: the body model; adult defaults when ``None``.
        image_size: ``(H, W)``; keypoints far outside it are rejected.
        yaw: the camera's yaw in radians.
        model: optional motion model whose poses seed the fit and break ties.
        camera: a known camera (then only the angles are fitted).
        steps: Adam steps of each phase.
        min_score: scores below this are flagged ``low_score``.
        contrast_level: segmentation score per unit of body area (nats per 0.01 m^2
            at the default framing's scale) above which the colour contrast counts
            fully in the score; below, the score falls in proportion.

    Returns:
        the :class:`Initialization`; its score is ``1 - rms error / (10% of the arm
        length in pixels)``, clamped to ``[0, 1]``.

    Raises:
        ShapeError: keypoints not ``(2, 3, 2)``.
        ValueRangeError: NaN or infinite keypoints.
        InitializationError: coincident shoulders, or keypoints outside the image.

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 240, 320)
        >>> truth = torch.tensor([[0.3, 0.2, -0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])
        >>> init = initialize_from_keypoints(keypoints_2d(truth, body, cam), body, (240, 320))
        >>> bool((init.keypoints - keypoints_2d(truth, body, cam)).abs().max() < 1.0)
        True
    """
    body = body or ArmBody()
    kp = as_float_tensor(keypoints, "keypoints").to(torch.float32)
    check_shape(kp, (2, 3, 2), "keypoints")
    check_finite(kp, "keypoints")
    if image_size is not None:
        h, w = image_size
        lo, hi = kp.amin((0, 1)), kp.amax((0, 1))
        if bool((lo < -0.5 * w).any()) or bool(hi[0] > 1.5 * w) or bool(hi[1] > 1.5 * h):
            raise InitializationError(
                f"keypoints span u {float(lo[0]):.0f}..{float(hi[0]):.0f}, v "
                f"{float(lo[1]):.0f}..{float(hi[1]):.0f}: far outside the {h}x{w} image"
                " (are u and v swapped, or the coordinates normalised?)"
            )
    yaw = camera.yaw if camera is not None else yaw
    shoulders = kp[:, 0]
    width = float((shoulders[0] - shoulders[1]).norm())
    span = 2 * body.shoulder_half_width * max(abs(math.cos(yaw)), 0.2)
    bones = torch.stack([(kp[:, 1] - kp[:, 0]).norm(dim=-1) / body.upper_arm_length,
                         (kp[:, 2] - kp[:, 1]).norm(dim=-1) / body.forearm_length])
    if camera is None:
        if width < 1e-3:
            raise InitializationError("the two shoulder keypoints coincide; give both "
                                      "shoulders' pixel positions")
        # A bone never projects longer than it is, so the longest gives a lower bound.
        scale0 = max(width / span, float(bones.max()))
        center0 = shoulders.mean(0)
    else:
        scale0, center0 = camera.scale, torch.tensor(camera.center)
    arm_px = body.arm_length * scale0
    seeds = _keypoint_seeds(model, 96)
    prior_poses = candidate_poses(model, 192).float() if model is not None else None

    def residual(angles: torch.Tensor, s: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        px = _project(forward_kinematics(angles, body), s, c, yaw)  # (R, A, 3, 2)
        return ((px - kp) ** 2).sum(-1)[..., 1:].sum(-1) / arm_px**2  # (R, A)

    def prior(angles: torch.Tensor) -> torch.Tensor:
        if prior_poses is None:
            return torch.zeros(angles.shape[:-1])
        d = ((angles.unsqueeze(-2) - prior_poses) ** 2).sum(-1)  # (R, A, N)
        return 1e-3 * d.amin(-1)

    n = seeds.shape[0]
    s_fixed = torch.full((n,), scale0)
    c_fixed = center0.expand(n, 2)
    a = seeds.unsqueeze(1).expand(n, 2, 4).clone().requires_grad_(True)
    opt = _Adam([(a, 0.05)])
    for _ in range(steps):  # phase 1: every seed, camera fixed, arms independent
        opt.step((residual(a, s_fixed, c_fixed) + prior(a)).sum())
    with torch.no_grad():
        cost = residual(a, s_fixed, c_fixed) + prior(a)  # (S, A)
        best = cost.argmin(0)
        start = torch.stack([a[best[0], 0], a[best[1], 1]])[None]
    a = start.clone().requires_grad_(True)
    log_s = torch.zeros(1, requires_grad=True)
    shift = torch.zeros(1, 2, requires_grad=True)
    groups = [(a, 0.02)]
    if camera is None:
        groups += [(log_s, 0.005), (shift, 0.005)]
    opt = _Adam(groups)

    def cam_of() -> tuple[torch.Tensor, torch.Tensor]:
        return scale0 * log_s.exp(), center0[None] + scale0 * shift

    for _ in range(steps):  # phase 2: both arms and the camera together
        s, c = cam_of()
        opt.step((residual(a, s, c) + prior(a)).sum())
    with torch.no_grad():
        s, c = cam_of()
        cam = camera if camera is not None else Camera(
            scale=float(s[0]), center=(float(c[0, 0]), float(c[0, 1])), yaw=yaw)
        angles = a.detach()[0]
        pred = keypoints_2d(angles, body, cam)
        rms = float(((pred - kp) ** 2).sum(-1).mean().sqrt())
    arm_now = body.arm_length * cam.scale
    score = max(0.0, 1.0 - rms / (0.1 * arm_now))
    return Initialization(
        angles=angles, camera=cam, score=score, low_score=score < min_score, keypoints=pred,
        terms={"rms_px": rms, "rms_pct_arm": 100 * rms / arm_now},
    )
