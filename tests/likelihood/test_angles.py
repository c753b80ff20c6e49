from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import (
    AngleLikelihood,
    aligned_mean,
    angle_log_likelihood,
    angle_residual,
    euler_alias,
)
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


# --- periodicity: wrapped residuals, the Euler alias, the branch-consistent mean ---


def test_observation_a_turn_away_scores_the_same(seed: int) -> None:
    # CMU tracks are continuous and leave (-pi, pi]; a full turn is the same pose
    g = torch.Generator().manual_seed(seed)
    angles = torch.randn(2, 7, 2, 4, generator=g)
    obs = angles[:, 0] + 0.05 * torch.randn(2, 2, 4, generator=g)
    turns = torch.randint(-2, 3, (2, 2, 4), generator=g).float()
    turns[0, 0, 0] = 1.0  # at least one shifted joint
    lik = AngleLikelihood(0.1)
    ll = lik.log_likelihood(angles, obs)
    ll_turned = lik.log_likelihood(angles, obs + 2 * math.pi * turns)
    assert torch.allclose(ll, ll_turned, atol=1e-3)
    plain = AngleLikelihood(0.1, wrap=False).log_likelihood(angles, obs + 2 * math.pi * turns)
    assert bool((plain[0] < ll[0] - 100).all())  # the old behaviour: a turn = far away


def test_euler_alias_likelihood_scores_the_alias_as_the_observation(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(1, 2, 4, generator=g)
    parts = torch.stack([obs[0], euler_alias(obs[0]), obs[0] + 0.3], 0).unsqueeze(0)  # (1,3,2,4)
    ll = AngleLikelihood(0.1, euler_alias=True).log_likelihood(parts, obs)
    assert ll[0, 0] == pytest.approx(float(ll[0, 1]), abs=1e-3)
    assert ll[0, 2] < ll[0, 0] - 10
    plain = AngleLikelihood(0.1).log_likelihood(parts, obs)
    assert plain[0, 1] < plain[0, 0] - 10  # without the option the alias is far


def test_angle_residual_nan_and_branch() -> None:
    ref = torch.tensor([[0.1, 0.2, 0.3, 0.4], [float("nan"), 0.0, 0.0, 1.0]])
    r = angle_residual(ref + 2 * math.pi, ref)
    assert torch.allclose(r[0], torch.zeros(4), atol=1e-5)
    assert torch.isnan(r[1, 0]) and torch.allclose(r[1, 1:], torch.zeros(3), atol=1e-5)
    r_alias = angle_residual(euler_alias(ref[:1]), ref[:1], euler_alias=True)
    assert torch.allclose(r_alias, torch.zeros(1, 4), atol=1e-5)
    assert torch.equal(angle_residual(ref + 7.0, ref, wrap=False)[0], torch.full((4,), 7.0))


def test_aligned_mean_averages_on_one_branch() -> None:
    base = torch.tensor([0.3, -0.2, 2.0, 0.5])
    # two particles showing the same pose, one a turn away on every joint
    parts = torch.stack([base, base - 2 * math.pi]).view(1, 2, 1, 4).expand(1, 2, 2, 4)
    w = torch.full((1, 2), 0.5)
    plain = torch.einsum("bp,bpaj->baj", w, parts)
    assert torch.allclose(plain[0, 0], base - math.pi)  # a pose neither particle shows
    m = aligned_mean(parts, w, base.expand(1, 2, 4))
    assert torch.allclose(m[0, 0], base, atol=1e-5)
    m_arms = aligned_mean(
        parts, w.unsqueeze(-1).expand(1, 2, 2), base.expand(1, 2, 4) - 2 * math.pi
    )
    assert torch.allclose(m_arms[0, 1], base - 2 * math.pi, atol=1e-5)  # the reference's branch
    assert torch.allclose(aligned_mean(parts, w, base.expand(1, 2, 4), wrap=False), plain)
    lik = AngleLikelihood(0.1)
    assert torch.equal(lik.posterior_mean(parts, w, base.expand(1, 2, 4)), m)


def test_gradcheck_wrapped_and_alias() -> None:
    g = torch.Generator().manual_seed(3)
    angles = torch.randn(1, 3, 2, 4, dtype=torch.float64, generator=g, requires_grad=True)
    obs = torch.randn(1, 2, 4, dtype=torch.float64, generator=g) + 2 * math.pi
    obs[0, 1, 2] = float("nan")
    std = torch.tensor(0.7, dtype=torch.float64)
    for alias in (False, True):
        assert torch.autograd.gradcheck(
            lambda a, al=alias: angle_log_likelihood(a, obs, std, euler_alias=al), (angles,)
        )


def test_bad_input_periodic() -> None:
    with pytest.raises(ConfigError, match="wrap"):
        AngleLikelihood(0.1, wrap=False, euler_alias=True)
    with pytest.raises(ShapeError, match="weights"):
        aligned_mean(torch.zeros(1, 3, 2, 4), torch.ones(1, 4), torch.zeros(1, 2, 4))
    with pytest.raises(ShapeError, match="reference"):
        aligned_mean(torch.zeros(1, 3, 2, 4), torch.ones(1, 3), torch.zeros(2, 4))
    with pytest.raises(ShapeError, match="angles"):
        euler_alias(torch.zeros(2, 3))


def test_tracker_follows_a_track_one_turn_away(seed: int) -> None:
    # The pose starts a full turn away from its observations (as CMU tracks that
    # left (-pi, pi] do): with the wrapped likelihood the filter follows the pose;
    # the plain difference (the old likelihood) keeps it lost for the whole clip.
    m = wave_model()
    t = torch.arange(60, dtype=torch.float32)
    truth = torch.stack(
        [0.5 * torch.sin(t / 8), 0.3 * torch.cos(t / 10), 0.2 * t / 60, 0.8 + 0 * t], 1
    )
    truth = truth.unsqueeze(1).expand(60, 2, 4)
    g = torch.Generator().manual_seed(seed)
    obs = truth + 0.05 * torch.randn(truth.shape, generator=g)
    init = truth[0].clone()
    init[:, 2] += 2 * math.pi
    errs = {}
    for wrap in (True, False):
        res = Tracker(
            m,
            AngleLikelihood(0.05, wrap=wrap),
            n_particles=128,
            dynamics="constant_velocity",
            seed=seed,
        ).track(obs, init)
        errs[wrap] = float(angle_residual(res.angles[0, 10:], truth[10:]).pow(2).mean().sqrt())
    assert errs[True] < 0.1, errs
    assert errs[False] > 0.5, errs


def test_repr_is_short() -> None:
    assert repr(AngleLikelihood(0.1)) == "AngleLikelihood(std=0.1, wrap=True, euler_alias=False)"
    per_joint = AngleLikelihood(torch.tensor([[0.05] * 4, [0.2] * 4]), euler_alias=True)
    assert repr(per_joint) == (
        "AngleLikelihood(std=<(2, 4) in [0.05, 0.2]>, wrap=True, euler_alias=True)"
    )
