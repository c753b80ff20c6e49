from __future__ import annotations

import math

import pytest
import torch

from tests.track.smoothing_cases import corrupt, run_cv, smooth_truth
from torchballet.errors import ShapeError
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track.pseudo_observations import history_log_likelihoods, likelihood_information


def test_likelihood_information_recovers_a_gaussian(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    x = 0.3 * torch.randn(3, 200, 4, generator=g, dtype=torch.float64)
    mode = 0.2 * torch.randn(3, 4, generator=g, dtype=torch.float64)
    a = torch.randn(3, 4, 4, generator=g, dtype=torch.float64)
    lam_true = a @ a.transpose(1, 2) + 4 * torch.eye(4, dtype=torch.float64)
    d = x - mode.unsqueeze(1)
    ll = -0.5 * torch.einsum("npi,nij,npj->np", d, lam_true, d) + 7.0
    lam, eta, ok = likelihood_information(x, ll, fit_range=1e9)
    assert ok.all()
    torch.testing.assert_close(lam, lam_true, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(torch.linalg.solve(lam, eta), mode, rtol=1e-6, atol=1e-6)


def test_likelihood_information_flat_and_dead_blocks_carry_nothing() -> None:
    x = torch.randn(3, 64, 4, dtype=torch.float64)
    ll = torch.zeros(3, 64, dtype=torch.float64)
    ll[1] = -0.5 * (x[1] ** 2).sum(-1) / 0.01
    ll[2] = -math.inf  # every likelihood zero (a degenerate frame)
    lam, eta, ok = likelihood_information(x, ll)
    assert ok.tolist() == [False, True, False]
    assert lam[0].abs().max() == 0 and eta[0].abs().max() == 0
    assert lam[2].abs().max() == 0 and torch.isfinite(lam).all() and torch.isfinite(eta).all()


def test_likelihood_information_ignores_particles_a_turn_away() -> None:
    lik = AngleLikelihood(0.05)
    g = torch.Generator().manual_seed(0)
    obs = torch.tensor([[0.3, -0.2, 0.1, 0.5], [0.0, 0.1, -0.3, 0.9]])
    x = obs + 0.05 * torch.randn(1, 128, 2, 4, generator=g)
    x[:, :20, :, 0] += 2 * math.pi  # same poses, another branch of rx
    ll = lik.log_likelihood_arms(x, lik.prepare(obs.unsqueeze(0)))  # (1, P, A)
    blocks = x[0].transpose(0, 1).double()  # (A, P, J)
    lam, eta, ok = likelihood_information(blocks, ll[0].T)
    assert ok.all()
    mode = torch.linalg.solve(lam, eta)
    turns = torch.round((mode - obs.double()) / (2 * math.pi))
    torch.testing.assert_close(mode - 2 * math.pi * turns, obs.double(), atol=1e-4, rtol=0)
    eye = torch.eye(4, dtype=torch.float64).expand(2, 4, 4)
    torch.testing.assert_close(lam, eye / 0.05**2, atol=0.05, rtol=1e-4)  # float32 values


def test_likelihood_information_refuses_a_non_quadratic_fit() -> None:
    x = torch.linspace(-3, 3, 200, dtype=torch.float64).view(1, 200, 1)
    ll = torch.cos(3 * x[..., 0])  # periodic, nothing like a parabola
    _, _, ok = likelihood_information(x, ll, fit_range=1e9, wrap=False)
    assert not ok.any()


def test_likelihood_information_exception() -> None:
    with pytest.raises(ShapeError):
        likelihood_information(torch.zeros(2, 10, 4), torch.zeros(2, 9))


def test_history_log_likelihoods_are_the_likelihood_up_to_a_constant() -> None:
    truth = smooth_truth(30, 0)
    obs, _ = corrupt(truth, 0.05, 0, [(10, 15)])
    res, dyn = run_cv(obs, 0.05, 64)
    lik = AngleLikelihood(0.05)
    assert res.history is not None
    lls = history_log_likelihoods(res.history, dyn)
    for t in (0, 3, 20):
        true = lik.log_likelihood_arms(dyn.angles(res.history[t].state), obs[t : t + 1])
        diff = lls[t] - true.double()
        assert float((diff - diff.mean(1, keepdim=True)).abs().max()) < 1e-3
    assert float(lls[12].std()) < 1e-6  # a missing frame: flat
