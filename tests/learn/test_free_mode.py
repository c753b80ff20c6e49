from __future__ import annotations

import pytest
import torch

from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError, ParseError
from torchballet.learn.free_mode import FreeModeStats, cv_noise, estimate_free_mode
from torchballet.learn.model import MotionModel, Primitive
from torchballet.learn.model_file import model_from_dict, model_to_dict


def line_model() -> MotionModel:
    t = torch.linspace(0, 1, 201).unsqueeze(1).repeat(1, 4)
    eye = torch.eye(4)
    prim = Primitive("up", "dynamic", t, eye, torch.zeros(4), 0.01 * eye, 200.0, 0.0)
    return MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=25.0)


def test_cv_noise_recovers_the_acceleration_noise(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    acc = 0.05 * torch.randn(4000, 2, 4, generator=g, dtype=torch.float64)
    x = acc.cumsum(0).cumsum(0).float()  # constant velocity plus N(0, 0.05) innovations
    vel, pos = cv_noise([MotionClip(x, 25.0)])
    assert abs(vel - 0.05) < 0.003 and pos == pytest.approx(0.1 * vel)


def test_switching_rates_from_held_out_frames() -> None:
    # Two clips on the model's line; one that leaves it for 20 of its 100 frames.
    on = torch.linspace(0, 1, 40).view(40, 1, 1).expand(40, 2, 4)
    off = torch.full((20, 2, 4), 5.0)
    mixed = MotionClip(torch.cat([on, off, on]).contiguous(), 25.0)
    line = torch.linspace(0, 1, 100).view(100, 1, 1).expand(100, 2, 4)
    side = torch.tensor([0.01, -0.01, 0.0, 0.0])  # off the line by 0.014: sets the scale
    plain = MotionClip((line + side).contiguous(), 25.0)
    stats = estimate_free_mode([plain, plain, mixed], lambda cs: line_model(), floor=0.0)
    assert stats.off_share == pytest.approx(40 / 600)
    assert stats.enter == pytest.approx(2 / (2 * (99 + 99 + 79)))  # one entry per arm
    assert stats.leave == pytest.approx(1 / 20)
    with pytest.raises(ConfigError, match="quantile"):
        estimate_free_mode([mixed], lambda cs: line_model(), quantile=1.5)
    with pytest.raises(ConfigError, match="at least one"):
        estimate_free_mode([], lambda cs: line_model())


def test_model_file_keeps_free_mode() -> None:
    import dataclasses

    stats = FreeModeStats(0.02, 0.2, 0.1, 0.01, 0.05)
    m = dataclasses.replace(line_model(), free_mode=stats)
    assert model_from_dict(model_to_dict(m)).free_mode == stats
    bad = model_to_dict(m)
    bad["free_mode"] = {"enter": "x"}
    with pytest.raises(ParseError, match="free_mode"):
        model_from_dict(bad)
    with pytest.raises(ConfigError, match="enter"):
        FreeModeStats(1.5, 0.2, 0.1, 0.01, 0.05)
