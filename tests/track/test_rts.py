from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ShapeError
from torchballet.track.rts import rts_smooth


def dense_posterior(lam, eta, init_mean, dt, q, init_std, init_vstd, rho=1.0, pos_std=0.0):
    """The same model's posterior by one dense solve over all frames (reference)."""
    t_len, d = eta.shape[1], eta.shape[2]
    s = 2 * d
    eye = torch.eye(d, dtype=torch.float64)
    f = torch.cat([torch.cat([eye, dt * eye], 1), torch.cat([0 * eye, rho * eye], 1)], 0)
    qm = torch.cat(
        [
            torch.cat([(q * dt**3 / 3 + pos_std**2 * dt) * eye, q * dt**2 / 2 * eye], 1),
            torch.cat([q * dt**2 / 2 * eye, q * dt * eye], 1),
        ],
        0,
    )
    qi = torch.linalg.inv(qm)
    big = torch.zeros(t_len * s, t_len * s, dtype=torch.float64)
    vec = torch.zeros(t_len * s, dtype=torch.float64)
    p0i = torch.diag(
        torch.cat([torch.full((d,), init_std**-2), torch.full((d,), init_vstd**-2)])
    ).double()
    big[:s, :s] += p0i
    vec[:d] += init_mean[0] / init_std**2
    for t in range(t_len):
        big[t * s : t * s + d, t * s : t * s + d] += lam[0, t]
        vec[t * s : t * s + d] += eta[0, t]
        if t > 0:
            a, b = (t - 1) * s, t * s
            big[a : a + s, a : a + s] += f.T @ qi @ f
            big[b : b + s, b : b + s] += qi
            big[a : a + s, b : b + s] -= f.T @ qi
            big[b : b + s, a : a + s] -= qi @ f
    cov = torch.linalg.inv(big)
    mean = cov @ vec
    idx = torch.cat([torch.arange(t * s, t * s + d) for t in range(t_len)])
    m = mean[idx].view(t_len, d)
    c = torch.stack([cov[t * s : t * s + d, t * s : t * s + d] for t in range(t_len)])
    return m, c


@pytest.mark.parametrize("damping,pos_std", [(0.0, 0.0), (8.0, 0.3)])
def test_rts_smooth_is_the_exact_gaussian_posterior(seed: int, damping: float, pos_std: float):
    g = torch.Generator().manual_seed(seed)
    t_len, d, dt = 12, 2, 0.04
    a = torch.randn(1, t_len, d, d, generator=g, dtype=torch.float64)
    lam = a @ a.transpose(-1, -2) * 30
    lam[0, 4:8] = 0.0  # a gap
    eta = torch.randn(1, t_len, d, generator=g, dtype=torch.float64) * 10
    init = torch.randn(1, d, generator=g, dtype=torch.float64)
    out = rts_smooth(
        lam,
        eta,
        init,
        dt=dt,
        accel_std=3.0,
        init_std=0.7,
        init_velocity_std=2.0,
        velocity_damping=damping,
        position_std=pos_std,
    )
    m, c = dense_posterior(
        lam, eta, init, dt, 9.0, 0.7, 2.0, rho=math.exp(-damping * dt), pos_std=pos_std
    )
    torch.testing.assert_close(out.mean[0], m, rtol=1e-6, atol=1e-8)
    torch.testing.assert_close(out.cov[0], c, rtol=1e-6, atol=1e-9)


def test_rts_smooth_per_joint_settings_and_bad_count() -> None:
    lam = torch.eye(4, dtype=torch.float64).expand(2, 6, 4, 4) * 10
    eta = torch.ones(2, 6, 4, dtype=torch.float64)
    kw = dict(dt=0.04, init_std=1.0, init_velocity_std=1.0)
    per = rts_smooth(lam, eta, torch.zeros(2, 4), accel_std=(1.0, 2.0, 3.0, 4.0), **kw)
    one = rts_smooth(lam[..., :1, :1], eta[..., :1], torch.zeros(2, 1), accel_std=3.0, **kw)
    torch.testing.assert_close(per.mean[..., 2], one.mean[..., 0])
    with pytest.raises(ShapeError):
        rts_smooth(lam, eta, torch.zeros(2, 4), accel_std=(1.0, 2.0, 3.0), **kw)


def test_rts_smooth_gradcheck() -> None:
    lam = torch.eye(1, dtype=torch.float64).expand(1, 5, 1, 1) * 20
    eta = torch.randn(1, 5, 1, dtype=torch.float64, requires_grad=True)

    def f(e: torch.Tensor) -> torch.Tensor:
        return rts_smooth(
            lam, e, torch.zeros(1, 1), dt=0.1, accel_std=2.0, init_std=1.0, init_velocity_std=1.0
        ).mean

    assert torch.autograd.gradcheck(f, (eta,))
