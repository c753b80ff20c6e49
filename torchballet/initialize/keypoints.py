"""Initialisation from what a user can give: 2-D shoulder, elbow and wrist pixels.

:func:`initialize_from_keypoints` fits the joint angles and the camera to clicked
(or detected) keypoints by a differentiable inverse-kinematics fit; it is also
exported from :mod:`torchballet.initialize`.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import InitializationError
from torchballet.initialize._silhouette import _Adam, _project
from torchballet.initialize.pose_search import candidate_poses
from torchballet.initialize.result import Initialization
from torchballet.learn.model import MotionModel

__all__ = ["initialize_from_keypoints"]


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
