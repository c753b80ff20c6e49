import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.learn.dynamics import (
    duration_stats,
    fit_linear_dynamics,
    fit_static_dynamics,
    transition_matrix,
)


def _simulate(a, d, b, m, l, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.zeros(m, l, a.shape[0], dtype=torch.float64)
    x[:, 0] = torch.randn(m, a.shape[0], generator=g, dtype=torch.float64)
    for n in range(1, l):
        w = torch.randn(m, a.shape[0], generator=g, dtype=torch.float64)
        x[:, n] = x[:, n - 1] @ a.T + d + w @ b.T
    return x


def test_linear_dynamics_recovers_parameters(seed):
    a = torch.tensor(
        [[0.9, 0.1, 0.0, 0.0], [0.0, 0.8, 0.0, 0.1], [0.0, 0.0, 0.95, 0.0], [0.05, 0.0, 0.0, 0.7]],
        dtype=torch.float64,
    )
    d = torch.tensor([0.1, -0.2, 0.05, 0.3], dtype=torch.float64)
    b = torch.diag(torch.tensor([0.05, 0.02, 0.03, 0.04], dtype=torch.float64))
    x = _simulate(a, d, b, 200, 30, seed)
    dyn = fit_linear_dynamics(x, ridge=1e-6, noise_floor=0.0)
    assert dyn.A.shape == (4, 4) and dyn.D.shape == (4,) and dyn.B.shape == (4, 4)
    assert torch.allclose(dyn.A, a, atol=0.03)
    assert torch.allclose(dyn.D, d, atol=0.03)
    assert torch.allclose(dyn.B @ dyn.B.T, b @ b.T, atol=2e-4)
    assert torch.equal(dyn.B, torch.tril(dyn.B))


def test_ridge_pulls_towards_identity():
    x = torch.randn(1, 3, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    dyn = fit_linear_dynamics(x, ridge=1e6)
    assert torch.allclose(dyn.A, torch.eye(4, dtype=torch.float64), atol=1e-4)


def test_linear_dynamics_mask_and_empty():
    x = torch.randn(2, 5, 3, generator=torch.Generator().manual_seed(1))
    mask = torch.zeros(2, 5, dtype=torch.bool)
    dyn = fit_linear_dynamics(x, mask, noise_floor=0.01)
    assert torch.equal(dyn.A, torch.eye(3)) and torch.allclose(dyn.B, 0.01 * torch.eye(3))
    assert dyn.A.dtype == torch.float32


def test_static_dynamics_holds_pose(seed):
    g = torch.Generator().manual_seed(seed)
    pose = torch.tensor([0.3, -0.2, 1.0, 0.5])
    x = pose + 0.01 * torch.randn(4, 20, 4, generator=g)
    dyn = fit_static_dynamics(x, rho=0.8)
    fixed = torch.linalg.solve(torch.eye(4) - dyn.A, dyn.D)
    assert torch.allclose(fixed, pose, atol=0.01)
    assert float(dyn.B.diagonal().max()) < 0.05


def test_dynamics_exceptions():
    x = torch.zeros(1, 4, 2)
    with pytest.raises(ConfigError):
        fit_linear_dynamics(x, ridge=-1.0)
    with pytest.raises(ConfigError):
        fit_static_dynamics(x, rho=1.5)


def test_transition_matrix_counts():
    t, p0 = transition_matrix([[0, 1, 2, 1], [1, 2]], 3, smoothing=0.0)
    assert torch.allclose(t.sum(1), torch.ones(3, dtype=torch.float64))
    assert t[0, 1] == 1.0 and t[1, 2] == 1.0
    assert t[2, 1] == 1.0
    assert torch.allclose(p0, torch.tensor([0.5, 0.5, 0.0], dtype=torch.float64))


def test_transition_matrix_smoothing_and_unvisited_rows():
    t, p0 = transition_matrix([[0, 0, 1]], 3, smoothing=0.5)
    assert torch.allclose(t.sum(1), torch.ones(3, dtype=torch.float64))
    assert bool((t > 0).all()) and t[0, 0] == t[0, 1]
    t0, _ = transition_matrix([[0, 1]], 3, smoothing=0.0)
    assert torch.allclose(t0[2], torch.full((3,), 1 / 3, dtype=torch.float64))
    with pytest.raises(ConfigError):
        transition_matrix([[0, 3]], 3)
    with pytest.raises(ConfigError):
        transition_matrix([[0]], 3, smoothing=-1)


def test_duration_stats():
    durs = torch.tensor([10, 12, 14, 30])
    labs = torch.tensor([0, 0, 0, 1])
    mean, std, speed = duration_stats(durs, labs, torch.tensor([12, 30]))
    assert mean.tolist() == pytest.approx([12.0, 30.0])
    assert std[0].item() == pytest.approx((8 / 3) ** 0.5)
    assert speed[1].item() == pytest.approx(0.02)
    assert speed[0].item() > 0.1
