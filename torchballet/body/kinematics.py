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
    dtype, device = angles.dtype, angles.device
    k = body.chain_tensors(dtype, device)
    c_h, c_f, d_h, d_f = k["C_h"], k["C_f"], k["d_h"], k["d_f"]
    m = euler_xyz(angles[..., :3])  # (..., 2, 3, 3)
    r_h = c_h @ m @ c_h.transpose(-1, -2)
    r_f = r_h @ c_f @ rot_x(angles[..., 3]) @ c_f.transpose(-1, -2)
    # Both arms in right-arm form: the shoulder at -x.
    shoulder = body.shoulders(dtype, device)[0].expand(*angles.shape[:-1], 3)
    elbow = shoulder + body.upper_arm_length * (r_h @ d_h.unsqueeze(-1)).squeeze(-1)
    wrist = elbow + body.forearm_length * (r_f @ d_f.unsqueeze(-1)).squeeze(-1)
    pts = torch.stack([shoulder, elbow, wrist], dim=-2)  # (..., 2, 3, 3)
    # Arm 1 was computed in mirrored (right-arm) form: reflect it back.
    sign = torch.ones(2, 1, 3, dtype=dtype, device=device)
    sign[1, 0, 0] = -1.0
    return pts * sign
