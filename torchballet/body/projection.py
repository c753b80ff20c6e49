"""Cylinder arm model projected to the image: boundary lines, block grids, foreshortening.

Each of the four limbs (right upper arm, right forearm, left upper arm, left forearm)
is a truncated cylinder around the bone axis, with a radius at each end. Under the
scaled orthographic camera of :class:`~torchballet.body.camera.Camera` the silhouette
of such a cylinder is its projected axis offset perpendicularly in the image by
``+- radius * scale`` (seed paper, section 3.2). The ratio of projected to full
length is the foreshortening used by the distortion factor (section 3.3).

Limb order everywhere: ``0`` right upper arm, ``1`` right forearm, ``2`` left upper
arm, ``3`` left forearm (arm-major, as in the angles ``(A=2, J=4)``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import torch

from torchballet._checks import check_shape
from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError

__all__ = [
    "LIMB_NAMES",
    "LimbProjection",
    "limb_axes",
    "limb_radii",
    "limb_silhouettes",
    "project_limbs",
    "torso_lines",
]

#: Names of the four limbs in the order used by every ``(..., 4, ...)`` tensor.
LIMB_NAMES = ("right_upper_arm", "right_forearm", "left_upper_arm", "left_forearm")

# Guards the image direction of a limb seen end-on (pixels squared).
_EPS_LEN2 = 1e-6


class LimbProjection(NamedTuple):
    """The four projected limbs of a batch of poses (leading dims ``...``, e.g. ``(B, P)``).

    Attributes:
        axes: projected bone axes, start and end point in pixels, shape
            :math:`(..., 4, 2, 2)` (limb, end, uv).
        boundaries: the two silhouette lines of each truncated cylinder, shape
            :math:`(..., 4, 2, 2, 2)` (limb, side, end, uv); side 0 is offset along
            the left-hand image normal of the axis, side 1 along the right-hand one.
        length_ratio: projected length / full length in ``[0, 1]``, shape :math:`(..., 4)`.
        samples: texture sample points in pixels, shape
            :math:`(..., 4, n_blocks, n_samples, 2)`; blocks are ordered along-major.
    """

    axes: torch.Tensor
    boundaries: torch.Tensor
    length_ratio: torch.Tensor
    samples: torch.Tensor


def limb_radii(body: ArmBody, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Cylinder radii at start and end of each limb in metres, shape :math:`(4, 2)`."""
    upper = [body.upper_arm_radius, body.upper_arm_radius_end]
    fore = [body.forearm_radius, body.forearm_radius_end]
    return torch.tensor([upper, fore, upper, fore], dtype=dtype)


def _unit_grid(
    blocks_along: int,
    blocks_across: int,
    samples_along: int,
    samples_across: int,
    dtype: torch.dtype,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Limb-local sample coordinates ``t`` in (0, 1) along, ``s`` in (-1, 1) across.

    Returns two tensors of shape ``(n_blocks, n_samples)``, blocks along-major, each
    block's samples at the centres of a regular sub-grid.
    """
    na, nc = blocks_along * samples_along, blocks_across * samples_across
    t = (torch.arange(na, dtype=dtype) + 0.5) / na
    s = (torch.arange(nc, dtype=dtype) + 0.5) / nc * 2.0 - 1.0
    t = t.reshape(blocks_along, 1, samples_along, 1).expand(-1, blocks_across, -1, samples_across)
    s = s.reshape(1, blocks_across, 1, samples_across).expand(blocks_along, -1, samples_along, -1)
    shape = (blocks_along * blocks_across, samples_along * samples_across)
    return t.reshape(shape), s.reshape(shape)


@functools.lru_cache(maxsize=32)
def _constants(
    body: ArmBody,
    camera: Camera,
    grid: tuple[int, int, int, int],
    dtype: torch.dtype,
    device: torch.device,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pose-independent tensors, made once per (body, camera, grid, dtype, device).

    Returns the full limb lengths in pixels ``(4,)``, the signed radius offsets
    ``(4, side, end, 1)`` and the sample coefficients ``(4, n_blocks, n_samples, 3)`` of
    ``(start, vec, normal)``.
    """
    full = torch.tensor([body.upper_arm_length, body.forearm_length] * 2, dtype=dtype)
    radius_px = limb_radii(body, dtype) * camera.scale  # (4, 2) start/end
    sides = torch.tensor([1.0, -1.0], dtype=dtype).reshape(1, 2, 1, 1)
    side_offset = sides * radius_px.reshape(4, 1, 2, 1)
    t, s = _unit_grid(*grid, dtype)
    r0, r1 = radius_px[:, :1, None], radius_px[:, 1:, None]
    r_t = r0 + (r1 - r0) * t  # (4, n_blocks, n_samples)
    coef = torch.stack([torch.ones_like(r_t), t.expand_as(r_t), s * r_t], dim=-1)
    return (
        (full * camera.scale).to(device),
        side_offset.to(device),
        coef.to(device),
    )


def limb_axes(angles: torch.Tensor, body: ArmBody, camera: Camera) -> torch.Tensor:
    """Projected bone axes of the four limbs, start and end point in pixels.

    Args:
        angles: joint angles in radians with shape :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.

    Returns:
        shape :math:`(..., 4, 2, 2)` (limb, end, uv), limbs arm-major.
    """
    joints = project_points(forward_kinematics(angles, body), camera)  # (..., 2, 3, 2)
    # Limbs arm-major: (shoulder, elbow), (elbow, wrist) for each arm.
    starts = joints[..., :2, :]  # (..., 2, 2, 2)
    ends = joints[..., 1:, :]
    return torch.stack([starts, ends], dim=-2).reshape(*angles.shape[:-2], 4, 2, 2)


def _normals(vec: torch.Tensor, len2: torch.Tensor) -> torch.Tensor:
    """Left-hand unit image normals ``(..., 4, 2)`` of axis vectors (guarded end-on)."""
    direction = vec / torch.sqrt(len2 + _EPS_LEN2)
    return torch.stack([-direction[..., 1], direction[..., 0]], dim=-1)


def _offset_sides(
    axes: torch.Tensor, normal: torch.Tensor, side_offset: torch.Tensor
) -> torch.Tensor:
    """``(..., 4, side, end, uv)``: axis end + side * radius(end) * normal."""
    return axes.unsqueeze(-3) + side_offset * normal[..., None, None, :]


def limb_silhouettes(
    angles: torch.Tensor, body: ArmBody, camera: Camera, radius_scale: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The silhouette lines of the four truncated-cylinder limbs (sec. 3.2).

    Under the scaled orthographic camera a cylinder's silhouette lines are its
    projected axis offset by ``+- radius * scale`` along the image normal; the same
    lines as :attr:`LimbProjection.boundaries`.

    Args:
        angles: joint angles in radians with shape :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.
        radius_scale: factor on the radii (a thicker-drawn figure).

    Returns:
        ``(axes, lines, radii)``: axes :math:`(..., 4, 2, 2)` (limb, end, uv), lines
        :math:`(..., 4, 2, 2, 2)` (limb, side, end, uv; side 0 along the left-hand
        normal) and the radii in pixels :math:`(4, 2)` (limb, end).

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 240, 320)
        >>> limb_silhouettes(torch.zeros(3, 2, 4), ArmBody(), cam)[1].shape
        torch.Size([3, 4, 2, 2, 2])
    """
    check_shape(angles, ("...", 2, 4), "angles")
    axes = limb_axes(angles, body, camera)
    vec = axes[..., 1, :] - axes[..., 0, :]
    normal = _normals(vec, (vec * vec).sum(-1, keepdim=True))
    radii = limb_radii(body, angles.dtype) * (camera.scale * radius_scale)  # (4, 2)
    sides = torch.tensor([1.0, -1.0], dtype=angles.dtype).reshape(1, 2, 1, 1)
    side_offset = (sides * radii.reshape(4, 1, 2, 1)).to(angles.device)
    return axes, _offset_sides(axes, normal, side_offset), radii


def project_limbs(
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    blocks_along: int = 3,
    blocks_across: int = 2,
    samples_along: int = 3,
    samples_across: int = 3,
) -> LimbProjection:
    """Project the cylinder limbs of a batch of poses.

    Args:
        angles: joint angles in radians with shape :math:`(..., A=2, J=4)`, e.g.
            ``(B, P, 2, 4)``.
        body: the body model (lengths, radii).
        camera: the scaled orthographic camera.
        blocks_along: texture blocks along each limb.
        blocks_across: texture blocks across each limb.
        samples_along: sample points per block along the limb.
        samples_across: sample points per block across the limb.

    Returns:
        the :class:`LimbProjection`; ``n_blocks = blocks_along * blocks_across``,
        ``n_samples = samples_along * samples_across``.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 240, 320)
        >>> proj = project_limbs(torch.zeros(2, 5, 2, 4), ArmBody(), cam)
        >>> proj.boundaries.shape, proj.samples.shape
        (torch.Size([2, 5, 4, 2, 2, 2]), torch.Size([2, 5, 4, 6, 9, 2]))
    """
    check_shape(angles, ("...", 2, 4), "angles")
    if min(blocks_along, blocks_across, samples_along, samples_across) < 1:
        raise ConfigError(
            "blocks_along, blocks_across, samples_along and samples_across must be >= 1, got "
            f"{(blocks_along, blocks_across, samples_along, samples_across)}"
        )
    dtype, dev = angles.dtype, angles.device
    axes = limb_axes(angles, body, camera)
    vec = axes[..., 1, :] - axes[..., 0, :]  # (..., 4, 2)
    len2 = (vec * vec).sum(-1, keepdim=True)
    normal = _normals(vec, len2)
    grid = (blocks_along, blocks_across, samples_along, samples_across)
    full, side_offset, coef = _constants(body, camera, grid, dtype, dev)
    ratio = (torch.sqrt(len2.squeeze(-1) + _EPS_LEN2) / full).clamp(0.0, 1.0)
    boundaries = _offset_sides(axes, normal, side_offset)
    # sample = start + t * vec + s * r(t) * normal, as one contraction over the basis
    basis = torch.stack([axes[..., 0, :], vec, normal], dim=-2)  # (..., 4, 3, 2)
    samples = torch.einsum("lkmc,...lcu->...lkmu", coef, basis)
    return LimbProjection(axes=axes, boundaries=boundaries, length_ratio=ratio, samples=samples)


def torso_lines(body: ArmBody, camera: Camera, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Outline of the torso box (neck base down to the hips) as image lines.

    The torso is fixed in the body frame: a flat box of half width
    ``body.torso_half_width`` from the shoulder line down by ``body.torso_height``.

    Args:
        body: the body model.
        camera: the camera.
        dtype: floating dtype of the result.

    Returns:
        the four outline lines (the dancer's right side, bottom, left side, top) in
        pixels, shape
        :math:`(4, 2, 2)` (line, end, uv).
    """
    w, h = body.torso_half_width, body.torso_height
    corners = torch.tensor(
        [[-w, 0.0, 0.0], [-w, -h, 0.0], [w, -h, 0.0], [w, 0.0, 0.0]], dtype=dtype
    )
    px = project_points(corners, camera)  # (4, 2)
    return torch.stack([px, px.roll(-1, dims=0)], dim=1)
