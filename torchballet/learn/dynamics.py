"""Per-primitive dynamics, transition matrix, initial distribution and durations.

Each primitive's dynamics is the linear model of the paper,
``theta_n = A theta_{n-1} + D + B w_n`` with ``w_n ~ N(0, I)``, fitted by ridge
least squares on its instances resampled to the primitive's length ``L`` (one step
of the length-normalised trajectory). The ridge pulls ``A`` towards the identity, so
a primitive seen a few times still gets stable dynamics. Static primitives (held
poses) get a mean-reverting model ``A = rho I``, ``D = (1 - rho) * pose``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torchballet.errors import ConfigError

__all__ = [
    "Dynamics",
    "fit_linear_dynamics",
    "fit_static_dynamics",
    "transition_matrix",
    "duration_stats",
]


@dataclass(frozen=True)
class Dynamics:
    """``theta_n = A theta_{n-1} + D + B w``.

    Attributes:
        A: shape :math:`(J, J)`.
        D: shape :math:`(J,)`.
        B: lower-triangular noise factor, shape :math:`(J, J)`.
    """

    A: torch.Tensor
    D: torch.Tensor
    B: torch.Tensor


def _noise_factor(res: torch.Tensor, noise_floor: float) -> torch.Tensor:
    """Cholesky factor of the residual covariance plus ``noise_floor**2 * I``."""
    j = res.shape[-1]
    cov = res.T @ res / max(1, res.shape[0]) if res.shape[0] else torch.zeros(j, j, dtype=res.dtype)
    cov = 0.5 * (cov + cov.T) + (noise_floor**2) * torch.eye(j, dtype=res.dtype)
    return torch.linalg.cholesky(cov)


def fit_linear_dynamics(
    instances: torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    ridge: float = 1e-2,
    noise_floor: float = 1e-3,
) -> Dynamics:
    """Ridge least-squares fit of ``theta_n = A theta_{n-1} + D + B w``.

    Minimises ``sum ||theta_n - A theta_{n-1} - D||^2 + ridge * n_pairs * ||A - I||_F^2``
    over all consecutive pairs of all instances (``D`` is not penalised).

    Args:
        instances: length-normalised instances, shape :math:`(M, L, J)`.
        mask: optional bool :math:`(M, L)` of valid rows (pairs need both rows valid).
        ridge: strength of the pull of ``A`` towards ``I`` (per pair).
        noise_floor: standard deviation added to the residual covariance (radians).

    Returns:
        The fitted :class:`Dynamics` (same dtype as ``instances``).

    Raises:
        ConfigError: when ``ridge`` or ``noise_floor`` is negative.

    Example:
        >>> x = torch.linspace(0, 1, 10).view(1, 10, 1).repeat(3, 1, 2)
        >>> fit_linear_dynamics(x).A.shape
        torch.Size([2, 2])
    """
    if ridge < 0 or noise_floor < 0:
        raise ConfigError(f"ridge and noise_floor must be >= 0, got {ridge}, {noise_floor}")
    x = instances.to(torch.float64)
    m, l, j = x.shape
    prev, nxt = x[:, :-1].reshape(-1, j), x[:, 1:].reshape(-1, j)
    if mask is not None:
        ok = (mask[:, :-1] & mask[:, 1:]).reshape(-1)
        prev, nxt = prev[ok], nxt[ok]
    n = prev.shape[0]
    eye = torch.eye(j, dtype=x.dtype)
    if n == 0:
        return Dynamics(
            A=eye.to(instances.dtype),
            D=torch.zeros(j, dtype=instances.dtype),
            B=(noise_floor * eye).to(instances.dtype),
        )
    z = torch.cat([prev, torch.ones(n, 1, dtype=x.dtype)], dim=1)  # (n, J+1)
    pen = torch.zeros(j + 1, j + 1, dtype=x.dtype)
    pen[:j, :j] = eye * (ridge * n)
    w0 = torch.cat([eye, torch.zeros(1, j, dtype=x.dtype)], dim=0)  # W = [A^T; D^T]
    lhs = z.T @ z + pen + 1e-9 * torch.eye(j + 1, dtype=x.dtype)
    w = torch.linalg.solve(lhs, z.T @ nxt + pen @ w0)
    a, d = w[:j].T, w[j]
    res = nxt - prev @ a.T - d
    b = _noise_factor(res, noise_floor)
    dt = instances.dtype
    return Dynamics(A=a.to(dt), D=d.to(dt), B=b.to(dt))


def fit_static_dynamics(
    instances: torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    rho: float = 0.9,
    noise_floor: float = 1e-3,
) -> Dynamics:
    """Mean-reverting dynamics of a held pose: ``A = rho I``, ``D = (1 - rho) pose``.

    Args:
        instances: frames of the holds, shape :math:`(M, L, J)`.
        mask: optional bool :math:`(M, L)` of valid rows.
        rho: how much of the previous deviation from the pose survives a step.
        noise_floor: standard deviation added to the residual covariance (radians).

    Returns:
        The :class:`Dynamics` holding the pose mean.

    Raises:
        ConfigError: when ``rho`` is outside ``[0, 1]``.
    """
    if not 0.0 <= rho <= 1.0:
        raise ConfigError(f"rho must be in [0, 1], got {rho}")
    x = instances.to(torch.float64)
    m, l, j = x.shape
    ok = torch.ones(m, l, dtype=torch.bool) if mask is None else mask
    pose = x[ok].mean(0)
    eye = torch.eye(j, dtype=x.dtype)
    a, d = rho * eye, (1 - rho) * pose
    prev, nxt = x[:, :-1].reshape(-1, j), x[:, 1:].reshape(-1, j)
    pair = (ok[:, :-1] & ok[:, 1:]).reshape(-1)
    res = nxt[pair] - prev[pair] @ a.T - d
    b = _noise_factor(res, noise_floor)
    dt = instances.dtype
    return Dynamics(A=a.to(dt), D=d.to(dt), B=b.to(dt))


def transition_matrix(
    label_sequences: Sequence[Sequence[int]], n_primitives: int, *, smoothing: float = 0.1
) -> tuple[torch.Tensor, torch.Tensor]:
    """Transition matrix and initial distribution by counting, with additive smoothing.

    Args:
        label_sequences: per training sequence its primitives in order.
        n_primitives: ``K``.
        smoothing: pseudo-count added to every cell (``> 0`` keeps every row valid).

    Returns:
        ``(transitions, initial)``: float64 of shapes :math:`(K, K)` (rows sum to 1)
        and :math:`(K,)` (sums to 1).

    Raises:
        ConfigError: on a negative smoothing, no data with zero smoothing, or a
            label outside ``[0, K)``.

    Example:
        >>> t, p0 = transition_matrix([[0, 1, 0]], 2)
        >>> t.shape, p0.shape
        (torch.Size([2, 2]), torch.Size([2]))
    """
    if smoothing < 0:
        raise ConfigError(f"smoothing must be >= 0, got {smoothing}")
    counts = torch.full((n_primitives, n_primitives), float(smoothing), dtype=torch.float64)
    init = torch.full((n_primitives,), float(smoothing), dtype=torch.float64)
    for seq in label_sequences:
        labs = torch.as_tensor(list(seq), dtype=torch.long)
        if labs.numel() == 0:
            continue
        if int(labs.min()) < 0 or int(labs.max()) >= n_primitives:
            raise ConfigError(f"labels must be in [0, {n_primitives}), got {labs.tolist()}")
        init[labs[0]] += 1
        if labs.numel() > 1:
            flat = labs[:-1] * n_primitives + labs[1:]
            counts += torch.bincount(flat, minlength=n_primitives**2).view(
                n_primitives, n_primitives
            )
    rows = counts.sum(1, keepdim=True)
    # a primitive never followed by anything (and no smoothing): uniform row
    counts = torch.where(rows > 0, counts, torch.ones_like(counts))
    if float(init.sum()) <= 0:
        init = torch.ones_like(init)
    return counts / counts.sum(1, keepdim=True), init / init.sum()


def duration_stats(
    durations: torch.Tensor,
    labels: torch.Tensor,
    mean_lengths: torch.Tensor,
    *,
    min_speed_std: float = 0.02,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per primitive duration mean and std (frames) and speed-factor std.

    The speed factor of an instance is ``L_k / duration``; its spread is reported
    relative to 1 (the mean speed factor is close to 1 because ``L_k`` is the
    median duration).

    Args:
        durations: durations of all segments in frames, long :math:`(M,)`.
        labels: primitive per segment, long :math:`(M,)`.
        mean_lengths: ``L_k``, long :math:`(K,)`.
        min_speed_std: floor of the speed-factor std.

    Returns:
        ``(duration_mean, duration_std, speed_std)``, each float64 :math:`(K,)`.
    """
    k = int(mean_lengths.shape[0])
    d = durations.to(torch.float64)
    counts = torch.bincount(labels, minlength=k).to(torch.float64)
    c = counts.clamp(min=1)
    mean = torch.zeros(k, dtype=torch.float64).index_add_(0, labels, d) / c
    var = torch.zeros(k, dtype=torch.float64).index_add_(0, labels, (d - mean[labels]) ** 2) / c
    speed = mean_lengths[labels].to(torch.float64) / d
    smean = torch.zeros(k, dtype=torch.float64).index_add_(0, labels, speed) / c
    svar = (
        torch.zeros(k, dtype=torch.float64).index_add_(0, labels, (speed - smean[labels]) ** 2) / c
    )
    mean = torch.where(counts > 0, mean, mean_lengths.to(torch.float64))
    return mean, var.sqrt(), svar.sqrt().clamp(min=min_speed_std)
