"""Soft silhouettes of the body model and the segmentation score (for initialisation).

The pieces :mod:`torchballet.initialize` searches and refines with:

* :class:`_Grid`: a frame area-averaged to a search grid, with its colour bins;
* :func:`foreground_logit`: a border colour model's per-pixel log-odds (a diagnostic);
* box templates of the parts that do not move, scored for every centre and scale by
  per-colour summed-area tables (:func:`_template_scores`);
* soft, differentiable silhouettes of torso, yoke, neck, head, legs and arms as
  tapered capsules, for cameras given as tensors (:func:`_silhouette`);
* the segmentation score (:func:`_segmentation_score`): the colour log-likelihood
  gain of explaining the frame by one histogram inside a silhouette and one outside;
* a plain Adam (:class:`_Adam`).

Shapes use the glossary: ``R`` candidate fits, ``G`` grid pixels, ``A`` arms.
Private to the package: the names may change with the initialisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch

from torchballet._checks import check_shape
from torchballet.body.kinematics import ArmBody, forward_kinematics

__all__ = ["foreground_logit"]

_NECK_TOP = 0.07  # metres above the neck base, as drawn by the renderer
_HEAD_RISE = 0.85  # head centre at _NECK_TOP + _HEAD_RISE * head_radius
_WAIST = 0.35  # metres below the neck base: the torso below, hips and legs, is not modelled
_LOGIT_CLAMP = 3.0
_SEG_LEVELS = 8  # colour levels per channel of the segmentation score's histograms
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

# -------------------------------------------------------------------- templates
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
