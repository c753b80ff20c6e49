from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.evaluate.gap_fill import (
    cubic_spline_fill,
    hold_last,
    linear_fill,
    smoothing_spline_fill,
)


def gappy(values: torch.Tensor, gaps: list[tuple[int, int]]) -> torch.Tensor:
    """(T,) values copied onto (T, 2, 4) with NaN rows in the gaps."""
    x = values.view(-1, 1, 1).expand(-1, 2, 4).clone()
    for s, e in gaps:
        x[s:e] = math.nan
    return x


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


def test_hold_last_start() -> None:
    obs = gappy(torch.arange(6, dtype=torch.float32), [(0, 2), (3, 5)])
    assert hold_last(obs)[:, 0, 0].tolist() == [2.0, 2.0, 2.0, 2.0, 2.0, 5.0]
    init = torch.full((2, 4), -1.0)
    assert hold_last(obs, init)[:, 1, 3].tolist() == [-1.0, -1.0, 2.0, 2.0, 2.0, 5.0]
    nothing = gappy(torch.zeros(4), [(0, 4)])
    assert hold_last(nothing, init).eq(-1.0).all()
    with pytest.raises(ConfigError, match="hold_last needs at least 1 seen frame"):
        hold_last(nothing)
