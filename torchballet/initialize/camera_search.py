"""Stage 1 of :func:`~torchballet.initialize.initialize`: where the dancer stands, how large.

A box template of the parts that do not move (head, neck, torso, shoulders, legs) is
scored for every centre of the search grid and a range of scales by per-colour
summed-area tables; templates whose head leaves the frame are ruled out, and a weak
log-normal prior on the scale (:func:`_scale_penalty`) around
:meth:`~torchballet.body.camera.Camera.fit_to_image`'s framing breaks ties the image
leaves open. The best distinct cameras go on to the pose search.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import InitializationError
from torchballet.initialize._silhouette import (
    _Figure,
    _figure,
    _Grid,
    _template_boxes,
    _template_scores,
)
from torchballet.initialize.config import InitConfig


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


def _scale_penalty(scale: torch.Tensor, base: float, cfg: InitConfig) -> torch.Tensor:
    """Negative log prior of camera scales (objective units), see ``InitConfig.scale_prior``."""
    if cfg.scale_prior is None:
        return torch.zeros_like(scale)
    z = torch.log(scale / base) / cfg.scale_prior
    return 0.5 * cfg.scale_prior_weight * z * z
