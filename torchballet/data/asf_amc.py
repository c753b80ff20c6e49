"""CMU ASF/AMC reader, full-skeleton forward kinematics and arm bodies from skeletons.

An Acclaim ASF file describes a skeleton (bones with a rest ``direction``, a
``length``, an ``axis`` frame and degrees of freedom, and a parent hierarchy); an AMC
file holds per-frame values of those degrees of freedom, in degrees for the CMU
database. :func:`load_amc` reads both into a :class:`~torchballet.data.MotionClip`
whose ``angles`` follow the arm convention of :mod:`torchballet.body.kinematics`.

Conventions (the usual ones for CMU data):

* all angles kept here are **degrees** (values of files whose units say radians are
  converted on reading);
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
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import torch

from torchballet.body.kinematics import ArmBody, rot_x, rot_y, rot_z
from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError, ParseError

__all__ = [
    "AsfBone",
    "AsfSkeleton",
    "AmcMotion",
    "MocapSkeleton",
    "parse_asf",
    "parse_amc",
    "skeleton_fk",
    "load_amc",
    "body_from_asf",
    "ARM_JOINTS",
]

PathLike = str | os.PathLike[str]

#: Metres per inch; CMU ASF lengths are inches times the ``:units length`` value.
_INCH = 0.0254

#: Per arm (0 right, 1 left) the humerus and radius joint names of a CMU skeleton.
ARM_JOINTS: tuple[tuple[str, str], tuple[str, str]] = (
    ("rhumerus", "rradius"),
    ("lhumerus", "lradius"),
)

_ROT_DOFS = ("rx", "ry", "rz")
_ROOT_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
_BONE_KEYS = ("id", "name", "direction", "length", "axis", "dof", "limits", "bodymass", "cofmass")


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
        return _INCH / self.length_unit

    def dof(self, joint: str) -> tuple[str, ...]:
        """The dofs of ``joint`` (``"root"`` or a bone name) in AMC value order."""
        return self.root_order if joint == "root" else self.bones[joint].dof

    @property
    def joints(self) -> tuple[str, ...]:
        """``"root"`` and all bone names."""
        return ("root", *self.bones)


@dataclass(frozen=True)
class AmcMotion:
    """Per-frame values of every joint of an AMC file.

    Attributes:
        values: joint name (``"root"`` and bones with dofs) to its raw values with
            shape :math:`(T, n_{dof})`, float64, in the joint's dof order; rotations
            in degrees, translations in ASF units.
        frame_numbers: the frame numbers written in the file, shape :math:`(T,)`.
        path: the file it came from, for messages.
    """

    values: Mapping[str, torch.Tensor]
    frame_numbers: torch.Tensor
    path: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.frame_numbers.shape[0])


@dataclass(frozen=True)
class MocapSkeleton:
    """The full skeleton of an ASF/AMC clip (stored in :attr:`MotionClip.skeleton`).

    Attributes:
        asf: the parsed skeleton.
        motion: the raw per-frame degrees of every joint.
    """

    asf: AsfSkeleton
    motion: AmcMotion

    def fk(
        self, frames: int | slice | torch.Tensor | None = None
    ) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
        """Full-skeleton forward kinematics of some frames (see :func:`skeleton_fk`).

        Args:
            frames: an index, slice or index tensor into the ``T`` frames; all when ``None``.

        Returns:
            bone name (and ``"root"``) to ``(position, rotation)`` with shapes
            :math:`(..., 3)` and :math:`(..., 3, 3)`, ``...`` the selected frames.
        """
        sel = slice(None) if frames is None else frames
        return skeleton_fk(self.asf, {j: v[sel] for j, v in self.motion.values.items()})


# --------------------------------------------------------------------------- helpers


def _read_text(path: PathLike) -> tuple[str, list[str]]:
    p = os.fspath(path)
    # latin-1 never fails to decode: stray bytes become tokens that fail as numbers.
    with open(p, encoding="latin-1", newline=None) as fh:
        return p, fh.read().splitlines()


def _float(tok: str, path: str, line: int, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise ParseError(f"{what}: {tok!r} is not a number", path, line) from None
    if not math.isfinite(v):
        raise ParseError(f"{what}: {tok!r} is not a finite number", path, line)
    return v


def _floats(toks: Sequence[str], n: int, path: str, line: int, what: str) -> tuple[float, ...]:
    if len(toks) != n:
        raise ParseError(
            f"{what} needs {n} numbers, got {len(toks)}: {' '.join(toks)!r}", path, line
        )
    return tuple(_float(t, path, line, what) for t in toks)


def _vec3(toks: Sequence[str], path: str, line: int, what: str) -> tuple[float, float, float]:
    x, y, z = _floats(toks, 3, path, line, what)
    return (x, y, z)


def _axis_order(tok: str, path: str, line: int) -> str:
    order = tok.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ParseError(f"axis order must be a permutation of XYZ, got {tok!r}", path, line)
    return order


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


# --------------------------------------------------------------------------- ASF


@dataclass
class _BoneDraft:
    line: int
    fields: dict[str, object] = field(default_factory=dict)
    limit_tokens: list[str] = field(default_factory=list)
    in_limits: bool = False


def _finish_bone(d: _BoneDraft, path: str) -> dict[str, object]:
    f = d.fields
    for key in ("name", "direction", "length", "axis"):
        if key not in f:
            raise ParseError(f"bone block lacks its {key!r} entry", path, d.line)
    dof = f.get("dof", ())
    assert isinstance(dof, tuple)
    limits: tuple[tuple[float, float], ...] = ()
    if d.limit_tokens:
        text = " ".join(d.limit_tokens).replace("(", " ( ").replace(")", " ) ").split()
        pairs: list[tuple[float, float]] = []
        i = 0
        while i < len(text):
            if text[i] != "(" or i + 3 >= len(text) or text[i + 3] != ")":
                raise ParseError(
                    f"limits must be '(low high)' pairs, got {' '.join(d.limit_tokens)!r}",
                    path,
                    d.line,
                )
            lo, hi = (_limit(t, path, d.line) for t in text[i + 1 : i + 3])
            pairs.append((lo, hi))
            i += 4
        if len(pairs) != len(dof):
            raise ParseError(
                f"bone {f['name']!r} has {len(dof)} dofs but {len(pairs)} limits", path, d.line
            )
        limits = tuple(pairs)
    f["limits"] = limits
    f["dof"] = dof
    f["line"] = d.line
    return f


def _limit(tok: str, path: str, line: int) -> float:
    # Limits may be infinite ("(-inf inf)") in some ASF files.
    return float(tok) if tok.lower() in ("inf", "-inf") else _float(tok, path, line, "limits")


def parse_asf(path: PathLike) -> AsfSkeleton:
    """Read an Acclaim ASF skeleton file (as written by the CMU database).

    Args:
        path: the ``.asf`` file.

    Returns:
        the skeleton; angles in degrees, lengths in ASF units.

    Raises:
        ParseError: with file and line when the file is malformed: no ``:root``,
            ``:bonedata`` or ``:hierarchy`` section, a bad number, an unknown keyword,
            an unterminated block, a bone missing from or repeated in the hierarchy.

    Example:
        >>> sk = parse_asf("05.asf")  # doctest: +SKIP
        >>> sk.bones["rhumerus"].dof  # doctest: +SKIP
        ('rx', 'ry', 'rz')
    """
    p, lines = _read_text(path)
    section: str | None = None
    seen: set[str] = set()
    name = ""
    length_unit = 1.0
    angle_scale = 1.0  # to degrees
    root: dict[str, object] = {}
    bones: dict[str, dict[str, object]] = {}
    draft: _BoneDraft | None = None
    hier_open = False
    hier_done = False
    hierarchy: list[tuple[int, list[str]]] = []

    for n, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        toks = s.split()
        if s.startswith(":"):
            if draft is not None:
                raise ParseError(f"bone block begun at line {draft.line} has no 'end'", p, n)
            if hier_open:
                raise ParseError(":hierarchy block has no 'end'", p, n)
            section = toks[0][1:].lower()
            if section in seen and section in ("root", "bonedata", "hierarchy", "units"):
                raise ParseError(f"section :{section} appears twice", p, n)
            seen.add(section)
            if section == "name":
                name = " ".join(toks[1:])
            continue
        if section is None:
            raise ParseError(f"content before the first ':' section: {s!r}", p, n)
        key = toks[0].lower()
        if section == "units":
            if key == "length":
                length_unit = _floats(toks[1:], 1, p, n, "units length")[0]
                if length_unit <= 0:
                    raise ParseError(f"units length must be positive, got {length_unit}", p, n)
            elif key == "angle":
                unit = toks[1].lower() if len(toks) == 2 else ""
                if unit not in ("deg", "rad"):
                    raise ParseError(f"units angle must be 'deg' or 'rad', got {s!r}", p, n)
                angle_scale = 1.0 if unit == "deg" else 180.0 / math.pi
            elif key == "mass":
                _floats(toks[1:], 1, p, n, "units mass")
            else:
                raise ParseError(f"unknown :units entry {toks[0]!r}", p, n)
        elif section == "root":
            if key == "order":
                order = tuple(t.lower() for t in toks[1:])
                bad = [t for t in order if t not in _ROOT_DOFS]
                if bad or len(set(order)) != len(order):
                    raise ParseError(
                        f"root order must use distinct TX TY TZ RX RY RZ, got {s!r}", p, n
                    )
                root["order"] = order
            elif key == "axis":
                if len(toks) != 2:
                    raise ParseError(f"root axis needs one order like XYZ, got {s!r}", p, n)
                root["axis"] = _axis_order(toks[1], p, n)
            elif key == "position":
                root["position"] = _vec3(toks[1:], p, n, "root position")
            elif key == "orientation":
                root["orientation"] = _vec3(toks[1:], p, n, "root orientation")
            else:
                raise ParseError(f"unknown :root entry {toks[0]!r}", p, n)
        elif section == "bonedata":
            if key == "begin":
                if draft is not None:
                    raise ParseError(
                        f"'begin' inside the bone block begun at line {draft.line}", p, n
                    )
                draft = _BoneDraft(line=n)
                continue
            if draft is None:
                raise ParseError(f"{s!r} outside a begin/end bone block", p, n)
            if key == "end":
                f = _finish_bone(draft, p)
                bname = str(f["name"])
                if bname in bones or bname == "root":
                    raise ParseError(f"bone name {bname!r} is repeated or reserved", p, draft.line)
                bones[bname] = f
                draft = None
                continue
            if s.startswith("(") and draft.in_limits:
                draft.limit_tokens.append(s)
                continue
            draft.in_limits = False
            if key not in _BONE_KEYS:
                raise ParseError(f"unknown bone keyword {toks[0]!r}", p, n)
            if key in draft.fields:
                raise ParseError(f"bone entry {key!r} given twice", p, n)
            if key == "name":
                if len(toks) != 2:
                    raise ParseError(f"bone name must be one word, got {s!r}", p, n)
                draft.fields["name"] = toks[1]
            elif key == "direction":
                draft.fields["direction"] = _vec3(toks[1:], p, n, "bone direction")
            elif key == "length":
                length = _floats(toks[1:], 1, p, n, "bone length")[0]
                if length < 0:
                    raise ParseError(f"bone length must be >= 0, got {length}", p, n)
                draft.fields["length"] = length
            elif key == "axis":
                if len(toks) != 5:
                    raise ParseError(
                        f"bone axis needs 3 angles and an order like XYZ, got {s!r}", p, n
                    )
                ax = _vec3(toks[1:4], p, n, "bone axis")
                draft.fields["axis"] = (
                    ax[0] * angle_scale,
                    ax[1] * angle_scale,
                    ax[2] * angle_scale,
                )
                draft.fields["axis_order"] = _axis_order(toks[4], p, n)
            elif key == "dof":
                dof = tuple(t.lower() for t in toks[1:])
                if not dof or any(t not in _ROT_DOFS for t in dof) or len(set(dof)) != len(dof):
                    raise ParseError(f"bone dof must be distinct rx ry rz, got {s!r}", p, n)
                draft.fields["dof"] = dof
            elif key == "limits":
                draft.fields["limits"] = True
                draft.in_limits = True
                if len(toks) > 1:
                    draft.limit_tokens.append(" ".join(toks[1:]))
            # id, bodymass, cofmass: not needed
            else:
                draft.fields[key] = toks[1:]
        elif section == "hierarchy":
            if key == "begin":
                if hier_open or hier_done:
                    raise ParseError("second 'begin' in :hierarchy", p, n)
                hier_open = True
            elif key == "end":
                if not hier_open:
                    raise ParseError("'end' without 'begin' in :hierarchy", p, n)
                hier_open, hier_done = False, True
            elif not hier_open:
                raise ParseError(f"hierarchy line {s!r} outside begin/end", p, n)
            else:
                if len(toks) < 2:
                    raise ParseError(f"hierarchy line needs a parent and children, got {s!r}", p, n)
                hierarchy.append((n, toks))
        # :version, :documentation and unknown sections are skipped.
    end = len(lines)
    if not lines or not any(x.strip() for x in lines):
        raise ParseError("empty ASF file", p)
    if draft is not None:
        raise ParseError(f"bone block begun at line {draft.line} has no 'end'", p, end)
    if hier_open:
        raise ParseError(":hierarchy block has no 'end'", p, end)
    for sec in ("root", "bonedata", "hierarchy"):
        if sec not in seen:
            raise ParseError(f"missing :{sec} section", p)
    if "order" not in root:
        raise ParseError(":root has no 'order' entry", p)
    if not bones:
        raise ParseError(":bonedata defines no bones", p)

    parent: dict[str, str] = {}
    children: dict[str, list[str]] = {"root": []}
    for n, toks in hierarchy:
        par = toks[0]
        if par != "root" and par not in bones:
            raise ParseError(f"hierarchy names unknown parent {par!r}", p, n)
        for ch in toks[1:]:
            if ch not in bones:
                raise ParseError(f"hierarchy names unknown bone {ch!r}", p, n)
            if ch in parent:
                raise ParseError(f"bone {ch!r} has two parents ({parent[ch]!r} and {par!r})", p, n)
            parent[ch] = par
            children.setdefault(par, []).append(ch)
    # Breadth-first from the root: parents before children; unreachable bones are errors.
    ordered: list[str] = []
    frontier = ["root"]
    while frontier:
        nxt: list[str] = []
        for b in frontier:
            for ch in children.get(b, []):
                ordered.append(ch)
                nxt.append(ch)
        frontier = nxt
    missing = [b for b in bones if b not in set(ordered)]
    if missing:
        raise ParseError(f"bones not connected to the root in :hierarchy: {missing[:5]}", p)

    out: dict[str, AsfBone] = {}
    for b in ordered:
        f = bones[b]
        out[b] = AsfBone(
            name=b,
            direction=f["direction"],  # type: ignore[arg-type]
            length=float(f["length"]),  # type: ignore[arg-type]
            axis=f["axis"],  # type: ignore[arg-type]
            axis_order=str(f["axis_order"]),
            dof=f["dof"],  # type: ignore[arg-type]
            limits=tuple((lo * angle_scale, hi * angle_scale) for lo, hi in f["limits"]),  # type: ignore[attr-defined]
            parent=parent[b],
            line=int(f["line"]),  # type: ignore[call-overload]
        )
    orient = root.get("orientation", (0.0, 0.0, 0.0))
    assert isinstance(orient, tuple)
    return AsfSkeleton(
        name=name,
        bones=out,
        children={k: tuple(v) for k, v in children.items()},
        root_order=root["order"],  # type: ignore[arg-type]
        root_axis=str(root.get("axis", "XYZ")),
        root_position=root.get("position", (0.0, 0.0, 0.0)),  # type: ignore[arg-type]
        root_orientation=(
            orient[0] * angle_scale,
            orient[1] * angle_scale,
            orient[2] * angle_scale,
        ),
        length_unit=length_unit,
        path=p,
    )


# --------------------------------------------------------------------------- AMC


def parse_amc(path: PathLike, skeleton: AsfSkeleton) -> AmcMotion:
    """Read an AMC motion file for ``skeleton``.

    Every frame must list every joint that has dofs (``root`` included), each once,
    with one value per dof; frame numbers must count up by one.

    Args:
        path: the ``.amc`` file.
        skeleton: its skeleton, from :func:`parse_asf`.

    Returns:
        the raw values of every joint (rotations in degrees).

    Raises:
        ParseError: with file and line for an empty file, an unknown joint, a wrong
            number of values, a non-numeric or non-finite value, frame numbers out of
            order, a joint missing from a frame (also a truncated last frame), or a
            joint given twice in one frame.
    """
    p, lines = _read_text(path)
    n_dof = {j: len(skeleton.dof(j)) for j in skeleton.joints}
    required = [j for j, k in n_dof.items() if k > 0]
    rows: dict[str, list[tuple[float, ...]]] = {j: [] for j in required}
    frames: list[int] = []
    frame_line = 0
    current: set[str] = set()
    scale = 1.0  # radians files are converted to degrees

    def close_frame(at: int) -> None:
        lacking = [j for j in required if j not in current]
        if lacking:
            last = "truncated last frame: " if at == len(lines) else ""
            raise ParseError(
                f"{last}frame {frames[-1]} (begun at line {frame_line}) lacks joints {lacking[:6]}",
                p,
                at,
            )

    for n, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith(":"):
            if frames:
                raise ParseError(f"header keyword {s!r} after the first frame", p, n)
            kw = s.split()[0].upper()
            if kw == ":RADIANS":
                scale = 180.0 / math.pi
            elif kw == ":DEGREES":
                scale = 1.0
            continue
        toks = s.split()
        if len(toks) == 1 and toks[0].isascii() and toks[0].isdigit():
            num = int(toks[0])
            if frames:
                close_frame(n)
                if num != frames[-1] + 1:
                    raise ParseError(
                        f"frame numbers out of order: frame {num} after frame {frames[-1]}", p, n
                    )
            frames.append(num)
            frame_line = n
            current = set()
            continue
        joint = toks[0]
        if joint not in n_dof:
            if len(toks) == 1:
                raise ParseError(f"expected a frame number or a joint line, got {s!r}", p, n)
            known = ", ".join(list(skeleton.joints)[:8])
            raise ParseError(f"unknown joint {joint!r} (skeleton has {known}, ...)", p, n)
        if not frames:
            raise ParseError(f"joint line {s!r} before the first frame number", p, n)
        if joint in current:
            raise ParseError(f"joint {joint!r} given twice in frame {frames[-1]}", p, n)
        k = n_dof[joint]
        if k == 0:
            if len(toks) != 1:
                raise ParseError(f"joint {joint!r} has no dofs but the line has values", p, n)
            current.add(joint)
            continue
        try:  # fast path; the checked one below names the bad token
            vals = tuple(map(float, toks[1:]))
            ok = len(vals) == k and math.isfinite(sum(vals))
        except ValueError:
            ok = False
        if not ok:
            what = f"joint {joint!r} ({' '.join(skeleton.dof(joint))})"
            vals = _floats(toks[1:], k, p, n, what)
            if not math.isfinite(sum(vals)):
                raise ParseError(f"{what}: values too large: {s!r}", p, n)
        rows[joint].append(vals)
        current.add(joint)
    if not frames:
        raise ParseError("no frames in AMC file (empty or header only)", p, len(lines) or None)
    close_frame(len(lines))

    values: dict[str, torch.Tensor] = {}
    for j in required:
        v = torch.tensor(rows[j], dtype=torch.float64).reshape(len(frames), n_dof[j])
        if scale != 1.0:
            rot = torch.tensor([d.startswith("r") for d in skeleton.dof(j)])
            v[:, rot] *= scale
        values[j] = v
    return AmcMotion(values=values, frame_numbers=torch.tensor(frames, dtype=torch.int64), path=p)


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


# --------------------------------------------------------------------------- clips


def _check_arm_joints(skeleton: AsfSkeleton) -> None:
    for humerus, radius in ARM_JOINTS:
        for joint, need in ((humerus, _ROT_DOFS), (radius, ("rx",))):
            if joint not in skeleton.bones:
                raise ParseError(f"skeleton lacks the arm joint {joint!r}", skeleton.path)
            lacking = [d for d in need if d not in skeleton.bones[joint].dof]
            if lacking:
                raise ParseError(f"arm joint {joint!r} lacks dofs {lacking}", skeleton.path)


def _arm_angles(skeleton: AsfSkeleton, motion: AmcMotion) -> torch.Tensor:
    """Per frame the arm angles ``(T, A=2, J=4)`` in radians, left arm mirrored."""
    arms = []
    for humerus, radius in ARM_JOINTS:
        hd, rd = skeleton.dof(humerus), skeleton.dof(radius)
        h = motion.values[humerus][:, [hd.index(d) for d in _ROT_DOFS]]
        e = motion.values[radius][:, [rd.index("rx")]]
        arms.append(torch.cat([h, e], dim=-1))
    ang = torch.deg2rad(torch.stack(arms, dim=1))
    ang[:, 1, 1:3] = -ang[:, 1, 1:3]  # left arm mirrored: (rx, -ry, -rz, elbow)
    return ang


def load_amc(
    asf_path: PathLike | AsfSkeleton,
    amc_path: PathLike,
    fps: float = 120.0,
    name: str | None = None,
) -> MotionClip:
    """Load a CMU ASF/AMC pair as a two-arm motion clip.

    Args:
        asf_path: the skeleton ``.asf`` file, or an already parsed skeleton.
        amc_path: the motion ``.amc`` file.
        fps: the frame rate (AMC files do not store it; CMU captures at 120).
        name: the clip name; the AMC file's stem when ``None``.

    Returns:
        a clip with float32 ``angles`` of shape :math:`(T, A=2, J=4)` in radians: arm 0
        right, arm 1 left (stored mirrored, ``(rx, -ry, -rz, elbow)``), per arm the
        humerus ``rx ry rz`` and the radius ``rx``; ``skeleton`` is a
        :class:`MocapSkeleton` with the full skeleton and the raw degrees.

    Raises:
        ParseError: for a malformed file or a skeleton without both arms.
        ConfigError: for a non-positive ``fps``.

    Example:
        >>> clip = load_amc("05.asf", "05_02.amc")  # doctest: +SKIP
        >>> clip.angles.shape  # doctest: +SKIP
        torch.Size([1123, 2, 4])
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"fps must be a positive finite number, got {fps}")
    sk = asf_path if isinstance(asf_path, AsfSkeleton) else parse_asf(asf_path)
    _check_arm_joints(sk)
    motion = parse_amc(amc_path, sk)
    angles = _arm_angles(sk, motion).to(torch.float32)
    bad = ~torch.isfinite(angles)
    if bool(bad.any()):
        t, arm, j = (int(i) for i in torch.nonzero(bad)[0])
        raise ParseError(
            f"frame {int(motion.frame_numbers[t])}: {ARM_JOINTS[arm][min(j, 3) // 3]} value "
            "is too large for float32 angles",
            motion.path,
        )
    return MotionClip(
        angles=angles,
        fps=float(fps),
        name=name if name is not None else Path(amc_path).stem,
        skeleton=MocapSkeleton(asf=sk, motion=motion),
    )


def _unit(d: tuple[float, float, float], what: str, path: str | None) -> tuple[float, float, float]:
    norm = math.sqrt(sum(x * x for x in d))
    if not norm > 0:
        raise ParseError(f"{what} has a zero direction", path)
    return (d[0] / norm, d[1] / norm, d[2] / norm)


def body_from_asf(skeleton: AsfSkeleton | PathLike, base: ArmBody | None = None) -> ArmBody:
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
        skeleton: a parsed skeleton or an ``.asf`` path.
        base: the body whose other fields are kept.

    Returns:
        the body.

    Raises:
        ParseError: when the skeleton lacks the arm joints.
    """
    sk = skeleton if isinstance(skeleton, AsfSkeleton) else parse_asf(skeleton)
    _check_arm_joints(sk)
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
