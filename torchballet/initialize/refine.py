"""Stage 3 of :func:`~torchballet.initialize.initialize`: gradient refinement and agreement.

Gradient steps of the whole-model segmentation score (a soft silhouette,
differentiable in the angles and the camera) on a coarse and then a fine grid, then
of the angles with the edge term added (:func:`_refine`); the fitted silhouette's
Dice overlap with the pixels its colour model calls the dancer (:func:`_agreement`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch

from torchballet.body.camera import Camera
from torchballet.initialize._silhouette import (
    _Adam,
    _care,
    _colour_logit,
    _Figure,
    _fit_score,
    _Grid,
    _silhouette,
)
from torchballet.initialize.camera_search import _scale_penalty
from torchballet.initialize.config import InitConfig
from torchballet.initialize.pose_search import _EdgeTerm, _Fit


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
