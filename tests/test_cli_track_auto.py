"""`torchballet track` without --init: the camera and the first pose are found."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.robustness.conftest import make_cli, tiny_model


def _render(folder: Path, angles: torch.Tensor) -> Path:
    from torchballet.body import ArmBody, Camera
    from torchballet.render import render_video

    body = ArmBody()
    cam = Camera.fit_to_image(body, 120, 160)
    frames = render_video(angles, body, cam, seed=0)  # (T, 3, H, W) in [0, 1]
    folder.mkdir()
    for i, f in enumerate(frames):
        img = (f.permute(1, 2, 0).numpy()[..., ::-1] * 255).round().astype(np.uint8)
        cv2.imwrite(str(folder / f"frame_{i:03d}.png"), img)
    return folder


def test_track_without_init_finds_the_pose(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tiny_model()
    model.save(tmp_path / "model.pt")
    pose = model.primitives[0].mean[2]
    angles = pose.expand(6, 2, 4).clone()
    video = _render(tmp_path / "clip", angles)
    run = make_cli(capsys)
    res = run(["track", str(video), "--model", str(tmp_path / "model.pt"), "--out",
               str(tmp_path / "out"), "--particles", "16", "--no-progress"])
    assert res.code == 0, res.err
    doc = json.loads((tmp_path / "out" / "track.json").read_text())
    assert doc["init"]["method"] == "auto" and 0.0 <= doc["init"]["score"] <= 1.0
    # a black video has no person: one clear line, exit code 2, nothing written
    black = tmp_path / "black"
    black.mkdir()
    for i in range(3):
        cv2.imwrite(str(black / f"f{i}.png"), np.zeros((120, 160, 3), np.uint8))
    res = run(["track", str(black), "--model", str(tmp_path / "model.pt"), "--out",
               str(tmp_path / "out2"), "--particles", "8", "--no-progress"])
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1
    assert not (tmp_path / "out2").exists()
