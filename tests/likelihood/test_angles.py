from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood, angle_log_likelihood
from torchballet.track.tracker import Tracker


def test_smoke_matches_gaussian() -> None:
    lik = AngleLikelihood(0.2)
    obs = lik.prepare(torch.zeros(2, 2, 4))
    angles = torch.zeros(2, 3, 2, 4)
    angles[0, 1, 0, 0] = 0.2
    ll = lik.log_likelihood(angles, obs)
    assert ll.shape == (2, 3)
    norm = -8 * math.log(0.2 * math.sqrt(2 * math.pi))
    assert ll[0, 0] == pytest.approx(norm, abs=1e-4)
    assert ll[0, 1] == pytest.approx(norm - 0.5, abs=1e-4)


def test_missing_terms_contribute_zero() -> None:
    lik = AngleLikelihood(torch.full((2, 4), 0.1))
    obs = torch.zeros(3, 2, 4)
    obs[0, 1, 2] = float("nan")  # one joint missing
    obs[1] = float("nan")  # whole frame missing
    angles = torch.randn(3, 5, 2, 4, generator=torch.Generator().manual_seed(0))
    ll = lik.log_likelihood(angles, lik.prepare(obs))
    assert torch.isfinite(ll).all()
    assert torch.equal(ll[1], torch.zeros(5))  # flat, not -inf
    full = angle_log_likelihood(angles[:1], torch.zeros(1, 2, 4), torch.tensor(0.1))
    term = -0.5 * (angles[0, :, 1, 2] / 0.1) ** 2 - math.log(0.1 * math.sqrt(2 * math.pi))
    assert torch.allclose(ll[0], full[0] - term, atol=1e-3)


def test_gradcheck() -> None:
    angles = torch.randn(1, 3, 2, 4, dtype=torch.float64, requires_grad=True)
    obs = torch.randn(1, 2, 4, dtype=torch.float64)
    obs[0, 0, 1] = float("nan")
    std = torch.tensor(0.3, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda a: angle_log_likelihood(a, obs, std), (angles,))


def test_bad_input() -> None:
    with pytest.raises(ConfigError):
        AngleLikelihood(0.0)
    with pytest.raises(ConfigError):
        AngleLikelihood(float("nan"))
    with pytest.raises(ShapeError):
        AngleLikelihood(torch.ones(3))
    lik = AngleLikelihood(0.1)
    with pytest.raises(ShapeError, match="observations"):
        lik.prepare(torch.zeros(2, 4))
    with pytest.raises(ValueRangeError):
        lik.prepare(torch.full((1, 2, 4), math.inf))
    with pytest.raises(ShapeError, match="sequences"):
        lik.log_likelihood(torch.zeros(2, 4, 2, 4), torch.zeros(3, 2, 4))


def wave_model() -> MotionModel:
    # two primitives: a raise and a lower of all joints over 20 frames
    t = torch.linspace(0, 1, 20).unsqueeze(1)
    up = torch.cat([t, 0.5 * t, -0.5 * t, t], 1)
    eye = torch.eye(4)
    prims = [
        Primitive("raise", "dynamic", up, eye, up[1] - up[0], 0.01 * eye, 20.0, 2.0, 0.1),
        Primitive("lower", "dynamic", up.flip(0), eye, up[0] - up[1], 0.01 * eye, 20.0, 2.0, 0.1),
    ]
    return MotionModel(
        prims, torch.tensor([[0.1, 0.9], [0.9, 0.1]]), torch.tensor([0.5, 0.5]), fps=30.0
    )


def test_filtering_missing_frames_beats_raw_observations(seed: int) -> None:
    m = wave_model()
    cycle = torch.cat([m.primitives[0].mean, m.primitives[1].mean])
    truth = cycle[torch.arange(100) % 40]
    truth = torch.stack([truth, cycle[(torch.arange(100) + 9) % 40]], 1)  # (T, 2, 4)
    g = torch.Generator().manual_seed(seed)
    obs = truth + 0.1 * torch.randn(truth.shape, generator=g)
    missing = torch.rand(100, generator=g) < 0.3
    obs[missing] = float("nan")
    joint_drop = torch.rand(100, 2, 4, generator=g) < 0.05
    obs[joint_drop] = float("nan")
    raw = float(torch.nanmean((obs - truth) ** 2).sqrt())
    res = Tracker(m, AngleLikelihood(0.1), n_particles=256, seed=seed).track(obs, truth[0])
    est = res.angles[0]
    err_all = float(((est - truth) ** 2).mean().sqrt())
    err_missing = float(((est[missing] - truth[missing]) ** 2).mean().sqrt())
    assert err_all < 0.7 * raw, (err_all, raw)
    assert err_missing < raw, (err_missing, raw)  # filled-in frames are better than noise
    assert not res.degenerate.any()


def test_per_arm_terms_sum_to_total() -> None:
    lik = AngleLikelihood(0.2)
    g = torch.Generator().manual_seed(0)
    angles = torch.randn(2, 6, 2, 4, generator=g)
    obs = torch.randn(2, 2, 4, generator=g)
    obs[1, 0] = float("nan")
    per = lik.log_likelihood_arms(angles, lik.prepare(obs))
    assert per.shape == (2, 6, 2)
    assert torch.allclose(per.sum(-1), lik.log_likelihood(angles, obs), atol=1e-4)
    assert torch.equal(per[1, :, 0], torch.zeros(6))
