from __future__ import annotations

import functools
import math
import re
import tempfile
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import torchballet
from torchballet.data import (
    AsfSkeleton,
    MocapSkeleton,
    MotionClip,
    body_from_asf,
    load_amc,
    parse_asf,
    skeleton_fk,
)
from torchballet.errors import ConfigError, ParseError, TorchballetError

# A small hand-written skeleton in the CMU layout (round numbers, not CMU data):
# thorax -> clavicles -> humerus -> radius (-> wrist on the right), and a dof-less bone.
MINI_ASF = """\
# test skeleton
:version 1.10
:name mini
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
   a skeleton for tests
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name hipjoint
     direction 0 -1 0
     length 2
     axis 0 0 0  XYZ
  end
  begin
     id 2
     name thorax
     direction 0 1 0
     length 6
     axis 0 0 0  XYZ
    dof rx ry rz
    limits (-20.0 45.0)
           (-30.0 30.0)
           (-30.0 30.0)
  end
  begin
     id 3
     name rclavicle
     direction -0.98 0.17 0.1
     length 3.3
     axis 0 0 0  XYZ
    dof ry rz
    limits (-10.0 20.0)
           (-20.0 0.0)
  end
  begin
     id 4
     name rhumerus
     direction -1 0 0
     length 5.5
     axis -180 30 90  XYZ
    dof rx ry rz
    limits (-90.0 60.0)
           (-90.0 90.0)
           (-90.0 90.0)
  end
  begin
     id 5
     name rradius
     direction -1 0 0
     length 2.5
     axis -180 30 90  XYZ
    dof rx
    limits (-10.0 170.0)
  end
  begin
     id 6
     name rwrist
     direction -1 0 0
     length 1.2
     axis 0 -90 -90  XYZ
    dof ry
    limits (-180.0 0.0)
  end
  begin
     id 7
     name lclavicle
     direction 0.98 0.15 0.06
     length 3.5
     axis 0 0 0  XYZ
    dof ry rz
    limits (-20.0 10.0)
           (0.0 20.0)
  end
  begin
     id 8
     name lhumerus
     direction 1 0 0
     length 5.4
     axis 180 -30 -90  XYZ
    dof rx ry rz
    limits (-60.0 90.0)
           (-90.0 90.0)
           (-90.0 90.0)
  end
  begin
     id 9
     name lradius
     direction 1 0 0
     length 2.4
     axis 180 -30 -90  XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root hipjoint thorax
    thorax rclavicle lclavicle
    rclavicle rhumerus
    rhumerus rradius
    rradius rwrist
    lclavicle lhumerus
    lhumerus lradius
  end
"""

MINI_AMC = """\
#!OML:ASF mini.asf
:FULLY-SPECIFIED
:DEGREES
1
root 1.5 16.0 -15.0 10.0 -5.0 2.5
thorax -2.0 3.0 4.0
rclavicle 1.0 -2.0
rhumerus -50.0 7.5 -76.0
rradius 24.5
rwrist -18.0
lclavicle 0.5 1.5
lhumerus -56.0 -2.5 87.5
lradius 32.0
2
root 1.6 16.1 -15.1 11.0 -5.5 3.0
thorax -2.5 3.5 4.5
rclavicle 1.5 -2.5
rhumerus -51.0 8.5 -75.0
rradius 25.5
rwrist -17.0
lclavicle 0.0 2.0
lhumerus -55.0 -3.5 86.5
lradius 33.0
3
root 1.7 16.2 -15.2 12.0 -6.0 3.5
thorax -3.0 4.0 5.0
rclavicle 2.0 -3.0
rhumerus -52.0 9.5 -74.0
rradius 26.5
rwrist -16.0
lclavicle -0.5 2.5
lhumerus -54.0 -4.5 85.5
lradius 34.0
"""

ARM = {0: ("rhumerus", "rradius"), 1: ("lhumerus", "lradius")}


def write(tmp: Path, asf: str = MINI_ASF, amc: str = MINI_AMC) -> tuple[Path, Path]:
    a, m = tmp / "mini.asf", tmp / "mini.amc"
    a.write_text(asf)
    m.write_text(amc)
    return a, m


def expected_angles(values: dict[str, list[float]]) -> torch.Tensor:
    """Per-arm (rx, ry, rz, elbow) radians with the left arm mirrored, from raw degrees."""
    out = torch.zeros(2, 4, dtype=torch.float64)
    for arm, (h, r) in ARM.items():
        rx, ry, rz = (math.radians(v) for v in values[h])
        e = math.radians(values[r][0])
        sgn = -1.0 if arm == 1 else 1.0
        out[arm] = torch.tensor([rx, sgn * ry, sgn * rz, e], dtype=torch.float64)
    return out


@functools.cache
def cached_clip(asf: Path, amc: Path) -> MotionClip:
    """Real clips are read once per test session (86_01 takes about a second)."""
    return load_amc(asf, amc)


def raw_frame(text: str, num: int) -> dict[str, list[float]]:
    """Joint -> degrees of frame ``num``, read independently from the AMC text."""
    start = re.search(rf"^{num}\s*$", text, flags=re.M)
    assert start is not None
    out: dict[str, list[float]] = {}
    for line in text[start.end() :].splitlines():
        tok = line.split()
        if not tok:
            continue
        if len(tok) == 1 and tok[0].isdigit():
            break
        out[tok[0]] = [float(v) for v in tok[1:]]
    return out


def raw_frames(text: str) -> dict[int, dict[str, list[float]]]:
    """An independent minimal reading of AMC text: frame number -> joint -> degrees."""
    frames: dict[int, dict[str, list[float]]] = {}
    cur: dict[str, list[float]] | None = None
    for line in text.splitlines():
        tok = line.split()
        if not tok or tok[0].startswith(("#", ":")):
            continue
        if len(tok) == 1 and tok[0].isdigit():
            cur = frames.setdefault(int(tok[0]), {})
        else:
            assert cur is not None
            cur[tok[0]] = [float(v) for v in tok[1:]]
    return frames


# ----------------------------------------------------------------- mini skeleton


def test_smoke(tmp_path):
    a, m = write(tmp_path)
    clip = load_amc(a, m)
    assert isinstance(clip, MotionClip)
    assert clip.angles.shape == (3, 2, 4)
    assert clip.angles.dtype == torch.float32
    assert clip.fps == 120.0
    assert clip.name == "mini"
    assert isinstance(clip.skeleton, MocapSkeleton)
    assert torchballet.load_amc is load_amc


def test_values_and_mirroring(tmp_path):
    a, m = write(tmp_path)
    clip = load_amc(a, m, fps=60.0, name="x")
    assert clip.fps == 60.0 and clip.name == "x"
    for t, vals in raw_frames(MINI_AMC).items():
        torch.testing.assert_close(
            clip.angles[t - 1].double(), expected_angles(vals), atol=1e-6, rtol=0
        )


def test_raw_degrees_kept(tmp_path):
    a, m = write(tmp_path)
    mo = load_amc(a, m).skeleton.motion
    assert mo.n_frames == 3
    assert mo.frame_numbers.tolist() == [1, 2, 3]
    assert mo.values["root"].shape == (3, 6)
    assert mo.values["rclavicle"].shape == (3, 2)
    assert "hipjoint" not in mo.values  # no dofs
    assert mo.values["lhumerus"][2].tolist() == [-54.0, -4.5, 85.5]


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


def test_amc_radians_header(tmp_path):
    amc = MINI_AMC.replace(":DEGREES", ":RADIANS").replace("rradius 24.5", "rradius 0.5")
    a, m = write(tmp_path, amc=amc)
    mo = load_amc(a, m).skeleton.motion
    assert mo.values["rradius"][0, 0].item() == pytest.approx(math.degrees(0.5))
    # Root translations are lengths, not converted.
    assert mo.values["root"][0, 0].item() == pytest.approx(1.5)


def test_skeleton_fk_rest_pose(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {})
    eye = torch.eye(3, dtype=torch.float64)
    for pos, rot in fk.values():
        assert pos.shape == (3,) and rot.shape == (3, 3)
        torch.testing.assert_close(rot, eye)  # C I C^-1 = I everywhere
    # End points add length * direction along the chain.
    want = (
        6 * torch.tensor([0.0, 1, 0])
        + 3.3 * torch.tensor([-0.98, 0.17, 0.1])
        + 5.5 * torch.tensor([-1.0, 0, 0])
    )
    torch.testing.assert_close(fk["rhumerus"][0], want.double())


def test_skeleton_fk_root_motion(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {"root": [1.0, 2.0, 3.0, 0.0, 90.0, 0.0]})
    torch.testing.assert_close(fk["root"][0], torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64))
    # Ry(90) maps -x to +z: the right humerus end (at -x, ahead of the thorax) turns.
    rel = fk["rradius"][0] - fk["rhumerus"][0]
    torch.testing.assert_close(
        rel, torch.tensor([0.0, 0.0, 2.5], dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_skeleton_fk_dof_order(tmp_path):
    # M is the product of the dof rotations, first-listed applied first: Rz Ry Rx.
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {"thorax": [90.0, 90.0, 0.0]})
    # Rx(90) then Ry(90): y -> z -> -x... Ry(90) z = +x.
    end = fk["thorax"][0] - fk["root"][0]
    torch.testing.assert_close(
        end, torch.tensor([6.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_skeleton_fk_cardinality(tmp_path):
    a, m = write(tmp_path)
    clip = load_amc(a, m)
    batched = clip.skeleton.fk()
    for t in range(3):
        one = clip.skeleton.fk(t)
        for b in ("root", "rwrist", "lradius", "hipjoint"):
            assert batched[b][0].shape == (3, 3) and batched[b][1].shape == (3, 3, 3)
            torch.testing.assert_close(batched[b][0][t], one[b][0])
            torch.testing.assert_close(batched[b][1][t], one[b][1])


def test_skeleton_fk_exception(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    with pytest.raises(ConfigError, match="unknown joint"):
        skeleton_fk(sk, {"nose": [1.0]})
    with pytest.raises(ConfigError, match="needs 3 values"):
        skeleton_fk(sk, {"rhumerus": [1.0, 2.0]})


def test_body_from_asf_mini(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    body = body_from_asf(sk)
    m = 0.0254 / 0.45
    assert body.upper_arm_length == pytest.approx(0.5 * (5.5 + 5.4) * m)
    # Left forearm has no wrist bone: radius only; right adds the wrist.
    assert body.forearm_length == pytest.approx(0.5 * (2.5 + 1.2 + 2.4) * m)
    assert body.shoulder_half_width == pytest.approx(0.5 * (3.3 * 0.98 + 3.5 * 0.98) * m)
    # Left axis stored mirrored: S C_l S equals the right arm's axis here.
    torch.testing.assert_close(
        torch.tensor(body.humerus_axis[1]), torch.tensor(body.humerus_axis[0]), atol=1e-12, rtol=0
    )
    assert body.humerus_direction[1] == pytest.approx((-1.0, 0.0, 0.0))
    # Path input works too.
    assert body_from_asf(a) == body


def test_load_amc_bad_fps(tmp_path):
    a, m = write(tmp_path)
    with pytest.raises(ConfigError, match="fps"):
        load_amc(a, m, fps=0.0)


# ----------------------------------------------------------------- bad input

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


def test_exception_missing_arm_joint(tmp_path):
    asf = MINI_ASF.replace("    lhumerus lradius\n", "").replace("name lradius", "name lulna")
    asf = asf.replace("lclavicle lhumerus", "lclavicle lhumerus\n    lhumerus lulna")
    a, m = write(tmp_path, asf=asf)
    with pytest.raises(ParseError, match="lacks the arm joint 'lradius'"):
        load_amc(a, m)
    with pytest.raises(ParseError, match="lradius"):
        body_from_asf(a)


def test_exception_missing_arm_dof(tmp_path):
    asf = MINI_ASF.replace(
        "    dof rx\n    limits (-10.0 170.0)\n  end\n  begin\n     id 6",
        "  end\n  begin\n     id 6",
    )
    a, m = write(tmp_path, asf=asf)
    with pytest.raises(ParseError, match="'rradius' lacks dofs"):
        load_amc(a, m)


AMC_LINES = MINI_AMC.splitlines()


def _line_of(text: str, nth: int = 1) -> int:
    return [i for i, s in enumerate(AMC_LINES, 1) if s == text][nth - 1]


AMC_CASES = {
    "unknown_joint": (
        ("rhumerus -51.0 8.5 -75.0", "rhumerusX -51.0 8.5 -75.0"),
        "unknown joint 'rhumerusX'",
    ),
    "value_count": (("rhumerus -51.0 8.5 -75.0", "rhumerus -51.0 8.5"), "needs 3 numbers, got 2"),
    "non_numeric": (("rradius 25.5", "rradius 2x5.5"), "'2x5.5' is not a number"),
    "nan": (("rradius 25.5", "rradius nan"), "not a finite number"),
    "order": (("\n2\n", "\n4\n"), "frame numbers out of order: frame 4 after frame 1"),
    "duplicate": (("lradius 33.0", "lradius 33.0\nlradius 33.0"), "given twice"),
    "missing_joint": (
        ("lradius 33.0\n", ""),
        "frame 2 (begun at line 14) lacks joints ['lradius']",
    ),
}


@pytest.mark.parametrize("case", sorted(AMC_CASES))
def test_exception_amc(tmp_path, case):
    (old, new), msg = AMC_CASES[case]
    assert MINI_AMC.count(old) >= 1
    a, m = write(tmp_path, amc=MINI_AMC.replace(old, new, 1))
    with pytest.raises(ParseError, match=re.escape(msg)) as info:
        load_amc(a, m)
    assert info.value.path == str(m)
    assert info.value.line is not None


def test_exception_amc_lines(tmp_path):
    a, m = write(tmp_path, amc=MINI_AMC.replace("rradius 25.5", "rradius 25.5 1"))
    with pytest.raises(ParseError) as info:
        load_amc(a, m)
    assert info.value.line == _line_of("rradius 25.5")


@pytest.mark.parametrize(
    "amc, msg",
    [
        ("", "no frames"),
        ("#!OML:ASF x\n:FULLY-SPECIFIED\n:DEGREES\n", "no frames"),
        (MINI_AMC.rsplit("lhumerus", 1)[0], "truncated last frame: frame 3"),
        ("root 1 2 3 4 5 6\n" + MINI_AMC, "before the first frame"),
        (MINI_AMC.replace("2\nroot", "2\n:DEGREES\nroot"), "after the first frame"),
        (MINI_AMC.replace("2\nroot", "2.5\nroot"), "expected a frame number"),
    ],
    ids=["empty", "header_only", "truncated", "before_frame", "late_header", "bad_frame_number"],
)
def test_exception_amc_structure(tmp_path, amc, msg):
    a, m = write(tmp_path, amc=amc)
    with pytest.raises(ParseError, match=re.escape(msg)):
        load_amc(a, m)


def test_truncated_at_frame_boundary_is_valid(tmp_path):
    a, m = write(tmp_path, amc=MINI_AMC.split("\n3\n")[0] + "\n")
    assert load_amc(a, m).n_frames == 2


def test_crlf_and_frame_start(tmp_path):
    amc = MINI_AMC.replace("\n1\n", "\n7\n").replace("\n2\n", "\n8\n").replace("\n3\n", "\n9\n")
    a, m = tmp_path / "a.asf", tmp_path / "m.amc"
    a.write_bytes(MINI_ASF.replace("\n", "\r\n").encode())
    m.write_bytes(amc.replace("\n", "\r\n").encode())
    clip = load_amc(a, m)
    assert clip.skeleton.motion.frame_numbers.tolist() == [7, 8, 9]


# ----------------------------------------------------------------- fuzz

GARBAGE = st.one_of(
    st.sampled_from(
        [
            "x",
            "nan",
            "inf",
            "-inf",
            "1e999",
            "(",
            ")",
            "((1 2)",
            ":bonedata",
            ":hierarchy",
            "begin",
            "end",
            "#",
            "0",
            "-1",
            "1.5.2",
            "root",
            "rhumerus",
            "dof",
            "XYZ",
            "\x00",
            "\xe9",
            "12",
        ]
    ),
    st.text(alphabet="0123456789-+.eE()xyz:#", min_size=1, max_size=4),
)


@st.composite
def mutations(draw):
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "delete", "duplicate", "garbage", "replace"]))
        ops.append((kind, draw(st.floats(0, 1)), draw(st.floats(0, 1)), draw(GARBAGE)))
    return draw(st.sampled_from(["asf", "amc"])), ops


def mutate(text: str, ops) -> str:
    for kind, u, v, junk in ops:
        lines = text.split("\n")
        i = min(int(u * len(lines)), len(lines) - 1)
        if kind == "truncate":
            text = text[: int(u * len(text))]
            continue
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        else:
            toks = lines[i].split(" ")
            j = min(int(v * len(toks)), len(toks) - 1)
            if kind == "garbage":
                toks.insert(j, junk)
            else:
                toks[j] = junk
            lines[i] = " ".join(toks)
        text = "\n".join(lines)
    return text


def check_load(asf: str, amc: str) -> None:
    """load_amc either gives a valid clip or raises a TorchballetError; nothing else."""
    with tempfile.TemporaryDirectory() as d:
        a, m = Path(d) / "f.asf", Path(d) / "f.amc"
        a.write_bytes(asf.encode("latin-1", errors="replace"))
        m.write_bytes(amc.encode("latin-1", errors="replace"))
        try:
            clip = load_amc(a, m)
        except TorchballetError:
            return
        assert clip.angles.dim() == 3 and clip.angles.shape[1:] == (2, 4)
        assert clip.n_frames >= 1
        assert bool(torch.isfinite(clip.angles).all())
        fk = clip.skeleton.fk()
        assert all(bool(torch.isfinite(p).all()) for p, _ in fk.values())
        try:
            body = body_from_asf(clip.skeleton.asf)
        except TorchballetError:  # e.g. an arm bone with a zero direction
            return
        assert body.upper_arm_length >= 0


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutations())
def test_fuzz_mini(mut):
    target, ops = mut
    if target == "asf":
        check_load(mutate(MINI_ASF, ops), MINI_AMC)
    else:
        check_load(MINI_ASF, mutate(MINI_AMC, ops))


# ----------------------------------------------------------------- real CMU files


def _first_frames(text: str, n: int) -> str:
    """AMC text up to (not including) frame ``n + 1``."""
    return text.split(f"\n{n + 1}\n")[0] + "\n"


@pytest.fixture(scope="module")
def cmu_texts(cmu_dir):
    asf = (cmu_dir / "05.asf").read_text().replace("\r\n", "\n")
    amc = _first_frames((cmu_dir / "05_02.amc").read_text().replace("\r\n", "\n"), 3)
    return asf, amc


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mut=mutations())
def test_fuzz_real(cmu_texts, mut):
    asf, amc = cmu_texts
    target, ops = mut
    if target == "asf":
        check_load(mutate(asf, ops), amc)
    else:
        check_load(asf, mutate(amc, ops))


@pytest.fixture(scope="module")
def clip_86(cmu_dir):
    return cached_clip(cmu_dir / "86.asf", cmu_dir / "86_01.amc")


def test_real_86_frame_count(clip_86):
    assert clip_86.n_frames == 4579
    assert clip_86.name == "86_01"
    assert clip_86.skeleton.motion.frame_numbers[-1].item() == 4579
    assert bool(torch.isfinite(clip_86.angles).all())


@pytest.mark.parametrize("trial", ["05_02", "05_03", "05_04", "05_05", "05_06", "05_07", "05_08"])
def test_real_05_frame_count(cmu_dir, trial):
    text = (cmu_dir / f"{trial}.amc").read_text()
    n = len(re.findall(r"^\d+\s*$", text, flags=re.M))
    clip = cached_clip(cmu_dir / "05.asf", cmu_dir / f"{trial}.amc")
    assert n > 100
    assert clip.n_frames == n
    assert clip.angles.shape == (n, 2, 4)


@pytest.mark.parametrize("subject, trial", [("05", "05_02"), ("86", "86_01")])
def test_real_values_against_text(cmu_dir, subject, trial):
    text = (cmu_dir / f"{trial}.amc").read_text()
    clip = cached_clip(cmu_dir / f"{subject}.asf", cmu_dir / f"{trial}.amc")
    last = clip.n_frames
    for num in (1, 2, last // 2, last):
        raw = raw_frame(text, num)
        assert len(raw) == 29  # root and 28 bones with dofs
        torch.testing.assert_close(
            clip.angles[num - 1].double(), expected_angles(raw), atol=1e-6, rtol=0
        )
        for joint in ("root", "rhumerus", "lclavicle", "lfemur"):
            assert clip.skeleton.motion.values[joint][num - 1].tolist() == pytest.approx(raw[joint])


def test_real_left_mirroring(cmu_dir):
    clip = cached_clip(cmu_dir / "05.asf", cmu_dir / "05_03.amc")
    raw = clip.skeleton.motion.values["lhumerus"]
    torch.testing.assert_close(
        clip.angles[:, 1, 0].double(), torch.deg2rad(raw[:, 0]), atol=1e-6, rtol=0
    )
    torch.testing.assert_close(
        clip.angles[:, 1, 1].double(), -torch.deg2rad(raw[:, 1]), atol=1e-6, rtol=0
    )
    torch.testing.assert_close(
        clip.angles[:, 1, 2].double(), -torch.deg2rad(raw[:, 2]), atol=1e-6, rtol=0
    )


@pytest.fixture(scope="module")
def text_05_03(cmu_dir):
    return (cmu_dir / "05_03.amc").read_text().replace("\r\n", "\n")


def test_real_corrupted_copies(cmu_dir, text_05_03, tmp_path):
    asf = cmu_dir / "05.asf"
    lines = text_05_03.split("\n")
    i10 = lines.index("10") + 1  # 0-based index of frame 10's first joint line
    cases = {}
    bad = list(lines)
    bad[i10 + 8] = bad[i10 + 8].replace("rhumerus", "rhumerusX")
    cases["unknown"] = ("\n".join(bad), i10 + 9, "unknown joint 'rhumerusX'")
    bad = list(lines)
    bad[i10 + 8] = " ".join(bad[i10 + 8].split()[:-1])
    cases["count"] = ("\n".join(bad), i10 + 9, "needs 3 numbers, got 2")
    bad = list(lines)
    bad[i10 + 9] = "rradius abc"
    cases["nonnumeric"] = ("\n".join(bad), i10 + 10, "'abc' is not a number")
    bad = list(lines)
    bad[lines.index("11")] = "12"
    cases["order"] = ("\n".join(bad), lines.index("11") + 1, "frame 12 after frame 10")
    cases["truncated"] = (
        "\n".join(lines[: len(lines) - 5]),
        None,
        "truncated last frame: frame 434",
    )
    for name, (text, line, msg) in cases.items():
        m = tmp_path / f"{name}.amc"
        m.write_text(text)
        with pytest.raises(ParseError, match=re.escape(msg)) as info:
            load_amc(asf, m)
        assert info.value.path == str(m), name
        if line is not None:
            assert info.value.line == line, name
    a = tmp_path / "bad.asf"
    a.write_text(asf.read_text().replace(":hierarchy", ":hierarchi"))
    with pytest.raises(ParseError, match="missing :hierarchy"):
        load_amc(a, cmu_dir / "05_03.amc")


def test_real_body_from_asf(cmu_dir):
    body = body_from_asf(cmu_dir / "05.asf")
    m = 0.0254 / 0.45
    assert body.upper_arm_length == pytest.approx(0.5 * (5.58976 + 5.41917) * m)
    assert body.forearm_length == pytest.approx(0.5 * (2.4806 + 1.2403 + 2.44373 + 1.22186) * m)
    assert 0.25 < body.upper_arm_length < 0.40 and 0.15 < body.forearm_length < 0.35
    assert 0.12 < body.shoulder_half_width < 0.25
