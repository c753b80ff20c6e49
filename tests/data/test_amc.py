from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import torchballet
from tests.data.mocap_texts import (
    MINI_AMC,
    MINI_ASF,
    cached_clip,
    expected_angles,
    raw_frame,
    raw_frames,
    write,
)
from torchballet.data import MocapSkeleton, MotionClip, body_from_asf, load_amc
from torchballet.errors import ConfigError, ParseError, TorchballetError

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


def test_amc_radians_header(tmp_path):
    amc = MINI_AMC.replace(":DEGREES", ":RADIANS").replace("rradius 24.5", "rradius 0.5")
    a, m = write(tmp_path, amc=amc)
    mo = load_amc(a, m).skeleton.motion
    assert mo.values["rradius"][0, 0].item() == pytest.approx(math.degrees(0.5))
    # Root translations are lengths, not converted.
    assert mo.values["root"][0, 0].item() == pytest.approx(1.5)


def test_load_amc_bad_fps(tmp_path):
    a, m = write(tmp_path)
    with pytest.raises(ConfigError, match="fps"):
        load_amc(a, m, fps=0.0)


# ----------------------------------------------------------------- bad input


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


# ----------------------------------------------------------------- physical range checks

AMC_RANGE_CASES = {
    "deg_1e20": ("rradius 25.5", "rradius 1e20", "rx = 1e+20 degrees"),
    "deg_1e5": ("rhumerus -51.0 8.5 -75.0", "rhumerus -51.0 1e5 -75.0", "ry = 100000 degrees"),
    "deg_negative": ("lradius 33.0", "lradius -10000.5", "rx = -10000.5 degrees"),
    "root_rotation": (
        "root 1.6 16.1 -15.1 11.0 -5.5 3.0",
        "root 1.6 16.1 -15.1 11.0 -5.5 3e4",
        "rz = 30000 degrees",
    ),
    "root_translation": (
        "root 1.6 16.1 -15.1 11.0 -5.5 3.0",
        "root 1.6 2e6 -15.1 11.0 -5.5 3.0",
        "ty = 2e+06 ASF units",
    ),
    "frame_overflow": (
        "\n3\n",
        "\n99999999999999999999999\n",
        "frame number 99999999999999999999999",
    ),
}


@pytest.mark.parametrize("case", sorted(AMC_RANGE_CASES))
def test_exception_amc_physical_range(tmp_path, case):
    old, new, msg = AMC_RANGE_CASES[case]
    assert MINI_AMC.count(old) >= 1
    text = MINI_AMC.replace(old, new, 1)
    a, m = write(tmp_path, amc=text)
    with pytest.raises(ParseError, match=re.escape(msg)) as info:
        load_amc(a, m)
    assert info.value.path == str(m)
    want = next(i for i, s in enumerate(text.splitlines(), 1) if s == new.strip("\n"))
    assert info.value.line == want
    assert f"{m}:{want}:" in str(info.value)


def test_amc_radians_range_in_degrees(tmp_path):
    # 200 rad = 11459 degrees: refused; 100 rad = 5730 degrees: a plausible (wound) angle
    amc = MINI_AMC.replace(":DEGREES", ":RADIANS")
    a, m = write(tmp_path, amc=amc.replace("rradius 24.5", "rradius 200"))
    with pytest.raises(ParseError, match="rx = 11459.2 degrees"):
        load_amc(a, m)
    a, m = write(tmp_path, amc=amc.replace("rradius 24.5", "rradius 100"))
    assert load_amc(a, m).skeleton.motion.values["rradius"][0, 0].item() == pytest.approx(
        math.degrees(100)
    )


def test_amc_large_plausible_values_accepted(tmp_path):
    text = MINI_AMC.replace("rradius 25.5", "rradius 9999.0").replace(
        "root 1.6 16.1 -15.1", "root 1.6 5e5 -15.1"
    )
    a, m = write(tmp_path, amc=text)
    mo = load_amc(a, m).skeleton.motion
    assert mo.values["rradius"][1, 0].item() == 9999.0 and mo.values["root"][1, 1].item() == 5e5


def test_amc_utf8_bom(tmp_path):
    a, m = write(tmp_path)
    want = load_amc(a, m).angles
    m.write_bytes(b"\xef\xbb\xbf" + MINI_AMC.encode())
    assert torch.equal(load_amc(a, m).angles, want)
    # a file that starts with its first frame number right after the mark
    m.write_bytes(b"\xef\xbb\xbf" + MINI_AMC.split(":DEGREES\n", 1)[1].encode())
    assert torch.equal(load_amc(a, m).angles, want)


def test_exception_amc_not_a_file(tmp_path):
    a, m = write(tmp_path)
    with pytest.raises(ParseError, match="no such file") as info:
        load_amc(a, tmp_path / "missing.amc")
    assert info.value.path == str(tmp_path / "missing.amc")
    with pytest.raises(ParseError, match="folder"):
        load_amc(a, tmp_path)


def test_cmu_trial_files() -> None:
    from pathlib import Path

    from torchballet.data.amc import cmu_trial_files

    assert cmu_trial_files("d", "86_01") == (Path("d/86.asf"), Path("d/86_01.amc"))
