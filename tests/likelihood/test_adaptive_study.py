"""Smoke tests of scripts/study_likelihood_adaptive.py and the real-video diagnostic."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

import torchballet.evaluate.likelihood_peak as peak
from tests.conftest import shared_data_dir

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "study_likelihood_adaptive.py"


def load_script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("study_likelihood_adaptive", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


study = load_script()


def test_tracking_protocol_smoke():
    deltas = torch.tensor([-15.0, 0.0, 15.0])
    res = study.tracking_condition(
        peak.Condition("sketch", 0.0), study.CONFIGS["new"], n_frames=7, every=3,
        deltas=deltas, seed=0, noise_deg=3.0, confidence=0.9, update=True, height=96,
        width=128,
    )
    assert res.moved is not None and res.moved.shape == (2, 8, 3)
    summary = peak.summarise(res, magnitudes=(15.0,))
    assert summary["n_cases"] == 2 * 8 * 2
    assert set(study.CONFIGS) >= {"old", "new"}


def test_overrides_are_typed():
    out = study._parse_overrides(["bg_rate=0.1", "edge_contrast=false", "width_scales=1:1.5"])
    assert out == {"bg_rate": 0.1, "edge_contrast": False, "width_scales": (1.0, 1.5)}


def test_real_video_foreground(tmp_path):
    video = shared_data_dir() / "real" / "dancer_part1.avi"
    if not video.is_file():
        pytest.skip(f"the real dance video is not at {video}")
    png = tmp_path / "fg.png"
    out = study.real_video_diagnostic(str(video), str(png), later=60, n_frames=61)
    assert png.is_file()
    # the blue backdrop is background, the dark sleeves in front of it are not
    assert max(out["border_probability"]) < 0.05
    assert out["arm_probability_frame0"] > 0.5
