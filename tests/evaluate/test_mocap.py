from __future__ import annotations

import doctest
from pathlib import Path

import pytest
import torch

import torchballet.evaluate.mocap as mocap_module
from torchballet.body import ArmBody
from torchballet.errors import ConfigError
from torchballet.evaluate.mocap import hold_last, mocap_scores, mocap_study


def test_doctests() -> None:
    res = doctest.testmod(mocap_module)
    assert res.failed == 0 and res.attempted > 0


def test_hold_last_fills_gaps_causally() -> None:
    obs = torch.tensor([float("nan"), 1.0, float("nan"), float("nan"), 4.0]).view(5, 1, 1)
    out = hold_last(obs, torch.full((1, 1), -1.0)).flatten().tolist()
    assert out == [-1.0, 1.0, 1.0, 1.0, 4.0]


def test_mocap_scores() -> None:
    body = ArmBody()
    truth = torch.zeros(8, 2, 4)
    every = torch.ones(8, dtype=torch.bool)
    assert mocap_scores(truth, truth, every, body) == {"rmse": 0.0, "cm": 0.0,
                                                       "lost_frames_pct": 0.0}
    bent = truth.clone()
    bent[4:, :, 3] = 1.5  # elbows bent 86 degrees on half the frames: far beyond 15% of the arm
    s = mocap_scores(bent, truth, every, body)
    assert s["lost_frames_pct"] == 50.0 and s["cm"] > 0
    nothing = mocap_scores(bent, truth, torch.zeros(8, dtype=torch.bool), body)
    assert nothing["cm"] != nothing["cm"]  # NaN when no frame is scored


def test_mocap_study_smoke(cmu_dir: Path, tmp_path: Path) -> None:
    res = mocap_study(cmu_dir, trials=["05_08"], train=["05_03"], max_frames=20,
                      presets=["constant_velocity"], n_particles=16, cache=tmp_path)
    (row,) = res["rows"]
    assert row["trial"] == "05_08" and row["frames"] == 20
    assert set(row["constant_velocity"]) == {"all", "seen", "missing"}
    assert row["arm_length_cm"] > 30
    with pytest.raises(ConfigError, match="valid presets"):
        mocap_study(cmu_dir, presets=["nope"])
    with pytest.raises(ConfigError, match="not found"):
        mocap_study(tmp_path)
