"""``torchballet synth``: new motion and video into a folder written as a unit."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.robustness.conftest import Cli, Inputs, make_cli, make_inputs


@pytest.fixture
def inputs(tmp_path: Path) -> Inputs:
    return make_inputs(tmp_path)


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Cli:
    return make_cli(capsys)


def test_synth_writes_angles_and_video(cli: Cli, inputs: Inputs) -> None:
    res = cli(inputs.synth("--seed", "2", "--yaw", "45"))
    assert res.code == 0, res.err
    out = inputs.root / "synth"
    doc = json.loads((out / "angles.json").read_text())
    angles = np.asarray(doc["angles"])
    assert angles.shape == (3, 2, 4) and np.isfinite(angles).all() and doc["fps"] == 25.0
    npz = np.load(out / "angles.npz")
    np.testing.assert_allclose(npz["angles"], angles, atol=1e-6)
    assert npz["keypoints"].shape == (3, 2, 3, 2)
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    cap.release()


def test_synth_same_seed_same_motion(cli: Cli, inputs: Inputs) -> None:
    assert cli(inputs.synth("--seed", "7")).code == 0
    first = (inputs.root / "synth" / "angles.json").read_text()
    assert cli(inputs.synth("--seed", "7", "--overwrite")).code == 0
    assert (inputs.root / "synth" / "angles.json").read_text() == first
