"""ASF/AMC parsing and video files: every malformed or implausible file is a typed error
naming the file; every valid variant (line endings, comments, BOM) parses correctly."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.data.mocap_texts import MINI_AMC, MINI_ASF
from torchballet.errors import TorchballetError


def _load(tmp: Path, asf: str | bytes = MINI_ASF, amc: str | bytes = MINI_AMC) -> torch.Tensor:
    from torchballet.data import load_amc

    a, m = tmp / "s.asf", tmp / "m.amc"
    for p, data in ((a, asf), (m, amc)):
        p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return load_amc(a, m).angles


REFERENCE: dict[str, torch.Tensor] = {}


def _reference(tmp: Path) -> torch.Tensor:
    if "x" not in REFERENCE:
        REFERENCE["x"] = _load(tmp)
    return REFERENCE["x"]


def _sub(old: str, new: str, text: str = MINI_AMC) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ------------------------------------------------------------------ AMC

BAD_AMC: list[tuple[str, str]] = [
    ("empty", ""),
    ("header_only", ":FULLY-SPECIFIED\n:DEGREES\n"),
    ("text_value", _sub("24.5", "abc")),
    ("nan_token", _sub("24.5", "nan")),
    ("inf_token", _sub("24.5", "inf")),
    ("minus_inf_token", _sub("-50.0", "-inf")),
    ("float32_overflow", _sub("24.5", "1e41")),
    ("angle_1e39_degrees", _sub("24.5", "1e39")),
    ("float64_overflow", _sub("24.5", "1e309")),
    ("missing_value", _sub("rhumerus -50.0 7.5 -76.0", "rhumerus -50.0 7.5")),
    ("extra_value", _sub("rradius 24.5", "rradius 24.5 1.0")),
    ("unknown_joint", _sub("rradius 24.5", "bogus 24.5")),
    ("joint_twice", _sub("rradius 24.5", "rradius 24.5\nrradius 24.5")),
    ("joint_missing", _sub("rradius 24.5\n", "")),
    ("joint_before_frame", "rradius 24.5\n" + MINI_AMC),
    ("frames_out_of_order", _sub("\n2\n", "\n5\n")),
    ("frame_repeated", _sub("\n2\n", "\n1\n")),
    ("truncated_last_frame", MINI_AMC.rsplit("lhumerus", 1)[0]),
    ("header_after_frames", MINI_AMC + ":DEGREES\n"),
    ("binary", "\x00\x01\x02garbage\x7f"),
    ("angle_1e20_degrees", _sub("24.5", "1e20")),
    ("angle_1e6_degrees", _sub("-50.0", "1000000")),
    (
        "frame_number_overflow",
        _sub("\n1\n", "\n99999999999999999999999\n")
        .replace("\n2\n", "\n100000000000000000000000\n")
        .replace("\n3\n", "\n100000000000000000000001\n"),
    ),
]


@pytest.mark.parametrize(
    ("name", "amc"), BAD_AMC, ids=[c.values[0] if hasattr(c, "marks") else c[0] for c in BAD_AMC]
)
def test_bad_amc(tmp_path: Path, name: str, amc: str) -> None:
    with pytest.raises(TorchballetError, match="m.amc"):
        _load(tmp_path, amc=amc)


GOOD_AMC: list[tuple[str, str | bytes]] = [
    ("crlf", MINI_AMC.replace("\n", "\r\n")),
    ("tabs", MINI_AMC.replace(" ", "\t")),
    ("trailing_spaces", MINI_AMC.replace("\n", "   \n")),
    ("comments", MINI_AMC.replace("\n2\n", "\n# a comment\n2\n")),
    ("blank_lines", MINI_AMC.replace("\n2\n", "\n\n\n2\n")),
    ("no_final_newline", MINI_AMC.rstrip("\n")),
    ("exponent_notation", _sub("24.5", "2.45e1")),
    ("plus_sign", _sub("24.5", "+24.5")),
    ("utf8_bom", b"\xef\xbb\xbf" + MINI_AMC.encode()),
]


@pytest.mark.parametrize(
    ("name", "amc"), GOOD_AMC, ids=[c.values[0] if hasattr(c, "marks") else c[0] for c in GOOD_AMC]
)
def test_good_amc_variants(tmp_path: Path, name: str, amc: str | bytes) -> None:
    ref = _reference(tmp_path)
    torch.testing.assert_close(_load(tmp_path, amc=amc), ref)


def test_amc_radians_header_converts(tmp_path: Path) -> None:
    ref = _reference(tmp_path)
    amc = MINI_AMC.replace(":DEGREES", ":RADIANS")
    rad = _load(tmp_path, amc=amc)
    # every rotation was read as radians: the arm angles are the degree file's x 180/pi
    torch.testing.assert_close(rad, ref * (180.0 / math.pi), rtol=1e-5, atol=1e-5)


# ------------------------------------------------------------------ ASF


def _asf(old: str, new: str) -> str:
    return _sub(old, new, MINI_ASF)


BAD_ASF: list[tuple[str, str]] = [
    ("empty", ""),
    ("no_bonedata", MINI_ASF.split(":bonedata")[0]),
    ("no_hierarchy", MINI_ASF.split(":hierarchy")[0]),
    ("no_arms", MINI_ASF.replace("lhumerus", "lhum")),
    ("zero_direction", _asf("direction -1 0 0", "direction 0 0 0")),
    ("nan_direction", _asf("direction -1 0 0", "direction nan 0 0")),
    ("short_direction", _asf("direction -1 0 0", "direction -1 0")),
    ("text_length", _asf("length 5.5", "length long")),
    ("nan_length", _asf("length 5.5", "length nan")),
    ("bad_axis_order", _asf("axis -180 30 90  XYZ", "axis -180 30 90  XYQ")),
    ("bad_dof", _asf("dof rx\n", "dof rq\n")),
    ("unclosed_limits", _asf("limits (-10.0 170.0)", "limits (-10.0 170.0")),
    ("unknown_bone_in_hierarchy", _asf("rradius rwrist", "rradius rwrist ghost")),
    ("unterminated_block", MINI_ASF.replace("  end\n  begin\n     id 5", "  begin\n     id 5", 1)),
    ("duplicate_bone", _asf("name rwrist", "name rradius")),
    ("binary", "\x00\x01garbage"),
    ("huge_direction", _asf("direction -1 0 0", "direction -1e308 0 0")),
    ("tiny_units_length", _asf("length 0.45", "length 1e-320")),
    ("zero_units_length", _asf("length 0.45", "length 0")),
    ("negative_units_length", _asf("length 0.45", "length -0.45")),
    ("negative_bone_length", _asf("length 5.5", "length -5.5")),
    ("huge_bone_length", _asf("length 5.5", "length 1e300")),
]


@pytest.mark.parametrize(
    ("name", "asf"), BAD_ASF, ids=[c.values[0] if hasattr(c, "marks") else c[0] for c in BAD_ASF]
)
def test_bad_asf(tmp_path: Path, name: str, asf: str) -> None:
    from torchballet.data import body_from_asf, parse_asf

    with pytest.raises(TorchballetError, match="s.asf"):
        _load(tmp_path, asf=asf)
        # a skeleton that loads must also give a usable body (finite, positive lengths)
        body_from_asf(parse_asf(tmp_path / "s.asf"))


GOOD_ASF: list[tuple[str, str | bytes]] = [
    ("crlf", MINI_ASF.replace("\n", "\r\n")),
    ("tabs", MINI_ASF.replace("  ", "\t")),
    ("extra_comments", MINI_ASF.replace(":bonedata", "# bones follow\n:bonedata")),
    ("unnormalised_direction", _asf("direction -1 0 0", "direction -3 0 0")),
    ("utf8_bom", b"\xef\xbb\xbf" + MINI_ASF.encode()),
]


@pytest.mark.parametrize(
    ("name", "asf"), GOOD_ASF, ids=[c.values[0] if hasattr(c, "marks") else c[0] for c in GOOD_ASF]
)
def test_good_asf_variants(tmp_path: Path, name: str, asf: str | bytes) -> None:
    ref = _reference(tmp_path)
    torch.testing.assert_close(_load(tmp_path, asf=asf), ref)


@pytest.mark.parametrize("which", ["asf", "amc"])
@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_mocap_path_not_a_file(tmp_path: Path, which: str, kind: str) -> None:
    from torchballet.data import load_amc

    a, m = tmp_path / "s.asf", tmp_path / "m.amc"
    a.write_text(MINI_ASF)
    m.write_text(MINI_AMC)
    bad = a if which == "asf" else m
    bad.unlink()
    if kind == "folder":
        bad.mkdir()
    # an ordinary file error is a typed error too (the CLI reports it in one line)
    with pytest.raises((TorchballetError, OSError)) as info:
        load_amc(a, m)
    assert bad.name in str(info.value) or getattr(info.value, "filename", None) == str(bad)


# ------------------------------------------------------------------ fuzzing


def _mutate(text: str, data: st.DataObject) -> str:
    lines = text.splitlines()
    op = data.draw(st.sampled_from(["delete", "duplicate", "replace_token", "truncate", "swap"]))
    i = data.draw(st.integers(0, len(lines) - 1))
    if op == "delete":
        del lines[i]
    elif op == "duplicate":
        lines.insert(i, lines[i])
    elif op == "swap":
        j = data.draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "replace_token":
        toks = lines[i].split() or [""]
        k = data.draw(st.integers(0, len(toks) - 1))
        toks[k] = data.draw(
            st.one_of(
                st.text(max_size=6),
                st.floats(allow_nan=True, allow_infinity=True).map(repr),
                st.integers(-(10**30), 10**30).map(str),
            )
        )
        lines[i] = " ".join(toks)
    else:
        cut = data.draw(st.integers(0, len(text)))
        return text[:cut]
    return "\n".join(lines) + "\n"


FUZZ = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _typed_or_valid(load: Callable[[], torch.Tensor]) -> None:
    try:
        angles = load()
    except TorchballetError:
        return
    assert angles.dim() == 3 and angles.shape[1:] == (2, 4) and angles.shape[0] >= 1
    assert bool(torch.isfinite(angles).all())


@FUZZ
@given(data=st.data())
def test_fuzz_amc(tmp_path: Path, data: st.DataObject) -> None:
    text = _mutate(MINI_AMC, data)
    _typed_or_valid(lambda: _load(tmp_path, amc=text))


@FUZZ
@given(data=st.data())
def test_fuzz_asf(tmp_path: Path, data: st.DataObject) -> None:
    text = _mutate(MINI_ASF, data)
    _typed_or_valid(lambda: _load(tmp_path, asf=text))


# ------------------------------------------------------------------ video files (API)


def test_read_video_missing(tmp_path: Path) -> None:
    from torchballet.data.video import read_video

    with pytest.raises(TorchballetError, match="nope.mp4"):
        read_video(tmp_path / "nope.mp4")


@pytest.mark.parametrize(
    ("name", "frames", "fps"),
    [
        ("nan", torch.full((2, 3, 8, 8), float("nan")), 25.0),
        ("wrong_channels", torch.zeros(2, 4, 8, 8), 25.0),
        ("no_frames", torch.zeros(0, 3, 8, 8), 25.0),
        ("three_dims", torch.zeros(3, 8, 8), 25.0),
        ("fps_zero", torch.zeros(2, 3, 8, 8), 0.0),
        ("fps_inf", torch.zeros(2, 3, 8, 8), math.inf),
        ("fps_nan", torch.zeros(2, 3, 8, 8), float("nan")),
    ],
)
def test_write_video_bad_input(tmp_path: Path, name: str, frames: torch.Tensor, fps: float) -> None:
    from torchballet.render.io import write_video

    with pytest.raises(TorchballetError):
        write_video(tmp_path / "v.avi", frames, fps)
    assert not (tmp_path / "v.avi").exists()


def test_write_video_refuses_existing(tmp_path: Path) -> None:
    from torchballet.render.io import write_video

    (tmp_path / "v.avi").write_bytes(b"mine")
    with pytest.raises(TorchballetError, match="exists"):
        write_video(tmp_path / "v.avi", torch.zeros(2, 3, 8, 8), 25.0)
    assert (tmp_path / "v.avi").read_bytes() == b"mine"


def test_folder_round_trip_is_lossless(tmp_path: Path) -> None:
    from torchballet.data.video import read_video
    from torchballet.render.io import write_video

    frames = (
        torch.from_numpy(np.random.default_rng(0).integers(0, 256, (3, 3, 8, 10))).float() / 255
    )
    write_video(tmp_path / "f", frames)
    back, fps = read_video(tmp_path / "f")
    torch.testing.assert_close(back, frames, rtol=0, atol=1e-6)
    assert fps == 25.0
