"""The projected arms' silhouettes as pixel masks, for the background and colour models.

:func:`limb_masks` draws each limb and hand of a pose as a tapered capsule (OpenCV,
1/16 pixel precision), grown or shrunk by a margin; :func:`limb_mask_set` draws several
margins from one projection; :func:`torso_mask` is the fixed torso box. All can draw
at the models' reduced resolution (:func:`reduced_grid`). The background learns what
lies away from these masks, the arms' colour models what lies inside them
(:mod:`~torchballet.likelihood.appearance`).
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
import torch

from torchballet._checks import check_shape
from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.body.projection import torso_lines

__all__ = [
    "N_PARTS",
    "limb_masks",
    "limb_mask_set",
    "reduced_grid",
    "torso_mask",
]

#: parts of :func:`limb_masks`: the four limbs (projection order), then the two hands.
N_PARTS = 6


def _part_geometry(
    angles: torch.Tensor, body: ArmBody, camera: Camera
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Start, end ``(..., 6, 2)`` pixels and radii ``(6, 2)`` pixels of limbs and hands."""
    joints = project_points(forward_kinematics(angles, body), camera)  # (..., 2, 3, 2)
    elbow_wrist = joints[..., 2, :] - joints[..., 1, :]
    length = torch.sqrt((elbow_wrist * elbow_wrist).sum(-1, keepdim=True) + 1e-6)
    hand_px = body.hand_length * camera.scale
    tips = joints[..., 2, :] + elbow_wrist / length * hand_px  # (..., 2, 2)
    starts = torch.cat([joints[..., 0:2, :], joints[..., 2:3, :]], dim=-2)  # (..., A, 3, 2)
    ends = torch.cat([joints[..., 1:3, :], tips.unsqueeze(-2)], dim=-2)
    # order: R upper, R fore, L upper, L fore, R hand, L hand
    order = [0, 1, 3, 4, 2, 5]
    lead = angles.shape[:-2]
    a = starts.reshape(*lead, 6, 2)[..., order, :]
    b = ends.reshape(*lead, 6, 2)[..., order, :]
    return a, b, _part_radii(body, camera, angles.dtype, angles.device)


@functools.lru_cache(maxsize=8)
def _part_radii(
    body: ArmBody, camera: Camera, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """Start and end radii ``(6, 2)`` in pixels of the parts of :func:`limb_masks`, once."""
    hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end)
    return torch.tensor(
        [
            [body.upper_arm_radius, body.upper_arm_radius_end],
            [body.forearm_radius, body.forearm_radius_end],
            [body.upper_arm_radius, body.upper_arm_radius_end],
            [body.forearm_radius, body.forearm_radius_end],
            [body.forearm_radius_end, hand_r],
            [body.forearm_radius_end, hand_r],
        ],
        dtype=dtype,
        device=device,
    ) * camera.scale


def limb_masks(
    pose: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    height: int,
    width: int,
    *,
    grow: float = 0.0,
    radius_scale: torch.Tensor | None = None,
    stride: int = 1,
) -> torch.Tensor:
    """Pixels inside each projected limb and hand, grown (or shrunk) by ``grow`` pixels.

    Each part is a tapered capsule around its projected axis with the body model's
    radii (the hands: a capsule from the wrist along the forearm, ``hand_length`` long),
    drawn with OpenCV at 1/16 pixel precision (a convex polygon and two discs per part):
    the silhouette of the arms. Negative ``grow`` keeps the pixels deeper inside than
    ``-grow``; a part thinner than that is empty.

    Args:
        pose: radians with shape :math:`(B, A=2, J=4)`.
        body: the body model.
        camera: the camera.
        height: image height ``H``.
        width: image width ``W``.
        grow: pixels added to every radius (negative: removed).
        radius_scale: factors on the four limbs' radii per video, :math:`(B, 4)`
            (e.g. fitted to the video's limb widths); ``None`` keeps the body's.
        stride: the masks are for frames reduced ``stride`` times by averaging
            ``stride x stride`` blocks (see :func:`reduced_grid`); ``height``, ``width``
            are the reduced sizes, ``grow`` stays in full-resolution pixels.

    Returns:
        boolean masks with shape :math:`(B, 6, H, W)`: right upper arm, right forearm,
        left upper arm, left forearm, right hand, left hand.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 48, 64)
        >>> limb_masks(torch.zeros(1, 2, 4), ArmBody(), cam, 48, 64).shape
        torch.Size([1, 6, 48, 64])
    """
    return limb_mask_set(pose, body, camera, height, width, grows=(grow,),
                         radius_scale=radius_scale, stride=stride)[0]


def limb_mask_set(
    pose: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    height: int,
    width: int,
    *,
    grows: tuple[float, ...],
    radius_scale: torch.Tensor | None = None,
    stride: int = 1,
) -> list[torch.Tensor]:
    """:func:`limb_masks` for several growths at once (the projection is made once).

    Returns:
        one boolean mask :math:`(B, 6, H, W)` per entry of ``grows``.
    """
    check_shape(pose, (None, 2, 4), "pose")
    nb = pose.shape[0]
    with torch.no_grad():
        a0, b0, radii = _part_geometry(pose.detach().to(torch.float32).cpu(), body, camera)
    r0 = radii.unsqueeze(0).expand(nb, N_PARTS, 2).clone()  # (B, 6, 2) start/end
    if radius_scale is not None:
        check_shape(radius_scale, (nb, 4), "radius_scale")
        r0[:, :4] *= radius_scale.detach().to(torch.float32).cpu().unsqueeze(-1)
    a, b = reduced_grid(a0, stride), reduced_grid(b0, stride)
    d = b - a
    length = torch.sqrt((d * d).sum(-1, keepdim=True)).clamp(min=1e-6)
    normal = torch.stack([-d[..., 1], d[..., 0]], dim=-1) / length  # (B, 6, 2)
    ends16 = (torch.stack([a, b], dim=2) * 16.0).round().to(torch.int64).numpy()
    out = []
    for grow in grows:
        r = (r0 + grow) / stride
        # polygon a+r0 n, b+r1 n, b-r1 n, a-r0 n; in 1/16 pixels for cv2's shift=4
        poly = torch.stack([a + r[..., :1] * normal, b + r[..., 1:] * normal,
                            b - r[..., 1:] * normal, a - r[..., :1] * normal], dim=2)
        poly16 = (poly * 16.0).round().to(torch.int32).numpy()
        rad16 = (r * 16.0).round().to(torch.int64).numpy()
        masks = np.zeros((nb, N_PARTS, height, width), np.uint8)
        for v in range(nb):  # a handful of parts per video
            for k in range(N_PARTS):
                if rad16[v, k].max() <= 0:
                    continue
                canvas = masks[v, k]
                cv2.fillConvexPoly(canvas, poly16[v, k].reshape(4, 1, 2), 1,
                                   lineType=cv2.LINE_8, shift=4)
                for e in range(2):
                    if rad16[v, k, e] > 0:
                        centre = (int(ends16[v, k, e, 0]), int(ends16[v, k, e, 1]))
                        cv2.circle(canvas, centre, int(rad16[v, k, e]), 1, thickness=-1,
                                   lineType=cv2.LINE_8, shift=4)
        out.append(torch.from_numpy(masks.view(bool)).to(pose.device))
    return out


def reduced_grid(points: torch.Tensor, stride: int) -> torch.Tensor:
    """Full-resolution pixel coordinates ``(..., 2)`` in a frame reduced ``stride`` times.

    Reduced pixel ``j`` averages full pixels ``stride * j .. stride * j + stride - 1``,
    so its centre lies at full coordinate ``stride * j + (stride - 1) / 2``.

    Example:
        >>> reduced_grid(torch.tensor([0.5, 2.5]), 2)
        tensor([0., 1.])
    """
    if stride == 1:
        return points
    return (points - 0.5 * (stride - 1)) / stride


def torso_mask(
    body: ArmBody, camera: Camera, height: int, width: int, grow: float = 0.0, stride: int = 1
) -> torch.Tensor:
    """Pixels inside the body model's torso box grown by ``grow`` pixels.

    The torso does not move but wears the arms' clothing: a background that learned it
    would explain an arm in front of it as well as the torso itself.

    Args:
        body: the body model.
        camera: the camera.
        height: image height ``H``.
        width: image width ``W``.
        grow: pixels added on every side (full resolution).
        stride: as in :func:`limb_masks`.

    Returns:
        a boolean mask with shape :math:`(1, 1, H, W)`.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 48, 64)
        >>> torso_mask(ArmBody(), cam, 48, 64).shape
        torch.Size([1, 1, 48, 64])
    """
    corners = torso_lines(body, camera)[:, 0]  # (4, 2): the box's corners
    lo = reduced_grid(corners.amin(0) - grow, stride)
    hi = reduced_grid(corners.amax(0) + grow, stride)
    ys = torch.arange(height, dtype=torch.float32).reshape(height, 1)
    xs = torch.arange(width, dtype=torch.float32).reshape(1, width)
    inside = (xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1])
    return inside[None, None]
