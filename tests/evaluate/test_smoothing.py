from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.evaluate.smoothing import (
    CONDITIONS,
    HELD_OUT_TRIALS,
    METHODS,
    Condition,
    corrupt,
    cubic_spline_fill,
    gap_mask,
    hash_seed,
    hold_last,
    linear_fill,
    observation_smoother,
    smoothing_markdown,
    smoothing_spline_fill,
    smoothing_study,
    tune_smoother,
)
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import ConstantVelocityConfig, ConstantVelocityDynamics, Tracker
from torchballet.track.smoother import SmootherConfig, smooth


def gappy(values: torch.Tensor, gaps: list[tuple[int, int]]) -> torch.Tensor:
    """(T,) values copied onto (T, 2, 4) with NaN rows in the gaps."""
    x = values.view(-1, 1, 1).expand(-1, 2, 4).clone()
    for s, e in gaps:
        x[s:e] = math.nan
    return x


def test_gap_mask_cardinality_and_ends(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    m = gap_mask(200, 5, 15, 0.3, g)
    assert m.shape == (200,) and m.dtype == torch.bool
    assert not m[0] and not m[-1]
    assert 0.3 <= float(m.float().mean()) < 0.3 + 15 / 200
    edges = torch.diff(torch.cat([torch.zeros(1), m.float(), torch.zeros(1)]))
    lengths = (edges == -1).nonzero().flatten() - (edges == 1).nonzero().flatten()
    assert int(lengths.min()) >= 5  # gaps may merge into longer ones, never shorter


def test_gap_mask_exception() -> None:
    with pytest.raises(ConfigError):
        gap_mask(10, 5, 15, 0.3, torch.Generator())
    with pytest.raises(ConfigError):
        Condition("x", 6.0, 5, 3)


def test_corrupt_noise_and_missing(seed: int) -> None:
    truth = torch.zeros(400, 2, 4)
    obs, miss = corrupt(truth, Condition("c", 6.0, 2, 4), torch.Generator().manual_seed(seed))
    assert torch.isnan(obs[miss]).all() and not torch.isnan(obs[~miss]).any()
    std = float(obs[~miss].std())
    assert abs(std - math.radians(6.0)) < 0.1 * math.radians(6.0)


def test_baselines_feature() -> None:
    t = torch.arange(20, dtype=torch.float32)
    obs = gappy(0.1 * t, [(5, 9)])
    torch.testing.assert_close(linear_fill(obs)[:, 0, 0], 0.1 * t)
    held = hold_last(obs)[:, 1, 3]
    assert held[5:9].tolist() == pytest.approx([0.4] * 4)
    cubic = gappy(0.001 * (t - 7) ** 3, [(6, 11)])
    torch.testing.assert_close(cubic_spline_fill(cubic)[:, 0, 2], 0.001 * (t - 7) ** 3)
    sm = smoothing_spline_fill(gappy(torch.sin(0.3 * t), [(8, 12)]))
    assert sm.shape == (20, 2, 4) and torch.isfinite(sm).all()
    assert float((sm[:, 0, 0] - torch.sin(0.3 * t)).abs().max()) < 0.05


def test_baselines_exception() -> None:
    with pytest.raises(ConfigError):
        linear_fill(gappy(torch.zeros(5), [(1, 5)]))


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


def test_hash_seed_is_stable() -> None:
    assert hash_seed("05_02", 1, 0) == (502 * 1000 + 1) * 1000
    assert (
        len({hash_seed(t, c, r) for t in ("05_02", "86_01") for c in (0, 1) for r in (0, 1)}) == 8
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


def test_conditions_cover_the_issue_setting_and_a_second_long_gaps() -> None:
    assert CONDITIONS[0] == Condition("6deg_gaps5-15", 6.0, 5, 15, 0.3)
    assert max(c.gap_max for c in CONDITIONS) == 25  # one second at 25 fps
