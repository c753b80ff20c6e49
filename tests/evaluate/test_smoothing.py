from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.evaluate import corruption, gap_fill
from torchballet.evaluate.smoothing import (
    HELD_OUT_TRIALS,
    METHODS,
    Condition,
    observation_smoother,
    smoothing_markdown,
    smoothing_study,
    tune_smoother,
)
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import ConstantVelocityConfig, ConstantVelocityDynamics, Tracker
from torchballet.track.smoother import SmootherConfig, smooth


def test_observation_smoother_is_what_smooth_sees() -> None:
    prim = Primitive(
        "a",
        "dynamic",
        torch.zeros(5, 4),
        torch.eye(4),
        torch.zeros(4),
        0.01 * torch.eye(4),
        5.0,
        1.0,
    )
    model = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=25.0)
    g = torch.Generator().manual_seed(0)
    t = torch.arange(50, dtype=torch.float32) / 25.0
    truth = 0.5 * torch.sin(2 * t).view(-1, 1, 1).expand(-1, 2, 4).contiguous()
    obs = truth + 0.05 * torch.randn(truth.shape, generator=g)
    obs[20:30] = math.nan
    dyn = ConstantVelocityDynamics(ConstantVelocityConfig(position_std=0.05, velocity_std=0.02))
    res = Tracker(model, AngleLikelihood(0.05), 96, dynamics=dyn).track(
        obs, obs[0], keep_history=True
    )
    cfg = SmootherConfig()
    torch.testing.assert_close(
        smooth(res, dyn, 25.0, cfg).angles[0],
        observation_smoother(obs, 0.05, 25.0, cfg),
        atol=1e-3,
        rtol=0,
    )


def test_tuning_refuses_held_out_trials(tmp_path) -> None:
    with pytest.raises(ConfigError, match="held-out"):
        tune_smoother(tmp_path, [SmootherConfig()], trials=["05_02", HELD_OUT_TRIALS[0]])


def test_study_refuses_unknown_methods(tmp_path) -> None:
    with pytest.raises(ConfigError, match="unknown methods"):
        smoothing_study(tmp_path, ["05_02"], methods=["magic"])


def test_smoothing_study_smoke(cmu_dir, tmp_path) -> None:
    cond = [Condition("6deg_gaps5-15", 6.0, 5, 15)]
    out = smoothing_study(
        cmu_dir,
        ["05_03"],
        cond,
        n_particles=32,
        max_frames=60,
        cache=tmp_path,
    )
    (row,) = out["rows"]
    assert row["trial"] == "05_03" and row["role"] == "tuning" and row["frames"] == 60
    for m in METHODS:
        assert row[m]["gap_cm"] > 0 and row[m]["seen_cm"] >= 0
    # Interpolation leaves the seen frames as observed; the smoothers do not.
    assert row["linear"]["seen_cm"] == pytest.approx(row["raw_seen_cm"], rel=1e-5)
    (summary,) = out["summary"]
    assert set(summary["smoother_gap_ratio"]) >= {"hold_last", "cubic_spline"}
    text = smoothing_markdown(out)
    assert "mixture_smoother" in text and "6deg_gaps5-15" in text


def test_smoothing_re_exports_its_parts() -> None:
    import torchballet.evaluate.smoothing as smoothing

    for name in corruption.__all__:
        assert getattr(smoothing, name) is getattr(corruption, name)
    for name in gap_fill.__all__:
        assert getattr(smoothing, name) is getattr(gap_fill, name)
    assert set(corruption.__all__) | set(gap_fill.__all__) <= set(smoothing.__all__)
