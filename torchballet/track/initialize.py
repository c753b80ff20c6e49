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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError, InitializationError, ShapeError
from torchballet.learn.model import MotionModel
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
from torchballet.track._silhouette import (
    _Adam,
    _arm_masks,
    _arm_points,
    _care,
    _colour_logit,
    _Figure,
    _figure,
    _fit_score,
    _Grid,
    _project,
    _silhouette,
    _static_outside,
    _template_boxes,
    _template_scores,
    foreground_logit,
)
from torchballet.track.keypoint_init import initialize_from_keypoints

__all__ = [
    "InitConfig",
    "Initialization",
    "initialize",
    "initialize_from_keypoints",
    "candidate_poses",
    "foreground_logit",
]

_EDGE_ONLY = ImageLikelihoodConfig(texture_model="kl", edge_contrast=False, fit_widths=False)


@dataclass(frozen=True)
class InitConfig:
    """Hyper-parameters of :func:`initialize`.

    Chosen on synthetic-ballet renders (held-out seeds 2000+, default style), except
    ``scale_prior``, switched on after looking at frame 0 of the real video in
    ``../shared/data/real`` (see ``docs/results/init.md``).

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
        score: agreement of the fitted silhouette with the foreground times its colour
            contrast, in ``[0, 1]`` (see the module docstring).
        low_score: ``score`` is below the threshold: check the pose before tracking.
        keypoints: shoulder, elbow and wrist pixels, shape :math:`(A=2, 3, 2)`.
        terms: the parts of the fit (silhouette, edge, precision, recall, ...).
        foreground: the border colour model's log-odds map (a diagnostic), shape
            :math:`(H, W)`, or ``None``.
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

# -------------------------------------------------------------------- stage 1: camera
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

# ---------------------------------------------------------------------- stage 2: pose
@dataclass
class _Fit:
    """One candidate fit: camera, poses, silhouette body and its objective."""

    objective: float
    camera: Camera
    angles: torch.Tensor  # (A, J)
    body: _Figure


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
