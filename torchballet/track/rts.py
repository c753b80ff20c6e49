"""Rauch-Tung-Striebel smoothing of a damped integrated random walk, in information form.

The Gaussian pass of the offline smoother (:func:`~torchballet.track.smoother.smooth`):
``N`` independent blocks of ``D`` angles, each frame adding a Gaussian
pseudo-observation ``eta_t^T x - x^T Lambda_t x / 2`` to the log-density (``Lambda_t
= 0``: a frame without observation), the motion between frames a white-noise
acceleration with a decaying velocity. :func:`rts_smooth` returns the smoothed and the
forward-filtered marginals (:class:`GaussianTrack`); the smoother needs both for its
two-filter re-weighting of the particles.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch

from torchballet.errors import ShapeError

__all__ = ["GaussianTrack", "rts_smooth"]


class GaussianTrack(NamedTuple):
    """Output of :func:`rts_smooth` for ``N`` independent blocks of ``D`` angles.

    Attributes:
        mean: smoothed angles :math:`(N, T, D)`.
        cov: their covariance :math:`(N, T, D, D)`.
        velocity: smoothed angular velocity, radians per second, :math:`(N, T, D)`.
        filtered_mean: forward-filtered angles :math:`(N, T, D)`.
        filtered_cov: their covariance :math:`(N, T, D, D)`.
    """

    mean: torch.Tensor
    cov: torch.Tensor
    velocity: torch.Tensor
    filtered_mean: torch.Tensor
    filtered_cov: torch.Tensor


def rts_smooth(
    precision: torch.Tensor,
    information: torch.Tensor,
    init_mean: torch.Tensor,
    *,
    dt: float,
    accel_std: float | Sequence[float],
    init_std: float,
    init_velocity_std: float,
    velocity_damping: float | Sequence[float] = 0.0,
    position_std: float | Sequence[float] = 0.0,
) -> GaussianTrack:
    """Rauch-Tung-Striebel smoothing of a (damped) integrated random walk.

    State per block: angles ``x`` and velocities ``v`` (per second),
    ``x' = x + dt v + e``, ``v' = rho v + u`` with ``rho = exp(-velocity_damping dt)``
    and the white-noise-acceleration covariance ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``,
    ``q = accel_std^2``, plus ``position_std^2 dt`` on the angles, for each of the
    ``D`` angles. Frame ``t`` adds ``eta_t^T x - x^T Lambda_t x / 2`` to the log-density
    (information form, so ``Lambda_t = 0`` is a frame without observation).

    Args:
        precision: :math:`(N, T, D, D)` positive semi-definite ``Lambda_t``.
        information: :math:`(N, T, D)` ``eta_t``.
        init_mean: prior mean of the first frame's angles :math:`(N, D)`.
        dt: seconds per frame.
        accel_std: see :class:`~torchballet.track.smoother.SmootherConfig`; one
            value, or one per angle of a block (or per joint, repeated over the arms
            of a block).
        init_std: prior standard deviation of the first angles.
        init_velocity_std: prior standard deviation of the first velocities.
        velocity_damping: see :class:`~torchballet.track.smoother.SmootherConfig`
            (one value or per angle).
        position_std: see :class:`~torchballet.track.smoother.SmootherConfig` (one
            value or per angle).

    Returns:
        the :class:`GaussianTrack` (float64).

    Example:
        >>> lam = torch.eye(1, dtype=torch.float64).expand(1, 5, 1, 1) * 100
        >>> eta = 100 * torch.arange(5.0, dtype=torch.float64).view(1, 5, 1)
        >>> g = rts_smooth(lam, eta, torch.zeros(1, 1), dt=1.0, accel_std=1.0,
        ...                init_std=10.0, init_velocity_std=10.0)
        >>> g.mean.shape
        torch.Size([1, 5, 1])
    """
    lam = precision.to(torch.float64)
    eta = information.to(torch.float64)
    n, t_len, d = eta.shape
    eye = torch.eye(d, dtype=torch.float64)
    zero = torch.zeros(d, d, dtype=torch.float64)

    def per_dim(v: float | Sequence[float], name: str) -> torch.Tensor:
        t = torch.as_tensor(v, dtype=torch.float64).flatten()
        if t.numel() == 1:
            return t.expand(d)
        if d % t.numel() != 0:
            raise ShapeError(f"{name} has {t.numel()} values for {d} angles per block")
        return t.repeat(d // t.numel())  # per joint, repeated for each arm of a block

    rho = torch.diag(torch.exp(-per_dim(velocity_damping, "velocity_damping") * dt))
    f = torch.cat([torch.cat([eye, dt * eye], 1), torch.cat([zero, rho], 1)], 0)
    q = torch.diag(per_dim(accel_std, "accel_std") ** 2)
    qx = q * dt**3 / 3 + torch.diag(per_dim(position_std, "position_std") ** 2) * dt
    qm = torch.cat([torch.cat([qx, q * dt**2 / 2], 1), torch.cat([q * dt**2 / 2, q * dt], 1)], 0)
    m = torch.cat([init_mean.to(torch.float64), torch.zeros(n, d, dtype=torch.float64)], -1)
    p0 = torch.cat([torch.full((d,), init_std**2), torch.full((d,), init_velocity_std**2)])
    p = torch.diag(p0.to(torch.float64)).expand(n, 2 * d, 2 * d).clone()
    ident = eye.expand(n, d, d)
    mf, pf, mp, pp = [], [], [], []
    for t in range(t_len):
        if t > 0:
            m = m @ f.T
            p = f @ p @ f.T + qm
        mp.append(m)
        pp.append(p)
        # Information-form update without inverting P: with S = H P H^T and
        # M = P H^T (I + Lambda S)^-1: m += M (eta - Lambda H m), P -= M Lambda H P.
        ph = p[:, :, :d]  # P H^T (N, 2D, D)
        s = ph[:, :d, :]
        lt = lam[:, t]
        # M^T = (I + S Lambda)^-1 H P  (Lambda and S symmetric, so M = P H^T (I + Lambda S)^-1)
        mt = torch.linalg.solve(ident + s @ lt, ph.transpose(1, 2)).transpose(1, 2)
        resid = eta[:, t] - (lt @ m[:, :d].unsqueeze(-1)).squeeze(-1)
        m = m + (mt @ resid.unsqueeze(-1)).squeeze(-1)
        p = p - mt @ lt @ ph.transpose(1, 2)
        p = 0.5 * (p + p.transpose(1, 2))
        mf.append(m)
        pf.append(p)
    ms, ps = [mf[-1]], [pf[-1]]
    for t in range(t_len - 2, -1, -1):
        # G = P_f F^T P_pred^-1, P symmetric: G^T = P_pred^-1 F P_f.
        g = torch.linalg.solve(pp[t + 1], f @ pf[t]).transpose(1, 2)
        m_s = mf[t] + (g @ (ms[0] - mp[t + 1]).unsqueeze(-1)).squeeze(-1)
        p_s = pf[t] + g @ (ps[0] - pp[t + 1]) @ g.transpose(1, 2)
        ms.insert(0, m_s)
        ps.insert(0, 0.5 * (p_s + p_s.transpose(1, 2)))
    mean = torch.stack(ms, 1)
    cov = torch.stack(ps, 1)
    fmean = torch.stack(mf, 1)
    fcov = torch.stack(pf, 1)
    return GaussianTrack(
        mean=mean[..., :d],
        cov=cov[..., :d, :d],
        velocity=mean[..., d:],
        filtered_mean=fmean[..., :d],
        filtered_cov=fcov[..., :d, :d],
    )
