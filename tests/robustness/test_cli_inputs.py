"""Bad input files: one stderr line naming the file, exit code 2, no output left behind."""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.data.mocap_texts import MINI_AMC, MINI_ASF
from tests.robustness.conftest import (
    Cli,
    Inputs,
    assert_user_error,
    leftovers,
    tiny_model,
    write_frames,
)


class _Payload:
    """Unpickling this runs code; weights_only loading must refuse it."""

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (exec, ("import pathlib; pathlib.Path('PWNED').write_text('x')",))


def _no_outputs(inputs: Inputs, *names: str) -> None:
    for n in names:
        assert not (inputs.root / n).exists(), n
    assert leftovers(inputs.root) == []


# ------------------------------------------------------------------ track VIDEO

Maker = Callable[[Path], Path]


def _missing(root: Path) -> Path:
    return root / "nope.mp4"


def _empty_folder(root: Path) -> Path:
    (root / "empty").mkdir()
    return root / "empty"


def _folder_of_text(root: Path) -> Path:
    (root / "txt").mkdir()
    (root / "txt" / "a.txt").write_text("hi")
    return root / "txt"


def _text_as_mp4(root: Path) -> Path:
    (root / "fake.mp4").write_text("not a video")
    return root / "fake.mp4"


def _zero_mp4(root: Path) -> Path:
    (root / "zero.mp4").write_bytes(b"")
    return root / "zero.mp4"


def _folder_named_mp4(root: Path) -> Path:
    (root / "dir.mp4").mkdir()
    return root / "dir.mp4"


def _corrupt_png(root: Path) -> Path:
    d = write_frames(root / "bad", n=3)
    (d / "frame_001.png").write_bytes(b"\x89PNG garbage")
    return d


def _two_sizes(root: Path) -> Path:
    d = write_frames(root / "sizes", n=4)
    cv2.imwrite(str(d / "frame_003.png"), np.zeros((30, 40, 3), np.uint8))
    return d


def _random_bytes_avi(root: Path) -> Path:
    (root / "noise.avi").write_bytes(np.random.default_rng(0).bytes(5000))
    return root / "noise.avi"


def _text_file(root: Path) -> Path:
    (root / "notes.txt").write_text("hello")
    return root / "notes.txt"


BAD_VIDEOS: list[tuple[Maker, str]] = [
    (_missing, "nope.mp4"),
    (_empty_folder, "empty"),
    (_folder_of_text, "txt"),
    (_text_as_mp4, "fake.mp4"),
    (_zero_mp4, "zero.mp4"),
    (_folder_named_mp4, "dir.mp4"),
    (_corrupt_png, "frame_001.png"),
    (_two_sizes, "frame_003.png"),
    (_random_bytes_avi, "noise.avi"),
    (_text_file, "notes.txt"),
]


@pytest.mark.parametrize(("make", "needle"), BAD_VIDEOS, ids=[m.__name__ for m, _ in BAD_VIDEOS])
def test_track_bad_video(cli: Cli, inputs: Inputs, make: Maker, needle: str) -> None:
    video = make(inputs.root)
    argv = inputs.track()
    argv[1] = str(video)
    assert_user_error(cli(argv), "track", needle)
    _no_outputs(inputs, "out")


def _grey(root: Path) -> Path:
    d = root / "grey"
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f"{i}.png"), np.full((48, 64), 40 * i + 30, np.uint8))
    return d


def _sixteen_bit(root: Path) -> Path:
    d = root / "u16"
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f"{i}.png"), np.full((48, 64, 3), 9000 * (i + 1), np.uint16))
    return d


def _rgba(root: Path) -> Path:
    d = root / "rgba"
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f"{i}.png"), np.full((48, 64, 4), 50 * (i + 1), np.uint8))
    return d


def _one_image(root: Path) -> Path:
    cv2.imwrite(str(root / "one.png"), np.full((48, 64, 3), 90, np.uint8))
    return root / "one.png"


def _mp4(root: Path) -> Path:
    return root / "clip.mp4"


GOOD_VIDEOS: list[tuple[Maker, int]] = [
    (_grey, 3),
    (_sixteen_bit, 3),
    (_rgba, 3),
    (_one_image, 1),
    (_mp4, 5),
]


@pytest.mark.parametrize(("make", "frames"), GOOD_VIDEOS, ids=[m.__name__ for m, _ in GOOD_VIDEOS])
def test_track_accepts_video_kinds(cli: Cli, inputs: Inputs, make: Maker, frames: int) -> None:
    argv = inputs.track()
    argv[1] = str(make(inputs.root))
    res = cli(argv)
    assert res.code == 0, res.err
    doc = json.loads((inputs.root / "out" / "track.json").read_text())
    assert doc["frames"] == frames and len(doc["angles"]) == frames
    assert np.isfinite(np.asarray(doc["angles"])).all()
    (video,) = (inputs.root / "out").glob("overlay.*")  # .webm where OpenCV writes VP8
    cap = cv2.VideoCapture(str(video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == frames
    cap.release()


# ------------------------------------------------------------------ model files


def _save(obj: object) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        torch.save(obj, p)

    return write


def _bytes(data: bytes) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        p.write_bytes(data)

    return write


def _pickle_payload(p: Path) -> None:
    p.write_bytes(pickle.dumps(_Payload()))


def _torch_payload(p: Path) -> None:
    torch.save({"format": "x", "evil": _Payload()}, p)


def _truncated(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _no_format(p: Path) -> None:
    d = tiny_model().to_dict()
    del d["format"]
    torch.save(d, p)


def _future_version(p: Path) -> None:
    d = tiny_model().to_dict()
    d["version"] = 999
    torch.save(d, p)


BAD_MODELS: list[tuple[str, Callable[[Path], None]]] = [
    ("empty", _bytes(b"")),
    ("text", _bytes(b"hello world\n")),
    ("random", _bytes(np.random.default_rng(0).bytes(4096))),
    ("json", _bytes(json.dumps({"format": "torchballet.MotionModel"}).encode())),
    ("dict", _save({"a": 1})),
    ("list", _save([1, 2, 3])),
    ("tensor", _save(torch.zeros(3))),
    ("pickle_payload", _pickle_payload),
    ("torch_payload", _torch_payload),
    ("truncated", _truncated),
    ("no_format", _no_format),
    ("future_version", _future_version),
]


@pytest.mark.parametrize("command", ["track", "synth"])
@pytest.mark.parametrize(("name", "damage"), BAD_MODELS, ids=[n for n, _ in BAD_MODELS])
def test_bad_model_file(
    cli: Cli,
    inputs: Inputs,
    command: str,
    name: str,
    damage: Callable[[Path], None],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(inputs.root)
    damage(inputs.model)
    argv = inputs.track() if command == "track" else inputs.synth()
    assert_user_error(cli(argv), command, "model.pt")
    _no_outputs(inputs, "out", "synth", "PWNED")


@pytest.mark.parametrize("command", ["track", "synth"])
@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_model_path_not_a_file(cli: Cli, inputs: Inputs, command: str, kind: str) -> None:
    inputs.model.unlink()
    if kind == "folder":
        inputs.model.mkdir()
    argv = inputs.track() if command == "track" else inputs.synth()
    assert_user_error(
        cli(argv), command, "model.pt", "no such file" if kind == "missing" else "folder"
    )
    _no_outputs(inputs, "out", "synth")


def test_synth_missing_model_creates_nothing(cli: Cli, inputs: Inputs) -> None:
    out = inputs.root / "deep" / "er" / "synth"
    res = cli(["synth", "--model", str(inputs.root / "missing.pt"), "--out", str(out)])
    assert_user_error(res, "synth", "missing.pt")
    assert not (inputs.root / "deep").exists()


# ------------------------------------------------------------------ --init files

BAD_INITS: list[tuple[str, bytes, str]] = [
    ("not_utf8", b"\xff\xfe[[0,0,0,0],[0,0,0,0]]", "utf-8"),
    ("latin1", "[[0,0,0,0],[0,0,0,0]] # é".encode("latin-1"), "utf-8"),
    ("not_json", b"[[1, 2", "json"),
    ("empty", b"", "json"),
    ("whitespace", b"   \n", "json"),
    ("short", b"[[1, 2, 3]]", "2 x 4"),
    ("three_arms", json.dumps([[0] * 4] * 3).encode(), "2 x 4"),
    ("five_joints", json.dumps([[0] * 5] * 2).encode(), "2 x 4"),
    ("flat", json.dumps([0] * 8).encode(), "2 x 4"),
    ("strings", json.dumps([["a"] * 4] * 2).encode(), "numbers"),
    ("string_numbers", json.dumps([["0.1"] * 4] * 2).encode(), "numbers"),
    ("bools", json.dumps([[True] * 4] * 2).encode(), "numbers"),
    ("nulls", json.dumps([[None] * 4] * 2).encode(), "numbers"),
    ("nan", b"[[NaN,0,0,0],[0,0,0,0]]", "finite"),
    ("infinity", b"[[Infinity,0,0,0],[0,0,0,0]]", "finite"),
    ("huge_float", b"[[1e400,0,0,0],[0,0,0,0]]", "finite"),
    ("huge_int", b"[[" + b"9" * 400 + b",0,0,0],[0,0,0,0]]", "large"),
    ("degrees_as_radians", json.dumps([[90, 0, 0, 45], [0, 0, 0, 0]]).encode(), "deg"),
    (
        "big_degrees",
        json.dumps({"angles": [[900, 0, 0, 0], [0] * 4], "units": "deg"}).encode(),
        "2 pi",
    ),
    ("unit_typo", json.dumps({"angles": [[0] * 4] * 2, "unit": "deg"}).encode(), "unknown key"),
    ("bad_units", json.dumps({"angles": [[0] * 4] * 2, "units": "grad"}).encode(), "units"),
    ("units_not_str", json.dumps({"angles": [[0] * 4] * 2, "units": 1}).encode(), "units"),
    ("no_angles", json.dumps({"units": "deg"}).encode(), "angles"),
    ("null", b"null", "2 x 4"),
    ("number", b"5", "2 x 4"),
    ("string", b'"hello"', "2 x 4"),
    ("deep", b"[" * 100000 + b"]" * 100000, "json"),
    ("too_big", b" " * (2 << 20) + b"[[0,0,0,0],[0,0,0,0]]", "larger"),
]


@pytest.mark.parametrize(("name", "data", "needle"), BAD_INITS, ids=[n for n, _, _ in BAD_INITS])
def test_track_bad_init(cli: Cli, inputs: Inputs, name: str, data: bytes, needle: str) -> None:
    inputs.init.write_bytes(data)
    assert_user_error(cli(inputs.track()), "track", "init.json", needle)
    _no_outputs(inputs, "out")


@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_init_path_not_a_file(cli: Cli, inputs: Inputs, kind: str) -> None:
    inputs.init.unlink()
    if kind == "folder":
        inputs.init.mkdir()
    assert_user_error(cli(inputs.track()), "track", "init.json")
    _no_outputs(inputs, "out")


GOOD_INITS: list[tuple[str, bytes, list[list[float]]]] = [
    ("bom", b"\xef\xbb\xbf[[0.1,0,0,0.2],[0,0,0,0.2]]", [[0.1, 0, 0, 0.2], [0, 0, 0, 0.2]]),
    ("ints", b"[[0,0,0,1],[0,0,0,1]]", [[0, 0, 0, 1], [0, 0, 0, 1]]),
    (
        "degrees",
        json.dumps({"angles": [[90, 0, 0, 45], [0, 0, 0, 0]], "units": "deg"}).encode(),
        [[np.pi / 2, 0, 0, np.pi / 4], [0, 0, 0, 0]],
    ),
    ("radians_object", json.dumps({"angles": [[0.5] * 4] * 2}).encode(), [[0.5] * 4] * 2),
    ("crlf", b"[[0.1, 0, 0, 0],\r\n [0, 0, 0, 0]]\r\n", [[0.1, 0, 0, 0], [0] * 4]),
]


@pytest.mark.parametrize(("name", "data", "want"), GOOD_INITS, ids=[n for n, _, _ in GOOD_INITS])
def test_init_accepted(inputs: Inputs, name: str, data: bytes, want: list[list[float]]) -> None:
    from torchballet.commands.track import load_init_angles

    inputs.init.write_bytes(data)
    got = load_init_angles(inputs.init)
    assert got.shape == (2, 4) and got.dtype == torch.float32
    torch.testing.assert_close(got, torch.tensor(want, dtype=torch.float32))


# ------------------------------------------------------------------ learn inputs


def _learn(inputs: Inputs, *argv: str) -> list[str]:
    return ["learn", *argv, "--out", str(inputs.root / "m.pt")]


def test_learn_missing_amc(cli: Cli, inputs: Inputs) -> None:
    (inputs.root / "a.asf").write_text(MINI_ASF)
    res = cli(_learn(inputs, str(inputs.root / "x.amc"), "--asf", str(inputs.root / "a.asf")))
    assert_user_error(res, "learn", "x.amc", "no such file")
    _no_outputs(inputs, "m.pt")


def test_learn_amc_is_folder(cli: Cli, inputs: Inputs) -> None:
    (inputs.root / "a.asf").write_text(MINI_ASF)
    (inputs.root / "x.amc").mkdir()
    res = cli(_learn(inputs, str(inputs.root / "x.amc"), "--asf", str(inputs.root / "a.asf")))
    assert_user_error(res, "learn", "x.amc", "folder")
    _no_outputs(inputs, "m.pt")


def test_learn_amc_needs_asf(cli: Cli, inputs: Inputs) -> None:
    (inputs.root / "x.amc").write_text(MINI_AMC)
    assert_user_error(cli(_learn(inputs, str(inputs.root / "x.amc"))), "learn", "--asf", "x.amc")
    _no_outputs(inputs, "m.pt")


@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_learn_asf_not_a_file(cli: Cli, inputs: Inputs, kind: str) -> None:
    (inputs.root / "x.amc").write_text(MINI_AMC)
    if kind == "folder":
        (inputs.root / "a.asf").mkdir()
    res = cli(_learn(inputs, str(inputs.root / "x.amc"), "--asf", str(inputs.root / "a.asf")))
    assert_user_error(res, "learn", "a.asf")
    _no_outputs(inputs, "m.pt")


def test_learn_asf_without_amc(cli: Cli, inputs: Inputs) -> None:
    (inputs.root / "a.asf").write_text(MINI_ASF)
    res = cli(_learn(inputs, "synthetic", "--asf", str(inputs.root / "a.asf")))
    assert_user_error(res, "learn", "--asf")
    _no_outputs(inputs, "m.pt")


BAD_MOCAP: list[tuple[str, str, bytes, str]] = [
    ("asf_binary", "asf", np.random.default_rng(2).bytes(3000), "a.asf"),
    ("asf_empty", "asf", b"", "a.asf"),
    ("asf_no_arms", "asf", MINI_ASF.replace("lhumerus", "lhum").encode(), "a.asf"),
    # latin-1 reading: stray bytes in free text parse; the 3-frame clip is then too short
    ("asf_not_utf8", "asf", MINI_ASF.encode().replace(b"mini", b"\xff\xfe"), "frames"),
    ("amc_binary", "amc", np.random.default_rng(3).bytes(3000), "x.amc"),
    ("amc_empty", "amc", b"", "x.amc"),
    ("amc_text_value", "amc", MINI_AMC.replace("24.5", "abc").encode(), "x.amc"),
    ("amc_nan", "amc", MINI_AMC.replace("24.5", "nan").encode(), "x.amc"),
    ("amc_short_line", "amc", MINI_AMC.replace("rradius 24.5", "rradius").encode(), "x.amc"),
    ("amc_unknown_joint", "amc", MINI_AMC.replace("rradius 24.5", "bogus 24.5").encode(), "x.amc"),
    ("amc_too_short_to_fit", "amc", MINI_AMC.encode(), "frames"),
]


@pytest.mark.parametrize(
    ("name", "which", "data", "needle"), BAD_MOCAP, ids=[n for n, *_ in BAD_MOCAP]
)
def test_learn_bad_mocap(
    cli: Cli, inputs: Inputs, name: str, which: str, data: bytes, needle: str
) -> None:
    asf, amc = inputs.root / "a.asf", inputs.root / "x.amc"
    asf.write_text(MINI_ASF)
    amc.write_text(MINI_AMC)
    (asf if which == "asf" else amc).write_bytes(data)
    res = cli(_learn(inputs, str(amc), "--asf", str(asf)))
    assert_user_error(res, "learn", needle)
    _no_outputs(inputs, "m.pt")
