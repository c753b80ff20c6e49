"""Automatic first-frame initialisation: the dancer's camera and first pose (issue 12).

:func:`initialize` finds where the dancer stands, how large she is and how her arms
are held in one frame, without user input. One score runs through it, the
**segmentation score**: how much better the frame's colours are explained by two
colour histograms, one for the model's silhouette and one for the rest of the frame,
than by one for all (the pixel count times the mutual information of colour and
"inside the silhouette"). A silhouette that swallows backdrop or clutter mixes their
colours into the dancer's; one that misses part of her mixes hers into the rest.
It needs no model of the background and no foreground colour given in advance.

1. **Camera.** A box template of the parts that do not move (head, neck, torso,
   shoulders, legs) is scored for every centre of a search grid and a range of scales
   by per-colour summed-area tables (a ``4^3``-colour palette); templates whose head
   leaves the frame are ruled out, and a weak log-normal prior on the scale around
   :meth:`Camera.fit_to_image`'s framing breaks ties the image leaves open. The best
   distinct cameras go on.
2. **Pose.** For each of those cameras, its own colour model (fixed parts against the
   rest) gives every pixel the log-odds of being the dancer; per arm, every learned
   pose (the frames of each primitive's mean trajectory, static poses included) is
   scored by the log-odds its silhouette adds to the rest of the body plus the image
   likelihood's edge term (:class:`~torchballet.likelihood.image.ImageLikelihood`); the
   two arms are chosen by coordinate ascent.
3. **Refinement.** Gradient steps of the whole-model segmentation score (a soft
   silhouette, differentiable in the angles and the camera) on a coarse and then a
   fine grid, then of the angles with the edge term added.

The score, in ``[0, 1]``, is the Dice overlap of the fitted silhouette and the
pixels its colour model calls the dancer, times how strongly its colours stand out
(the segmentation score per unit of body area against ``InitConfig.contrast_level``);
a fit below ``InitConfig.min_score`` is flagged ``low_score``. A constant frame, or
one where nothing dancer-sized stands out, raises
:class:`~torchballet.errors.InitializationError`.

:func:`initialize_from_keypoints` turns clicked or detected 2-D shoulder, elbow and
wrist pixels into angles and a camera by a differentiable inverse-kinematics fit.
:func:`foreground_logit` (a border colour model) is a diagnostic and an optional
extra term (``InitConfig.border_weight``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.errors import InitializationError, ShapeError
from torchballet.initialize._silhouette import _Grid, foreground_logit
from torchballet.initialize.camera_search import (
    _camera_candidates,
    _check_person,
    _torso_for_camera,
)
from torchballet.initialize.config import InitConfig
from torchballet.initialize.pose_search import _pose_search, candidate_poses
from torchballet.initialize.refine import _agreement, _objective_terms, _refine
from torchballet.initialize.result import Initialization
from torchballet.learn.model import MotionModel

__all__ = ["initialize"]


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
        >>> from torchballet.render import render_video
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 96, 128)
        >>> frame = render_video(torch.zeros(1, 2, 4), body, cam, height=96, width=128)[0]
        >>> init = initialize(frame, model, body, config=InitConfig(refine_steps=0))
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
