"""Reading Acclaim ASF skeleton files (as written by the CMU motion-capture database).

:func:`parse_asf` reads the bones, their hierarchy, units and root into an
:class:`~torchballet.body.skeleton.AsfSkeleton` (see :mod:`torchballet.body.skeleton`
for the conventions); :func:`body_from_asf` makes the two-arm body of a skeleton
file.  Every number is checked where it has a physical meaning: finite, a
positive and plausible ``:units length`` (between ``1e-6`` and ``1e6``), positive
bone lengths no longer than 100 m, bone directions of a plausible, non-zero length
(between ``1e-6`` and ``1e6``).  Errors name the file and the line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from torchballet.body.kinematics import ArmBody
from torchballet.body.skeleton import (
    INCH,
    ROT_DOFS,
    AsfBone,
    AsfSkeleton,
    body_from_skeleton,
)
from torchballet.data._text import PathLike, parse_float, parse_floats, parse_vec3, read_lines
from torchballet.errors import ParseError

__all__ = ["parse_asf", "body_from_asf"]

_ROOT_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
_BONE_KEYS = ("id", "name", "direction", "length", "axis", "dof", "limits", "bodymass", "cofmass")
#: Plausible ``:units length`` values and bone direction lengths (CMU: 0.45 and 1).
_SCALE_RANGE = (1e-6, 1e6)
#: The longest plausible bone (metres).
_MAX_BONE_M = 100.0


def _axis_order(tok: str, path: str, line: int) -> str:
    order = tok.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ParseError(f"axis order must be a permutation of XYZ, got {tok!r}", path, line)
    return order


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
    return float(tok) if tok.lower() in ("inf", "-inf") else parse_float(tok, path, line, "limits")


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
    p, lines = read_lines(path)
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
                length_unit = parse_floats(toks[1:], 1, p, n, "units length")[0]
                lo, hi = _SCALE_RANGE
                if not lo <= length_unit <= hi:
                    raise ParseError(
                        f"units length must be positive and plausible (in [{lo:g}, {hi:g}]), "
                        f"got {length_unit:g}",
                        p,
                        n,
                    )
            elif key == "angle":
                unit = toks[1].lower() if len(toks) == 2 else ""
                if unit not in ("deg", "rad"):
                    raise ParseError(f"units angle must be 'deg' or 'rad', got {s!r}", p, n)
                angle_scale = 1.0 if unit == "deg" else 180.0 / math.pi
            elif key == "mass":
                parse_floats(toks[1:], 1, p, n, "units mass")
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
                root["position"] = parse_vec3(toks[1:], p, n, "root position")
            elif key == "orientation":
                root["orientation"] = parse_vec3(toks[1:], p, n, "root orientation")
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
                direction = parse_vec3(toks[1:], p, n, "bone direction")
                norm = math.hypot(*direction)
                lo, hi = _SCALE_RANGE
                if not lo <= norm <= hi:
                    raise ParseError(
                        f"bone direction must have a plausible non-zero length (in [{lo:g}, "
                        f"{hi:g}]), got {norm:g}: {s!r}",
                        p,
                        n,
                    )
                draft.fields["direction"] = direction
            elif key == "length":
                length = parse_floats(toks[1:], 1, p, n, "bone length")[0]
                if not length > 0:
                    raise ParseError(f"bone length must be positive, got {length:g}", p, n)
                draft.fields["length"] = length
                draft.fields["length_line"] = n
            elif key == "axis":
                if len(toks) != 5:
                    raise ParseError(
                        f"bone axis needs 3 angles and an order like XYZ, got {s!r}", p, n
                    )
                ax = parse_vec3(toks[1:4], p, n, "bone axis")
                draft.fields["axis"] = (
                    ax[0] * angle_scale,
                    ax[1] * angle_scale,
                    ax[2] * angle_scale,
                )
                draft.fields["axis_order"] = _axis_order(toks[4], p, n)
            elif key == "dof":
                dof = tuple(t.lower() for t in toks[1:])
                if not dof or any(t not in ROT_DOFS for t in dof) or len(set(dof)) != len(dof):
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
    for bone in out.values():
        metres = bone.length * INCH / length_unit
        if metres > _MAX_BONE_M:
            raise ParseError(
                f"bone {bone.name!r} would be {metres:.3g} m long (length {bone.length:g} with "
                f"units length {length_unit:g}); at most {_MAX_BONE_M:g} m is plausible",
                p,
                int(bones[bone.name]["length_line"]),  # type: ignore[call-overload]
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


def body_from_asf(skeleton: AsfSkeleton | PathLike, base: ArmBody | None = None) -> ArmBody:
    """The two-arm body of an ASF skeleton or file.

    See :func:`~torchballet.body.skeleton.body_from_skeleton` for what is taken from it.

    Args:
        skeleton: a parsed skeleton or an ``.asf`` path.
        base: the body whose other fields (radii, torso, head) are kept.

    Returns:
        the body.

    Raises:
        ParseError: for a malformed file or when the skeleton lacks the arm joints.
    """
    sk = skeleton if isinstance(skeleton, AsfSkeleton) else parse_asf(skeleton)
    return body_from_skeleton(sk, base)
