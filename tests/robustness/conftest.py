"""Fixtures of the robustness suite: tiny valid inputs to break, and CLI helpers.

Every case asserts a typed error (one line on stderr with exit code 2 for the CLI) or
a correct result, no traceback and no partial file. Cases that the current code fails
in modules owned by other engineers are ``xfail(strict=True)`` with the owner in the
reason, so they turn into failures the moment they are fixed and the mark can go.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from torchballet.learn.model import MotionModel, Primitive

#: Reasons of the strict xfails, by owner, so the report can route them.
OWNER_DATA = "data/ parsers (range checks, issue 14 item 5)"
OWNER_MODEL = "learn/model.py (validate model files completely on load)"
OWNER_TRACK = "track/ and likelihood/ (tracker input checks, issue 14 items 5-7)"
OWNER_LEARN = "learn/ (fit and MotionModel.sample input checks, issue 14 item 6)"
OWNER_RENDER = "render/ (video reading and frame checks)"
OWNER_BODY = "body/ (camera and kinematics argument checks)"
OWNER_CLIP = "data/clip.py (MotionClip fps checks)"

H, W = 48, 64


def tiny_model(n_joints: int = 4) -> MotionModel:
    """Two short dynamic primitives moving in opposite directions."""
    t = torch.linspace(0, 1, 6).unsqueeze(1)
    eye = torch.eye(n_joints)
    prims = [
        Primitive(
            f"p{i}",
            "dynamic",
            a + (b - a) * t * torch.ones(1, n_joints),
            0.95 * eye,
            torch.zeros(n_joints),
            0.01 * eye,
            6.0,
            2.0,
            0.1,
        )
        for i, (a, b) in enumerate(((-0.3, 0.3), (0.3, -0.3)))
    ]
    return MotionModel(prims, torch.full((2, 2), 0.5), torch.full((2,), 0.5), fps=25.0)


def write_frames(folder: Path, n: int = 5, size: tuple[int, int] = (H, W), seed: int = 0) -> Path:
    """A folder of ``n`` random PNG frames (lossless, no codec needed)."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    for i in range(n):
        img = (rng.random((*size, 3)) * 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"frame_{i:03d}.png"), img)
    return folder


def write_mp4(path: Path, n: int = 5, size: tuple[int, int] = (H, W)) -> Path:
    rng = np.random.default_rng(1)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 25.0, (size[1], size[0]))
    for _ in range(n):
        writer.write((rng.random((*size, 3)) * 255).astype(np.uint8))
    writer.release()
    return path


@dataclass
class Inputs:
    """Valid inputs for every command, in their own folder."""

    root: Path
    model: Path
    init: Path
    video: Path
    mp4: Path

    def track(self, *extra: str, out: str | Path | None = None) -> list[str]:
        """argv of a valid, fast ``track`` run (8 particles, 5 frames)."""
        o = str(out if out is not None else self.root / "out")
        return [
            "track", str(self.video), "--model", str(self.model), "--init", str(self.init),
            "--out", o, "--particles", "8", "--no-progress", *extra,
        ]  # fmt: skip

    def synth(self, *extra: str, out: str | Path | None = None) -> list[str]:
        """argv of a valid, fast ``synth`` run (3 frames)."""
        o = str(out if out is not None else self.root / "synth")
        return ["synth", "--model", str(self.model), "--frames", "3", "--out", o, *extra]


@pytest.fixture(scope="session")
def model_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    p = tmp_path_factory.mktemp("model") / "model.pt"
    tiny_model().save(p)
    return p.read_bytes()


@pytest.fixture
def inputs(tmp_path: Path, model_bytes: bytes) -> Inputs:
    """Fresh valid inputs in ``tmp_path`` (cases may damage them)."""
    return make_inputs(tmp_path, model_bytes)


def make_inputs(tmp_path: Path, model_bytes: bytes | None = None) -> Inputs:
    """Valid inputs for every command in ``tmp_path``: model, init pose, PNG folder, mp4."""
    model = tmp_path / "model.pt"
    if model_bytes is None:
        tiny_model().save(model)
    else:
        model.write_bytes(model_bytes)
    init = tmp_path / "init.json"
    init.write_text(json.dumps([[0.0, 0.0, 0.0, 0.2], [0.0, 0.0, 0.0, 0.2]]))
    video = write_frames(tmp_path / "clip")
    mp4 = write_mp4(tmp_path / "clip.mp4")
    return Inputs(tmp_path, model, init, video, mp4)


@dataclass
class CliResult:
    code: int
    out: str
    err: str


Cli = Callable[[Sequence[str]], CliResult]


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Cli:
    """Run ``torchballet.cli.main`` in-process; argparse's ``SystemExit`` becomes a code."""
    return make_cli(capsys)


def make_cli(capsys: pytest.CaptureFixture[str]) -> Cli:
    """A runner of ``torchballet.cli.main`` that returns the code, stdout and stderr."""
    from torchballet.cli import main

    def run(argv: Sequence[str]) -> CliResult:
        capsys.readouterr()
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse: --help, --version, bad options
            code = exc.code if isinstance(exc.code, int) else 1
        cap = capsys.readouterr()
        return CliResult(code, cap.out, cap.err)

    return run


def assert_user_error(res: CliResult, command: str, *needles: str) -> None:
    """Exit code 2, exactly one stderr line ``torchballet CMD: error: ...`` with the needles."""
    assert res.code == 2, (res.code, res.err, res.out)
    assert "Traceback" not in res.err + res.out
    lines = res.err.splitlines()
    assert len(lines) == 1, res.err
    assert lines[0].startswith(f"torchballet {command}: error: "), lines[0]
    for n in needles:
        assert n.lower() in lines[0].lower(), (n, lines[0])
    assert "error" not in res.out.lower(), res.out


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under ``folder`` with its bytes (``None`` for folders), to compare."""
    out: dict[str, bytes | None] = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), folder)] = None
        for f in filenames:
            p = os.path.join(dirpath, f)
            out[os.path.relpath(p, folder)] = Path(p).read_bytes()
    return out


def leftovers(folder: Path) -> list[str]:
    """Temporary names of the output staging left anywhere under ``folder``."""
    return [
        os.path.relpath(os.path.join(d, n), folder)
        for d, dirs, files in os.walk(folder)
        for n in (*dirs, *files)
        if ".tmp-" in n or ".old-" in n
    ]
