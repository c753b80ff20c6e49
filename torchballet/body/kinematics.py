"""Forward kinematics of the two-arm body model.

Angle convention (radians), shape ``(..., A=2, J=4)``:

* arm 0 is the right arm, arm 1 the left arm;
* per arm ``[shoulder_rx, shoulder_ry, shoulder_rz, elbow_rx]``: the CMU ASF/AMC
  humerus ``rx ry rz`` and radius ``rx`` degrees of freedom, in radians;
* the left arm is *mirrored*: its stored angles are ``(rx, -ry, -rz, elbow)`` of the
  raw AMC values, so that mirror-symmetric poses of the two arms have equal values.

Body frame (metres): ``x`` to the dancer's left, ``y`` up, ``z`` forward (towards a
frontal camera). The origin is the base of the neck, between the shoulders.

Chain (ASF convention, column vectors): with ``C`` the bone's ``axis`` rotation and
``M = Rz(rz) Ry(ry) Rx(rx)`` its motion rotation, the humerus rotation in the frame of
its parent (the clavicle) is ``R_h = C_h M C_h^-1``; the elbow is
``shoulder + L_upper R_h d_h``; the forearm rotation is ``R_f = R_h C_f Rx(e) C_f^-1``
and the wrist ``elbow + L_fore R_f d_f``. The left arm is computed as a right arm from
its mirrored angles and reflected by ``S = diag(-1, 1, 1)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import torch

from torchballet._checks import check_shape

__all__ = [
    "ArmBody",
    "euler_xyz",
    "rot_x",
    "rot_y",
    "rot_z",
    "forward_kinematics",
    "MIRROR",
]

#: Reflection across the sagittal plane, ``x -> -x``.
MIRROR = (-1.0, 1.0, 1.0)


def rot_x(a: torch.Tensor) -> torch.Tensor:
    """Rotation matrices about x for angles ``a`` of shape ``(...)`` -> ``(..., 3, 3)``."""
    c, s = torch.cos(a), torch.sin(a)
    o, z = torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([o, z, z, z, c, -s, z, s, c], dim=-1).reshape(*a.shape, 3, 3)


def rot_y(a: torch.Tensor) -> torch.Tensor:
    """Rotation matrices about y for angles ``a`` of shape ``(...)`` -> ``(..., 3, 3)``."""
    c, s = torch.cos(a), torch.sin(a)
    o, z = torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([c, z, s, z, o, z, -s, z, c], dim=-1).reshape(*a.shape, 3, 3)


def rot_z(a: torch.Tensor) -> torch.Tensor:
    """Rotation matrices about z for angles ``a`` of shape ``(...)`` -> ``(..., 3, 3)``."""
    c, s = torch.cos(a), torch.sin(a)
    o, z = torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([c, -s, z, s, c, z, z, z, o], dim=-1).reshape(*a.shape, 3, 3)


def euler_xyz(angles: torch.Tensor) -> torch.Tensor:
    """ASF ``XYZ`` Euler rotation ``Rz(z) Ry(y) Rx(x)``.

    Args:
        angles: radians with shape :math:`(..., 3)` as ``(x, y, z)``.

    Returns:
        rotation matrices with shape :math:`(..., 3, 3)`.
    """
    return rot_z(angles[..., 2]) @ rot_y(angles[..., 1]) @ rot_x(angles[..., 0])


def _deg_axis(x: float, y: float, z: float) -> tuple[tuple[float, ...], ...]:
    m = euler_xyz(
        torch.tensor([math.radians(x), math.radians(y), math.radians(z)], dtype=torch.float64)
    )
    return tuple(tuple(float(v) for v in row) for row in m.tolist())


# CMU skeletons: right humerus and radius use ``axis -180 30 90 XYZ`` and direction -x.
_CMU_R_AXIS = _deg_axis(-180.0, 30.0, 90.0)
_CMU_R_DIR = (-1.0, 0.0, 0.0)


@dataclass(frozen=True)
class ArmBody:
    """Two-arm upper-body model: torso, shoulders, arms as truncated cylinders.

    Lengths in metres (adult defaults). The bone axes and rest directions are those
    of a CMU skeleton's *right* arm; the left arm's are stored mirrored (``S C S`` and
    ``S d``), so one chain serves both arms. Use :func:`torchballet.data.body_from_asf`
    to take them from an ASF file.

    Attributes:
        shoulder_half_width: distance of each shoulder from the body midline.
        upper_arm_length: shoulder to elbow.
        forearm_length: elbow to wrist.
        upper_arm_radius: radius of the upper-arm cylinder at the shoulder.
        upper_arm_radius_end: radius at the elbow (truncated cylinder / cone).
        forearm_radius: radius of the forearm cylinder at the elbow.
        forearm_radius_end: radius at the wrist.
        torso_height: neck base to hips.
        torso_half_width: half width of the torso.
        head_radius: radius of the head disc.
        hand_length: wrist to finger tips.
        humerus_axis: per arm the 3x3 ASF axis rotation of the humerus (mirrored for arm 1).
        radius_axis: per arm the 3x3 ASF axis rotation of the radius (mirrored for arm 1).
        humerus_direction: per arm the rest direction of the humerus (mirrored for arm 1).
        radius_direction: per arm the rest direction of the radius (mirrored for arm 1).
    """

    shoulder_half_width: float = 0.19
    upper_arm_length: float = 0.30
    forearm_length: float = 0.26
    upper_arm_radius: float = 0.050
    upper_arm_radius_end: float = 0.040
    forearm_radius: float = 0.040
    forearm_radius_end: float = 0.030
    torso_height: float = 0.55
    torso_half_width: float = 0.16
    head_radius: float = 0.11
    hand_length: float = 0.09
    humerus_axis: tuple[tuple[tuple[float, ...], ...], ...] = field(
        default=(_CMU_R_AXIS, _CMU_R_AXIS)
    )
    radius_axis: tuple[tuple[tuple[float, ...], ...], ...] = field(
        default=(_CMU_R_AXIS, _CMU_R_AXIS)
    )
    humerus_direction: tuple[tuple[float, ...], ...] = (_CMU_R_DIR, _CMU_R_DIR)
    radius_direction: tuple[tuple[float, ...], ...] = (_CMU_R_DIR, _CMU_R_DIR)

    @property
    def arm_length(self) -> float:
        """Shoulder to wrist length of a straight arm."""
        return self.upper_arm_length + self.forearm_length

    def shoulders(
        self, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """Shoulder positions, shape :math:`(A=2, 3)` (right at ``-x``, left at ``+x``)."""
        w = self.shoulder_half_width
        return torch.tensor([[-w, 0.0, 0.0], [w, 0.0, 0.0]], dtype=dtype, device=device)

    def chain_tensors(
        self, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
    ) -> dict[str, torch.Tensor]:
        """The chain constants as tensors: axes ``(2, 3, 3)``, directions ``(2, 3)``."""
        return {
            "C_h": torch.tensor(self.humerus_axis, dtype=dtype, device=device),
            "C_f": torch.tensor(self.radius_axis, dtype=dtype, device=device),
            "d_h": torch.tensor(self.humerus_direction, dtype=dtype, device=device),
            "d_f": torch.tensor(self.radius_direction, dtype=dtype, device=device),
        }


def forward_kinematics(angles: torch.Tensor, body: ArmBody | None = None) -> torch.Tensor:
    """3-D shoulder, elbow and wrist positions of both arms in the body frame.

    Args:
        angles: joint angles in radians with shape :math:`(..., A=2, J=4)`.
        body: the body model; adult defaults when ``None``.

    Returns:
        positions in metres with shape :math:`(..., A=2, 3, 3)`: per arm the rows
        shoulder, elbow, wrist, each ``(x, y, z)``.

    Example:
        >>> fk = forward_kinematics(torch.zeros(5, 2, 4))
        >>> fk.shape
        torch.Size([5, 2, 3, 3])
    """
    check_shape(angles, ("...", 2, 4), "angles")
    if not angles.is_floating_point():
        angles = angles.to(torch.float32)
    body = body or ArmBody()
    c_h, v_h, g, v_f, base = _chain_constants(body, angles.dtype, angles.device)
    # The chain applied to vectors, never building the 3x3 matrices per pose (same
    # values as the matrix products in the module docstring):
    #   R_h d_h = C_h M (C_h^T d_h),  R_f d_f = C_h M (C_h^T C_f) Rx(e) (C_f^T d_f).
    cos, sin = torch.cos(angles), torch.sin(angles)  # (..., 2, 4)
    c_x, c_y, c_z, c_e = cos.unsqueeze(-1).unbind(-2)  # each (..., 2, 1)
    s_x, s_y, s_z, s_e = sin.unsqueeze(-1).unbind(-2)
    f_x, f_y, f_z = v_f.unbind(-2)  # (2, 1) each: Rx(e) of the forearm rest direction
    w = torch.cat([f_x.expand_as(c_e), f_y * c_e - f_z * s_e, f_y * s_e + f_z * c_e], -1)
    w = (w.unsqueeze(-2) * g).sum(-1)  # (..., 2, 3)
    x, y, z = torch.stack([v_h.expand_as(w), w], dim=-2).unbind(-1)  # (..., 2, 2 bones)
    # M = Rz Ry Rx applied to both bone vectors at once.
    y, z = y * c_x - z * s_x, y * s_x + z * c_x
    x, z = x * c_y + z * s_y, z * c_y - x * s_y
    x, y = x * c_z - y * s_z, x * s_z + y * c_z
    rotated = torch.stack([x, y, z], dim=-1)  # (..., 2, 2 bones, 3)
    # C_h, times the bone lengths and the mirror of arm 1 (folded into the constant).
    bones = (rotated.unsqueeze(-2) * c_h).sum(-1)  # (..., 2, 2 bones, 3)
    elbow = base + bones[..., 0, :]
    wrist = elbow + bones[..., 1, :]
    return torch.stack([base.expand_as(elbow), elbow, wrist], dim=-2)


@functools.lru_cache(maxsize=32)
def _chain_constants(
    body: ArmBody, dtype: torch.dtype, device: torch.device
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pose-independent chain tensors of :func:`forward_kinematics`, made once.

    Returns ``C_h`` scaled per bone by its length and per arm by the mirror
    ``(2, 2 bones, 3, 3)``, ``C_h^T d_h`` ``(2, 3)``, ``C_h^T C_f`` ``(2, 3, 3)``,
    ``C_f^T d_f`` ``(2, 3, 1)`` and the mirrored shoulders ``(2, 3)``.
    """
    k = body.chain_tensors(torch.float64)
    c_h, c_f, d_h, d_f = k["C_h"], k["C_f"], k["d_h"], k["d_f"]
    v_h = (c_h.transpose(-1, -2) @ d_h.unsqueeze(-1)).squeeze(-1)
    g = c_h.transpose(-1, -2) @ c_f
    v_f = (c_f.transpose(-1, -2) @ d_f.unsqueeze(-1)).squeeze(-1).unsqueeze(-1)
    sign = torch.tensor([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]], dtype=torch.float64)
    lengths = torch.tensor([body.upper_arm_length, body.forearm_length], dtype=torch.float64)
    c_scaled = c_h[:, None] * lengths[None, :, None, None] * sign[:, None, :, None]
    shoulder = body.shoulders(torch.float64)[0] * sign  # both arms computed at -x
    return tuple(  # type: ignore[return-value]
        t.to(dtype=dtype, device=device) for t in (c_scaled, v_h, g, v_f, shoulder)
    )
