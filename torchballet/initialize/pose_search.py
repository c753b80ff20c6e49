"""Stage 2 of :func:`~torchballet.initialize.initialize`: how the arms are held.

For each camera of the search, its own colour model (fixed parts against the rest)
gives every pixel the log-odds of being the dancer; per arm, every learned pose
(:func:`candidate_poses`: the frames of each primitive's mean trajectory, static
poses included) is scored by the log-odds its silhouette adds to the rest of the body
plus the image likelihood's edge term (:class:`_EdgeTerm`, from
:class:`~torchballet.likelihood.image.ImageLikelihood`); the two arms are chosen by
coordinate ascent.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.initialize._silhouette import (
    _arm_masks,
    _arm_points,
    _care,
    _colour_logit,
    _Figure,
    _fit_score,
    _Grid,
    _project,
    _static_outside,
)
from torchballet.initialize.camera_search import _scale_penalty
from torchballet.initialize.config import InitConfig
from torchballet.learn.model import MotionModel
from torchballet.likelihood.image import ImageLikelihood

__all__ = ["candidate_poses"]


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
        # Learned at the zero pose, which is not the dancer's: widths fitted there would
        # be fitted to the wrong lines, so the width fit is off whatever the configuration.
        self.lik = ImageLikelihood(body, camera, replace(cfg.likelihood, fit_widths=False))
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
