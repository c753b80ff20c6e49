"""Full-skeleton kinematics of an ASF skeleton, and two-arm bodies built from it.

An Acclaim ASF skeleton (:class:`AsfSkeleton`, read by
:func:`torchballet.data.parse_asf`) is a tree of bones with a rest ``direction``, a
``length``, an ``axis`` frame and degrees of freedom.  Conventions (the usual ones
for CMU data):

* all angles kept here are **degrees**;
* a bone's local rotation is ``C M C^-1`` with ``C`` its ``axis`` rotation (the axis
  order ``XYZ`` means ``C = Rz Ry Rx``, the first letter applied first) and ``M`` the
  product of its dof rotations in dof order (first-listed applied first);
* a bone's global rotation is its parent's global rotation times its local rotation,
  and its end point is the parent's end point plus ``length * R_global @ direction``;
* the root uses ``order``, ``axis``, ``position`` and ``orientation`` of ``:root``;
* lengths are in ASF units; CMU files say ``length 0.45``, meaning that a value
  divided by 0.45 is in inches, so ``metres = value * 0.0254 / length_unit``
  (:attr:`AsfSkeleton.metres_per_unit`). The CMU humerus of subject 05 is then
  0.316 m long.

:func:`skeleton_fk` is the full-skeleton forward kinematics;
:func:`body_from_skeleton` takes the arm geometry of a skeleton into an
:class:`~torchballet.body.kinematics.ArmBody` for the two-arm chain of
:mod:`torchballet.body.kinematics`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import torch

from torchballet.body.kinematics import ArmBody, rot_x, rot_y, rot_z
from torchballet.errors import ConfigError, ParseError

__all__ = [
    "ARM_JOINTS",
    "AsfBone",
    "AsfSkeleton",
    "skeleton_fk",
    "body_from_skeleton",
    "check_arm_joints",
]

#: Metres per inch; CMU ASF lengths are inches times the ``:units length`` value.
INCH = 0.0254

#: Per arm (0 right, 1 left) the humerus and radius joint names of a CMU skeleton.
ARM_JOINTS: tuple[tuple[str, str], tuple[str, str]] = (
    ("rhumerus", "rradius"),
    ("lhumerus", "lradius"),
)

ROT_DOFS = ("rx", "ry", "rz")


@dataclass(frozen=True)
class AsfBone:
    """One bone of an ASF skeleton.

    Attributes:
        name: the bone (and AMC joint) name, e.g. ``"rhumerus"``.
        direction: rest direction ``(x, y, z)`` in the global frame (as written).
        length: length in ASF units (see :attr:`AsfSkeleton.metres_per_unit`).
        axis: the ``axis`` angles in degrees, in the order of ``axis_order``'s letters
            (``axis[0]`` about ``axis_order[0]``, ...).
        axis_order: the ``axis`` order, a permutation of ``"XYZ"``.
        dof: the degrees of freedom in file order, e.g. ``("rx", "ry", "rz")``.
        limits: per dof the ``(low, high)`` limits in degrees (empty when not given).
        parent: the parent bone name, ``"root"`` for the top bones.
        line: the line of the file where the bone's block begins.
    """

    name: str
    direction: tuple[float, float, float]
    length: float
    axis: tuple[float, float, float]
    axis_order: str
    dof: tuple[str, ...]
    limits: tuple[tuple[float, float], ...]
    parent: str
    line: int = 0


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed ASF skeleton.

    Attributes:
        name: the ``:name`` entry.
        bones: bone name to :class:`AsfBone`, parents before children.
        children: bone name (or ``"root"``) to its children names, file order.
        root_order: the root's dofs in AMC order, e.g. ``("tx", ..., "rz")``.
        root_axis: the root's ``axis`` order (applies to ``orientation``).
        root_position: the root's rest position in ASF units.
        root_orientation: the root's ``orientation`` angles in degrees.
        length_unit: the ``:units length`` value (0.45 in CMU files).
        path: the file it came from, for messages.
    """

    name: str
    bones: Mapping[str, AsfBone]
    children: Mapping[str, tuple[str, ...]]
    root_order: tuple[str, ...]
    root_axis: str = "XYZ"
    root_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    root_orientation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    length_unit: float = 1.0
    path: str | None = None

    @property
    def metres_per_unit(self) -> float:
        """Metres per ASF length unit under the CMU convention (``0.0254 / length_unit``)."""
        return INCH / self.length_unit

    def dof(self, joint: str) -> tuple[str, ...]:
        """The dofs of ``joint`` (``"root"`` or a bone name) in AMC value order."""
        return self.root_order if joint == "root" else self.bones[joint].dof

    @property
    def joints(self) -> tuple[str, ...]:
        """``"root"`` and all bone names."""
        return ("root", *self.bones)


_AXIS_ROT = {"X": rot_x, "Y": rot_y, "Z": rot_z}


def _rotation(angles_deg: torch.Tensor, order: str) -> torch.Tensor:
    """``R_{order[-1]} ... R_{order[0]}`` for degrees ``(..., len(order))`` -> ``(..., 3, 3)``."""
    rad = torch.deg2rad(angles_deg)
    out = torch.eye(3, dtype=rad.dtype).expand(*rad.shape[:-1], 3, 3)
    for i, letter in enumerate(order):
        out = _AXIS_ROT[letter](rad[..., i]) @ out  # first letter applied first
    return out


def _axis_matrix(axis: tuple[float, float, float], order: str) -> torch.Tensor:
    return _rotation(torch.tensor(axis, dtype=torch.float64), order)


# --------------------------------------------------------------------------- FK


def _broadcast(shapes: Sequence[tuple[int, ...]]) -> tuple[int, ...]:
    # torch.broadcast_shapes would import sympy (about a second) on first use.
    ndim = max((len(x) for x in shapes), default=0)
    out = [1] * ndim
    for shape in shapes:
        for i, size in enumerate(shape, start=ndim - len(shape)):
            if size != 1:
                if out[i] not in (1, size):
                    raise ConfigError(f"skeleton_fk: leading shapes {shapes} do not broadcast")
                out[i] = size
    return tuple(out)


def skeleton_fk(
    skeleton: AsfSkeleton, frame_values: Mapping[str, torch.Tensor | Sequence[float]]
) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """Full-skeleton forward kinematics (ASF convention, see the module docstring).

    Args:
        skeleton: the skeleton.
        frame_values: joint name to its values in dof order with shape
            :math:`(..., n_{dof})` (degrees; root translations in ASF units), e.g. one
            AMC frame. Joints left out are at zero. All leading shapes must broadcast.

    Returns:
        ``"root"`` and every bone name to ``(position, rotation)``, float64 with shapes
        :math:`(..., 3)` and :math:`(..., 3, 3)`: the bone's end point in ASF units
        and its global rotation.

    Raises:
        ConfigError: for an unknown joint or a wrong number of values.
    """
    vals: dict[str, torch.Tensor] = {}
    for j, v in frame_values.items():
        if j not in skeleton.joints:
            raise ConfigError(f"skeleton_fk: unknown joint {j!r}")
        t = torch.as_tensor(v, dtype=torch.float64)
        k = len(skeleton.dof(j))
        if t.dim() == 0 or t.shape[-1] != k:
            raise ConfigError(
                f"skeleton_fk: joint {j!r} needs {k} values per frame, got shape {tuple(t.shape)}"
            )
        vals[j] = t
    batch = _broadcast([tuple(v.shape[:-1]) for v in vals.values()])

    def motion(j: str, dof: tuple[str, ...]) -> torch.Tensor:
        m = torch.eye(3, dtype=torch.float64).expand(*batch, 3, 3)
        if j not in vals:
            return m
        v = torch.deg2rad(vals[j])
        for i, d in enumerate(dof):
            if d.startswith("r"):
                m = _AXIS_ROT[d[1].upper()](v[..., i]) @ m  # first-listed applied first
        return m

    out: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}
    c = _axis_matrix(skeleton.root_orientation, skeleton.root_axis)
    rot = c @ motion("root", skeleton.root_order) @ c.T
    pos = torch.tensor(skeleton.root_position, dtype=torch.float64).expand(*batch, 3).clone()
    if "root" in vals:
        for i, d in enumerate(skeleton.root_order):
            if d.startswith("t"):
                pos[..., "xyz".index(d[1])] += vals["root"][..., i].expand(batch)
    out["root"] = (pos, rot)
    for b in skeleton.bones.values():
        ppos, prot = out[b.parent]
        c = _axis_matrix(b.axis, b.axis_order)
        grot = prot @ c @ motion(b.name, b.dof) @ c.T
        rest = torch.tensor(b.direction, dtype=torch.float64)
        out[b.name] = (ppos + b.length * (grot @ rest), grot)
    return out


def check_arm_joints(skeleton: AsfSkeleton) -> None:
    """Raise :class:`ParseError` unless both arms have a humerus (rx ry rz) and a radius (rx)."""
    for humerus, radius in ARM_JOINTS:
        for joint, need in ((humerus, ROT_DOFS), (radius, ("rx",))):
            if joint not in skeleton.bones:
                raise ParseError(f"skeleton lacks the arm joint {joint!r}", skeleton.path)
            lacking = [d for d in need if d not in skeleton.bones[joint].dof]
            if lacking:
                raise ParseError(f"arm joint {joint!r} lacks dofs {lacking}", skeleton.path)


def _unit(d: tuple[float, float, float], what: str, path: str | None) -> tuple[float, float, float]:
    norm = math.sqrt(sum(x * x for x in d))
    if not (norm > 0 and math.isfinite(norm)):
        raise ParseError(f"{what} has a zero (or overflowing) direction", path)
    return (d[0] / norm, d[1] / norm, d[2] / norm)


def body_from_skeleton(skeleton: AsfSkeleton, base: ArmBody | None = None) -> ArmBody:
    """An :class:`~torchballet.body.ArmBody` with the arm geometry of an ASF skeleton.

    Taken from the skeleton (lengths converted to metres with
    :attr:`AsfSkeleton.metres_per_unit`, the mean of the two arms):

    * ``upper_arm_length``: the humerus;
    * ``forearm_length``: the radius plus the wrist bone when there is one (CMU's
      ``wrist`` bone continues the forearm along the radius direction and only
      twists it), so the wrist keypoint is where the hand begins;
    * ``hand_length``: hand plus fingers bones, when present;
    * ``shoulder_half_width``: ``|length * direction_x|`` of the clavicles, when present;
    * per arm the humerus and radius ``axis`` matrices and unit rest directions, the
      left arm's stored mirrored (``S C S`` and ``S d``, ``S = diag(-1, 1, 1)``).

    Everything else (radii, torso, head) comes from ``base`` (defaults when ``None``).

    Args:
        skeleton: a parsed skeleton.
        base: the body whose other fields are kept.

    Returns:
        the body.

    Raises:
        ParseError: when the skeleton lacks the arm joints.
    """
    sk = skeleton
    check_arm_joints(sk)
    base = base or ArmBody()
    m = sk.metres_per_unit
    s = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    bones = sk.bones

    def length(*names: str) -> float:
        return sum(bones[b].length for b in names if b in bones) * m

    def tup3(x: torch.Tensor) -> tuple[tuple[float, ...], ...]:
        return tuple(tuple(float(v) for v in row) for row in x.tolist())

    upper = 0.5 * (length("rhumerus") + length("lhumerus"))
    fore = 0.5 * (length("rradius", "rwrist") + length("lradius", "lwrist"))
    fields: dict[str, object] = {"upper_arm_length": upper, "forearm_length": fore}
    if all(b in bones for b in ("rhand", "lhand")):
        fields["hand_length"] = 0.5 * (length("rhand", "rfingers") + length("lhand", "lfingers"))
    if all(b in bones for b in ("rclavicle", "lclavicle")):
        fields["shoulder_half_width"] = (
            0.5
            * m
            * sum(abs(bones[b].length * bones[b].direction[0]) for b in ("rclavicle", "lclavicle"))
        )
    h_axes: list[tuple[tuple[float, ...], ...]] = []
    f_axes: list[tuple[tuple[float, ...], ...]] = []
    h_dirs: list[tuple[float, ...]] = []
    f_dirs: list[tuple[float, ...]] = []
    for arm, (humerus, radius) in enumerate(ARM_JOINTS):
        for bone, axes, dirs in ((bones[humerus], h_axes, h_dirs), (bones[radius], f_axes, f_dirs)):
            c = _axis_matrix(bone.axis, bone.axis_order)
            d = torch.tensor(_unit(bone.direction, bone.name, sk.path), dtype=torch.float64)
            if arm == 1:
                c, d = s @ c @ s, s @ d
            axes.append(tup3(c))
            dirs.append(tuple(float(v) for v in d.tolist()))
    fields.update(
        humerus_axis=tuple(h_axes),
        radius_axis=tuple(f_axes),
        humerus_direction=tuple(h_dirs),
        radius_direction=tuple(f_dirs),
    )
    return replace(base, **fields)  # type: ignore[arg-type]
