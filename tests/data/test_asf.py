from __future__ import annotations

import math
import re

import pytest

from tests.data.mocap_texts import MINI_ASF, write
from torchballet.data import AsfSkeleton, load_amc, parse_asf
from torchballet.errors import ParseError


def test_parse_asf(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    assert isinstance(sk, AsfSkeleton)
    assert sk.name == "mini"
    assert sk.root_order == ("tx", "ty", "tz", "rx", "ry", "rz")
    assert sk.length_unit == 0.45
    assert sk.metres_per_unit == pytest.approx(0.0254 / 0.45)
    h = sk.bones["rhumerus"]
    assert h.dof == ("rx", "ry", "rz")
    assert h.axis == (-180.0, 30.0, 90.0) and h.axis_order == "XYZ"
    assert h.direction == (-1.0, 0.0, 0.0) and h.length == 5.5
    assert h.parent == "rclavicle"
    assert h.limits == ((-90.0, 60.0), (-90.0, 90.0), (-90.0, 90.0))
    assert sk.bones["hipjoint"].dof == ()
    assert sk.children["thorax"] == ("rclavicle", "lclavicle")
    # Parents come before children.
    order = list(sk.bones)
    for b in sk.bones.values():
        assert b.parent == "root" or order.index(b.parent) < order.index(b.name)


def test_asf_radians_units(tmp_path):
    asf = MINI_ASF.replace("angle deg", "angle rad").replace(
        "axis -180 30 90  XYZ", f"axis {-math.pi} {math.pi / 6} {math.pi / 2}  XYZ"
    )
    a, _ = write(tmp_path, asf=asf)
    sk = parse_asf(a)
    assert sk.bones["rhumerus"].axis == pytest.approx((-180.0, 30.0, 90.0))


ASF_CASES = {
    "no_bonedata": (
        lambda s: s.replace(s[s.index(":bonedata") : s.index(":hierarchy")], ""),
        "missing :bonedata",
    ),
    "no_hierarchy": (lambda s: s[: s.index(":hierarchy")], "missing :hierarchy"),
    "bad_number": (
        lambda s: s.replace("direction -1 0 0", "direction -1 zero 0", 1),
        "not a number",
    ),
    "count": (lambda s: s.replace("direction -1 0 0", "direction -1 0", 1), "needs 3 numbers"),
    "no_end": (
        lambda s: s.replace("  end\n  begin\n     id 5", "  begin\n     id 5"),
        "'begin' inside",
    ),
    "axis_order": (
        lambda s: s.replace("axis -180 30 90  XYZ", "axis -180 30 90  XYY", 1),
        "permutation",
    ),
    "unknown_parent": (lambda s: s.replace("rradius rwrist", "rfoot rwrist"), "unknown parent"),
    "orphan": (lambda s: s.replace("    rradius rwrist\n", ""), "not connected"),
    "two_parents": (
        lambda s: s.replace("lhumerus lradius", "lhumerus lradius rwrist"),
        "two parents",
    ),
    "keyword": (lambda s: s.replace("     id 3\n", "     idd 3\n"), "unknown bone keyword"),
    "limits": (
        lambda s: s.replace("    limits (-10.0 170.0)\n", "    limits (-10.0 x)\n", 1),
        "limits",
    ),
    "empty": (lambda s: "", "empty ASF"),
    "no_order": (lambda s: s.replace("   order TX TY TZ RX RY RZ\n", ""), "no 'order'"),
}


@pytest.mark.parametrize("case", sorted(ASF_CASES))
def test_exception_asf(tmp_path, case):
    mutate, msg = ASF_CASES[case]
    a, m = write(tmp_path, asf=mutate(MINI_ASF))
    with pytest.raises(ParseError, match=re.escape(msg)) as info:
        load_amc(a, m)
    assert info.value.path == str(a)
    assert str(a) in str(info.value)


def test_exception_asf_line_number(tmp_path):
    asf = MINI_ASF.replace("length 5.5", "length 5.5.5")
    a, m = write(tmp_path, asf=asf)
    with pytest.raises(ParseError) as info:
        parse_asf(a)
    assert info.value.line == MINI_ASF.splitlines().index("     length 5.5") + 1
    assert f"{a}:{info.value.line}:" in str(info.value)


# ----------------------------------------------------------------- physical range checks


def _line(text: str, needle: str) -> int:
    return next(i for i, s in enumerate(text.splitlines(), 1) if needle in s)


RANGE_CASES = {
    "direction_zero": (
        "direction -1 0 0",
        "direction 0 0 0",
        "direction -1 0 0",
        "plausible non-zero",
    ),
    "direction_tiny": ("direction -1 0 0", "direction 1e-320 0 0", "direction -1 0 0", "non-zero"),
    "direction_huge": ("direction -1 0 0", "direction 1e308 0 0", "direction -1 0 0", "plausible"),
    "direction_nan": ("direction -1 0 0", "direction nan 0 0", "direction -1 0 0", "not a finite"),
    "direction_inf": ("direction -1 0 0", "direction -1 inf 0", "direction -1 0 0", "not a finite"),
    "units_tiny": ("length 0.45", "length 1e-320", "length 0.45", "units length"),
    "units_zero": ("length 0.45", "length 0", "length 0.45", "units length"),
    "units_negative": ("length 0.45", "length -0.45", "length 0.45", "units length"),
    "units_huge": ("length 0.45", "length 1e9", "length 0.45", "units length"),
    "bone_zero": ("length 5.5", "length 0", "length 5.5", "bone length must be positive"),
    "bone_negative": ("length 5.5", "length -5.5", "length 5.5", "bone length must be positive"),
}


@pytest.mark.parametrize("case", sorted(RANGE_CASES))
def test_exception_asf_physical_range(tmp_path, case):
    old, new, line_of, msg = RANGE_CASES[case]
    asf = MINI_ASF.replace(old, new, 1)
    a, _ = write(tmp_path, asf=asf)
    with pytest.raises(ParseError, match=re.escape(msg)) as info:
        parse_asf(a)
    assert info.value.path == str(a)
    assert info.value.line == _line(MINI_ASF, line_of)
    assert f"{a}:{info.value.line}:" in str(info.value)


def test_exception_asf_absurd_bone_length(tmp_path):
    # 1e5 units at 0.45 units per inch would be a 5.6 km humerus.
    a, _ = write(tmp_path, asf=MINI_ASF.replace("length 5.5", "length 1e5"))
    with pytest.raises(ParseError, match="'rhumerus' would be 5.64e\\+03 m") as info:
        parse_asf(a)
    assert info.value.line == _line(MINI_ASF, "length 5.5")


def test_asf_plausible_values_accepted(tmp_path):
    # a non-unit direction and a coarse unit stay valid, as written
    asf = MINI_ASF.replace("direction -1 0 0", "direction -2 0 0", 1).replace(
        "length 0.45", "length 1"
    )
    a, _ = write(tmp_path, asf=asf)
    sk = parse_asf(a)
    assert sk.bones["rhumerus"].direction == (-2.0, 0.0, 0.0) and sk.length_unit == 1.0


def test_asf_utf8_bom(tmp_path):
    a, m = write(tmp_path)
    plain = parse_asf(a)
    a.write_bytes(b"\xef\xbb\xbf" + MINI_ASF.encode())
    marked = parse_asf(a)
    assert marked.bones == plain.bones and marked.name == "mini"
    assert load_amc(a, m).n_frames == 3


def test_exception_asf_not_a_file(tmp_path):
    with pytest.raises(ParseError, match="no such file") as info:
        parse_asf(tmp_path / "missing.asf")
    assert info.value.path == str(tmp_path / "missing.asf")
    with pytest.raises(ParseError, match="folder"):
        parse_asf(tmp_path)
