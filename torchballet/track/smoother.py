"""Offline smoothing of a stored filter run: a Gaussian two-filter smoother.

``smooth(result, dynamics, fps)`` takes a :class:`~torchballet.track.result.TrackResult` tracked
with ``keep_history=True`` and returns, for every frame, the posterior of the pose
given *all* frames (before and after), :class:`SmoothResult`. Online filtering is
unchanged; this is a second pass over what the filter stored.

Which smoother, and why (measured in ``docs/results/smoothing.md``):

* Forward-filtering backward-simulation (FFBSi) and the marginal backward smoother
  (FFBSm) need the transition density ``p(x_{t+1} | x_t)``. The mixture's is not
  tractable (speed walk, relocation, jumps, a free mode), and with a Gaussian
  approximation of it they only *re-weight the forward particles*: inside a gap
  those followed the dynamics from the gap's left end and drifted, so no weighting
  of them bridges to the right end. The same holds for genealogy (fixed-lag) smoothers,
  which also collapse onto a few paths after each resampling.
* So the continuous pose is smoothed in Gaussian form. What each frame's observation
  said is recovered from the stored run itself: the ratio of posterior to prior weight
  of a particle is its likelihood (the dynamics' proposal correction removed), and a
  least-squares quadratic fit over the particles gives a Gaussian *pseudo-observation*
  per arm (precision ``Lambda_t``, information ``eta_t``), exact for a Gaussian angle
  likelihood and a local (Laplace-type) approximation for others; a frame without
  information (a gap, a degenerate frame, or one the quadratic does not describe
  because the filter's particles were all far from the observation) gets
  ``Lambda_t = 0``. A Rauch-Tung-Striebel pass with a damped integrated random walk
  (white-noise acceleration, the velocity decaying) turns them into smoothed means and
  covariances: inside a gap a bridge between both ends that uses the motion at each
  end, elsewhere a denoised track.
* The forward particles are then re-weighted by the backward information
  (the generalised two-filter formula ``p(x_t | z_{1:T}) ~ p(x_t | z_{1:t})
  p(z_{t+1:T} | x_t)``, the second factor being the Gaussian ratio of smoothed to
  filtered marginal), which gives smoothed primitive probabilities through the
  dynamics' own :meth:`~torchballet.track.contracts.DynamicsModel.primitive_probs`
  and a particle estimate of the angles (``SmoothResult.particle_angles``).

Only the contracts are used: ``dynamics.angles``, ``log_weight_correction``,
``primitive_probs`` and ``free_probs``; any dynamics and any measurement model work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch

from torchballet.errors import ConfigError, ShapeError
from torchballet.track.contracts import DynamicsModel
from torchballet.track.filter import StepResult
from torchballet.track.resampling import normalize_log_weights
from torchballet.track.result import TrackResult

#: Particle rows (blocks x frames x particles) per chunk of the quadratic fits.
_CHUNK_ROWS = 1 << 18

__all__ = [
    "SmootherConfig",
    "SmoothResult",
    "GaussianTrack",
    "smooth",
    "likelihood_information",
    "rts_smooth",
    "history_log_likelihoods",
]


@dataclass(frozen=True)
class SmootherConfig:
    """Hyper-parameters of :func:`smooth`.

    The three noise settings take one value for every joint or a tuple with one per
    joint ``J`` (shoulder rx, ry, rz, elbow).

    Attributes:
        accel_std: radians per second^(3/2): the spectral density (square root) of the
            white-noise acceleration of each joint angle in the integrated random walk.
            Larger follows faster motion and smooths less.
        velocity_damping: per second; the velocity decays by ``exp(-velocity_damping
            dt)`` each frame (0: the integrated random walk; large: a random walk), so
            a gap is bridged less by extrapolating the motion at its ends. The
            defaults ``accel_std=12, velocity_damping=10`` were chosen on CMU
            05_02-05_04 at 25 fps (``scripts/eval_smoothing.py --tune``); dance stops
            and turns abruptly, and the undamped walk overshoots across gaps.
        position_std: radians per second^(1/2) of extra random-walk noise on the
            angles (variance ``position_std^2 dt`` per frame).
        init_std: radians, prior spread of the first frame's angles around the mean
            of the filter's initial particles (wide: the observations decide).
        init_velocity_std: radians per second, prior spread of the first frame's
            angular velocity.
        min_std: radians; a pseudo-observation is never trusted more than this
            (caps its precision at ``1 / min_std^2``, keeping the algebra conditioned).
    """

    accel_std: float | tuple[float, ...] = 12.0
    velocity_damping: float | tuple[float, ...] = 10.0
    position_std: float | tuple[float, ...] = 0.0
    init_std: float = 1.0
    init_velocity_std: float = 5.0
    min_std: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("accel_std", "init_std", "init_velocity_std", "min_std"):
            for v in _values(getattr(self, name)):
                if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                    raise ConfigError(f"SmootherConfig.{name} must be > 0 and finite, got {v!r}")
        for name in ("velocity_damping", "position_std"):
            for v in _values(getattr(self, name)):
                if not (isinstance(v, (int, float)) and v >= 0 and math.isfinite(v)):
                    raise ConfigError(f"SmootherConfig.{name} must be >= 0 and finite, got {v!r}")


def _values(v: object) -> tuple[object, ...]:
    """A scalar or a per-joint tuple as a tuple (an empty tuple is invalid)."""
    if isinstance(v, tuple):
        return v if v else (math.nan,)
    return (v,)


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


@dataclass
class SmoothResult:
    """The smoothed posterior of ``B`` sequences of ``T`` frames.

    Attributes:
        angles: smoothed posterior-mean joint angles, radians, :math:`(B, T, A, J)`.
        std: their posterior standard deviations, radians, :math:`(B, T, A, J)`.
        covariance: per arm the posterior covariance :math:`(B, T, A, J, J)`.
        particle_angles: the forward particles' mean under the smoothed weights,
            :math:`(B, T, A, J)` (restricted to where the filter's particles went).
        log_weights: smoothed log-weights of each frame's filter particles
            (``history[t].state``), normalised per arm, :math:`(B, T, P, A)`.
        ess: effective sample size of the smoothed weights :math:`(B, T, A)`.
        informative: frames and arms whose observation carried information (the
            quadratic fit found curvature), bool :math:`(B, T, A)`.
        primitive_probs: smoothed probability of each primitive :math:`(B, T, A, K)`,
            ``None`` when the dynamics has no primitives.
        free_probs: smoothed probability of the dynamics' free mode :math:`(B, T, A)`,
            or ``None``.
    """

    angles: torch.Tensor
    std: torch.Tensor
    covariance: torch.Tensor
    particle_angles: torch.Tensor
    log_weights: torch.Tensor
    ess: torch.Tensor
    informative: torch.Tensor
    primitive_probs: torch.Tensor | None = None
    free_probs: torch.Tensor | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.angles.shape[1])


# --------------------------------------------------------------------------- pseudo-observations


def _wrap(x: torch.Tensor) -> torch.Tensor:
    """Angles wrapped into ``(-pi, pi]`` (the likelihood module's ``wrap_angle``)."""
    from torchballet.likelihood.angles import wrap_angle  # lazy: likelihood imports track

    return wrap_angle(x)


def _unwrap_information(
    precision: torch.Tensor, information: torch.Tensor, informative: torch.Tensor
) -> torch.Tensor:
    """Shift each frame's pseudo-observation by whole turns onto the previous one's branch.

    Each joint's mode is moved by a multiple of ``2 pi`` to lie within half a turn of
    the last informative frame's mode, so the Gaussian smoother sees one continuous
    track even where the filter's particles changed branch (same poses).

    Args:
        precision: :math:`(N, T, D, D)`.
        information: :math:`(N, T, D)`.
        informative: bool :math:`(N, T)`.

    Returns:
        the information vectors :math:`(N, T, D)` of the shifted modes.
    """
    n, t_len, d = information.shape
    out = information.clone()
    prev = torch.zeros(n, d, dtype=information.dtype)
    seen = torch.zeros(n, dtype=torch.bool)
    eye = torch.eye(d, dtype=information.dtype)
    for t in range(t_len):
        ok = informative[:, t]
        if not bool(ok.any()):
            continue
        # Blocks without information get the identity (their shift is multiplied by 0).
        lam = torch.where(ok.view(n, 1, 1), precision[:, t], eye)
        # The mode on the curved directions (a pseudo-inverse through a tiny ridge).
        scale = lam.diagonal(dim1=1, dim2=2).amax(-1).view(n, 1, 1)
        mode = torch.linalg.solve(lam + 1e-12 * scale * eye, information[:, t].unsqueeze(-1))
        mode = mode.squeeze(-1)
        turns = torch.where(
            (seen & ok).unsqueeze(-1),
            torch.round((prev - mode) / (2 * math.pi)),
            torch.zeros_like(mode),
        )
        shift = 2 * math.pi * turns
        out[:, t] = information[:, t] + (precision[:, t] @ shift.unsqueeze(-1)).squeeze(-1)
        prev = torch.where(ok.unsqueeze(-1), mode + shift, prev)
        seen = seen | ok
    return out


def _quadratic_features(z: torch.Tensor) -> torch.Tensor:
    """``[1, z_d, z_d z_e (d <= e)]`` of :math:`(N, P, D)` -> :math:`(N, P, F)`."""
    d = z.shape[-1]
    iu = torch.triu_indices(d, d)
    quad = z[..., iu[0]] * z[..., iu[1]]
    return torch.cat([torch.ones_like(z[..., :1]), z, quad], dim=-1)


def _weighted_quadratic_fit(z: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Least-squares coefficients :math:`(N, F)` of ``y ~ [1, z, z z]`` over rows with ``w = 1``."""
    phi = _quadratic_features(z) * w.unsqueeze(-1)  # rows of excluded particles zeroed
    n_feat = phi.shape[-1]
    gram = phi.transpose(1, 2) @ phi
    ridge = 1e-9 * gram.diagonal(dim1=1, dim2=2).mean(-1).clamp_min(1e-12)
    gram = gram + ridge.view(-1, 1, 1) * torch.eye(n_feat, dtype=z.dtype)
    return torch.linalg.solve(gram, (phi * (y * w).unsqueeze(-1)).sum(1))


def likelihood_information(
    angles: torch.Tensor,
    log_likelihood: torch.Tensor,
    *,
    max_precision: float = 1e6,
    fit_range: float = 20.0,
    wrap: bool = True,
    max_misfit: float = 0.05,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A Gaussian pseudo-observation from log-likelihood values at particles.

    Fits ``l(x) ~ c + eta^T x - x^T Lambda x / 2`` by least squares, locally around
    the best particle: over the half of the particles nearest to it in angle space
    (a wrapped likelihood scores a particle a turn away like a near one; those must
    not bend the fit), of those the ones within ``fit_range`` nats of the best (at
    least twice as many as the fit has coefficients), then once more without the
    points the first fit explains worst (beyond three robust standard deviations).
    This is exact where ``l`` is quadratic, as a Gaussian angle likelihood is near
    its observation, and a local (Laplace-type) approximation elsewhere. ``Lambda``
    is then projected onto eigenvalues in ``[0, max_precision]``, the directions
    without curvature carrying no information. Blocks whose values are flat carry
    none at all, and neither do blocks the quadratic does not describe (the
    unexplained share of the values' spread above ``max_misfit``: typically a filter
    whose particles are all far from the observation, where a wrapped likelihood is
    not quadratic): a wrong pseudo-observation would be worse than none.

    Args:
        angles: particle angles :math:`(N, P, D)` (``N`` independent blocks).
        log_likelihood: their log-likelihoods up to a constant per block,
            :math:`(N, P)`; ``-inf`` (and NaN) are left out.
        max_precision: largest eigenvalue of ``Lambda`` (``1 / min_std^2``).
        fit_range: nats below the best particle that still enter the fit.
        wrap: the angles are periodic: fit on the best particle's branch (the
            returned mode lies within half a turn of the best particle).
        max_misfit: largest ``sqrt(residual / total sum of squares)`` of an
            informative fit.

    Returns:
        ``(Lambda (N, D, D), eta (N, D), informative (N,) bool)``, float64.

    Example:
        >>> x = torch.randn(1, 64, 2, dtype=torch.float64)
        >>> lam, eta, ok = likelihood_information(x, -0.5 * ((x - 1.0) ** 2).sum(-1) / 0.01)
        >>> [round(v, 3) for v in torch.linalg.solve(lam[0], eta[0]).tolist()]
        [1.0, 1.0]
    """
    if angles.dim() != 3 or log_likelihood.shape != angles.shape[:2]:
        raise ShapeError(
            f"angles must be (N, P, D) and log_likelihood (N, P), got {tuple(angles.shape)} "
            f"and {tuple(log_likelihood.shape)}"
        )
    x = angles.to(torch.float64)
    ll = torch.nan_to_num(
        log_likelihood.to(torch.float64), nan=-math.inf, posinf=-math.inf, neginf=-math.inf
    )
    n, p, d = x.shape
    n_feat = 1 + d + d * (d + 1) // 2
    finite = torch.isfinite(ll)  # (N, P)
    # 1. The half of the particles nearest the best one (at least 2 F of them), each
    # taken on the best one's branch (a joint angle a turn away is the same pose).
    best_i = ll.argmax(-1)
    best_x = torch.gather(x, 1, best_i.view(n, 1, 1).expand(n, 1, d))
    if wrap:
        x = best_x + _wrap(x - best_x)
    dist = ((x - best_x) ** 2).sum(-1).masked_fill(~finite, math.inf)
    m = min(p, max(2 * n_feat, p // 2))
    near = torch.zeros_like(finite).scatter_(1, torch.topk(dist, m, largest=False).indices, True)
    near &= finite
    # 2. Of those, the ones within fit_range nats of the best (at least 2 F).
    ll_near = ll.masked_fill(~near, -math.inf)
    k = min(m, 2 * n_feat)
    kth = torch.topk(ll_near, k, dim=-1).values[:, -1:]
    best = ll_near.amax(-1, keepdim=True)
    ok = near & (ll_near >= torch.minimum(best - fit_range, kth))
    w = ok.to(x.dtype)
    count = w.sum(-1).clamp_min(1).unsqueeze(-1)  # (N, 1)
    # Centre and scale the particles for a well-conditioned fit.
    c = (x * w.unsqueeze(-1)).sum(1) / count
    var = (((x - c.unsqueeze(1)) ** 2) * w.unsqueeze(-1)).sum(1) / count
    s = var.sqrt().clamp_min(1e-9)  # (N, D)
    z = (x - c.unsqueeze(1)) / s.unsqueeze(1)
    safe = torch.where(ok, ll, torch.zeros_like(ll))
    y = torch.where(ok, safe - (safe * w).sum(-1, keepdim=True) / count, torch.zeros_like(ll))
    spread = y.abs().amax(-1)  # (N,)
    beta = _weighted_quadratic_fit(z, y, w)
    # 3. Refit without the points explained worst (a likelihood that is not quadratic).
    resid = ((_quadratic_features(z) * beta.unsqueeze(1)).sum(-1) - y).abs()
    big = torch.finfo(x.dtype).max
    med = resid.masked_fill(~ok, big).nanquantile(0.5, dim=-1, keepdim=True)
    med = torch.where(med >= big, torch.zeros_like(med), med)
    tol = 3.0 * 1.4826 * med + 1e-6 * (1.0 + spread.unsqueeze(-1))
    ok2 = ok & (resid <= tol)
    refit = (ok2.sum(-1) >= n_feat) & (ok2 != ok).any(-1)
    if bool(refit.any()):
        beta2 = _weighted_quadratic_fit(z, y, ok2.to(x.dtype))
        beta = torch.where(refit.unsqueeze(-1), beta2, beta)
        ok = torch.where(refit.unsqueeze(-1), ok2, ok)
    count_fit = ok.sum(-1)
    # How much of the values' spread the quadratic leaves unexplained.
    fitted = ok.to(x.dtype)
    resid = (_quadratic_features(z) * beta.unsqueeze(1)).sum(-1) - y
    rss = (resid**2 * fitted).sum(-1)
    yc = y - (y * fitted).sum(-1, keepdim=True) / fitted.sum(-1, keepdim=True).clamp_min(1)
    tss = (yc**2 * fitted).sum(-1).clamp_min(1e-300)
    misfit = (rss / tss).sqrt()
    grad = beta[:, 1 : 1 + d]  # in z units
    iu = torch.triu_indices(d, d)
    h = torch.zeros(n, d, d, dtype=x.dtype)
    h[:, iu[0], iu[1]] = beta[:, 1 + d :]
    h = -(h + h.transpose(1, 2))  # l = ... - z^T H z / 2
    inv_s = 1.0 / s
    lam = h * inv_s.unsqueeze(-1) * inv_s.unsqueeze(-2)
    eta = grad * inv_s + (lam @ c.unsqueeze(-1)).squeeze(-1)
    # Keep the curved directions only: Lambda = U diag(l) U^T, l in [0, max].
    lam = 0.5 * (lam + lam.transpose(1, 2))
    evals, evecs = torch.linalg.eigh(lam)
    scale = evals.abs().amax(-1, keepdim=True).clamp_min(1e-300)
    keep = evals > 1e-9 * scale
    proj = (evecs.transpose(1, 2) @ eta.unsqueeze(-1)).squeeze(-1)  # (N, D)
    mode = torch.where(keep, proj / evals.clamp_min(1e-300), torch.zeros_like(evals))
    clipped = torch.where(keep, evals.clamp(max=max_precision), torch.zeros_like(evals))
    lam = evecs @ torch.diag_embed(clipped) @ evecs.transpose(1, 2)
    eta = (evecs @ (clipped * mode).unsqueeze(-1)).squeeze(-1)
    informative = (count_fit >= n_feat) & (spread > 1e-9) & keep.any(-1) & (misfit <= max_misfit)
    zero = ~informative
    lam = lam.masked_fill(zero.view(n, 1, 1), 0.0)
    eta = eta.masked_fill(zero.view(n, 1), 0.0)
    return lam, eta, informative


# --------------------------------------------------------------------------- Gaussian smoother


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
        accel_std: see :class:`SmootherConfig`; one value, or one per angle of a
            block (or per joint, repeated over the arms of a block).
        init_std: prior standard deviation of the first angles.
        init_velocity_std: prior standard deviation of the first velocities.
        velocity_damping: see :class:`SmootherConfig` (one value or per angle).
        position_std: see :class:`SmootherConfig` (one value or per angle).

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


# --------------------------------------------------------------------------- the stored run


def history_log_likelihoods(
    history: list[StepResult], dynamics: DynamicsModel[Any] | None = None
) -> list[torch.Tensor]:
    """Each frame's log-likelihood at its particles, up to a constant, from a stored run.

    The filter's posterior log-weight of a particle is its prior log-weight plus its
    log-likelihood plus the dynamics' proposal correction, minus a normaliser; so the
    likelihood is recovered as ``posterior - prior - correction``. Degenerate frames
    (every likelihood ``-inf``) kept the prior weights and come out flat.

    Args:
        history: ``TrackResult.history``.
        dynamics: the dynamics the run used, to remove its
            :meth:`~torchballet.track.contracts.DynamicsModel.log_weight_correction`
            (``None``: taken as the prior itself).

    Returns:
        per frame a float64 tensor shaped like its ``log_weights``, :math:`(B, P, A)`
        or :math:`(B, P)`; ``-inf`` for particles with zero likelihood.
    """
    out: list[torch.Tensor] = []
    prior: torch.Tensor | None = None
    for step in history:
        post = step.log_weights.to(torch.float64)
        if prior is None:
            prior = torch.full_like(post, -math.log(post.shape[1]))
        pr = _normalize_rows(prior.to(torch.float64))
        inc = post - pr
        if dynamics is not None:
            fix = dynamics.log_weight_correction(step.state)
            if fix is not None:
                fix = fix.to(torch.float64)
                inc = inc - (fix if inc.dim() == 3 else fix.sum(-1))
        out.append(torch.nan_to_num(inc, nan=-math.inf, posinf=-math.inf))
        prior = step.next_log_weights
    return out


def _normalize_rows(lw: torch.Tensor) -> torch.Tensor:
    """Normalise over the particle dim 1 of :math:`(B, P)` or :math:`(B, P, A)`."""
    if lw.dim() == 2:
        return normalize_log_weights(lw)
    b, p, a = lw.shape
    flat = lw.permute(0, 2, 1).reshape(b * a, p)
    return normalize_log_weights(flat).reshape(b, a, p).permute(0, 2, 1)


def _to_blocks(x: torch.Tensor, per_arm: bool) -> torch.Tensor:
    """Particle angles :math:`(B, P, A, J)` -> blocks :math:`(N, P, D)`."""
    b, p, a, j = x.shape
    if per_arm:
        return x.permute(0, 2, 1, 3).reshape(b * a, p, j)
    return x.reshape(b, p, a * j)


def _weights_to_blocks(w: torch.Tensor, per_arm: bool) -> torch.Tensor:
    """Per-particle values :math:`(B, P, A)` or :math:`(B, P)` -> :math:`(N, P)`."""
    if per_arm:
        b, p, a = w.shape
        return w.permute(0, 2, 1).reshape(b * a, p)
    return w


def _gaussian_log_ratio(
    x: torch.Tensor,
    mean_s: torch.Tensor,
    cov_s: torch.Tensor,
    mean_f: torch.Tensor,
    cov_f: torch.Tensor,
) -> torch.Tensor:
    """``log N(x; m_s, P_s) - log N(x; m_f, P_f)`` up to a constant, :math:`(N, P)`.

    Differences are taken modulo whole turns (``x`` a turn away is the same pose).
    """
    ds = _wrap(x - mean_s.unsqueeze(1))
    df = _wrap(x - mean_f.unsqueeze(1))
    qs = (ds * torch.linalg.solve(cov_s, ds.transpose(1, 2)).transpose(1, 2)).sum(-1)
    qf = (df * torch.linalg.solve(cov_f, df.transpose(1, 2)).transpose(1, 2)).sum(-1)
    return -0.5 * (qs - qf)


def smooth(
    result: TrackResult,
    dynamics: DynamicsModel[Any],
    fps: float,
    config: SmootherConfig | None = None,
) -> SmoothResult:
    """Smooth a stored filter run: every frame's pose given all frames.

    Args:
        result: a :class:`~torchballet.track.result.TrackResult` from
            ``Tracker.track(..., keep_history=True)``.
        dynamics: the dynamics model instance the run used (pass one to
            ``Tracker(dynamics=...)``): gives the particles' angles, removes its
            proposal correction from the recovered likelihoods, and gives the
            smoothed primitive (and free-mode) probabilities.
        fps: frames per second of the tracked sequence (the process noise is per second).
        config: hyper-parameters; defaults when ``None``.

    Returns:
        the :class:`SmoothResult`.

    Raises:
        ConfigError: when the run has no history, ``fps`` is not positive, or
            ``dynamics`` is not a ``DynamicsModel``.

    Example:
        >>> from torchballet.likelihood.angles import AngleLikelihood
        >>> from torchballet.track import ConstantVelocityDynamics, Tracker
        >>> from torchballet.data import synthetic_ballet
        >>> from torchballet.learn.estimator import fit_clips
        >>> model = fit_clips(synthetic_ballet(n_sequences=2, fps=25.0, seed=0))
        >>> obs = 0.1 * torch.ones(30, 2, 4)
        >>> obs[10:20] = float("nan")  # a gap
        >>> dyn = ConstantVelocityDynamics()
        >>> run = Tracker(model, AngleLikelihood(0.05), 64, dynamics=dyn).track(
        ...     obs, obs[0], keep_history=True)
        >>> smoothed = smooth(run, dyn, fps=25.0)
        >>> smoothed.angles.shape, smoothed.informative[0, 10:20].any().item()
        (torch.Size([1, 30, 2, 4]), False)
    """
    cfg = config or SmootherConfig()
    if not (isinstance(fps, (int, float)) and fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"fps must be a positive finite number, got {fps!r}")
    if not isinstance(dynamics, DynamicsModel):
        raise ConfigError(
            f"dynamics must be the DynamicsModel instance the run used, got "
            f"{type(dynamics).__name__}"
        )
    history = result.history
    if not history:
        raise ConfigError(
            "smooth needs the filter's stored run: track with Tracker.track(..., keep_history=True)"
        )
    per_arm = history[0].log_weights.dim() == 3
    t_len = len(history)
    lls = history_log_likelihoods(history, dynamics)
    # Every frame at once: blocks (N, T, P, D), N = B * A per arm (or B).
    angles = torch.stack([dynamics.angles(st.state).to(torch.float64) for st in history], 1)
    b, _, p, a, j = angles.shape
    x = torch.stack([_to_blocks(angles[:, t], per_arm) for t in range(t_len)], 1)
    n, d = x.shape[0], x.shape[-1]
    ll = torch.stack([_weights_to_blocks(v, per_arm) for v in lls], 1)  # (N, T, P)
    # Frames in chunks: the fit's design matrix is (N, chunk, P, F) float64.
    chunk = max(1, _CHUNK_ROWS // (n * p))
    parts = [
        likelihood_information(
            x[:, t0 : t0 + chunk].reshape(-1, p, d),
            ll[:, t0 : t0 + chunk].reshape(-1, p),
            max_precision=cfg.min_std**-2,
        )
        for t0 in range(0, t_len, chunk)
    ]
    lam = torch.cat([q[0].reshape(n, -1, d, d) for q in parts], 1)
    eta = torch.cat([q[1].reshape(n, -1, d) for q in parts], 1)
    info = torch.cat([q[2].reshape(n, -1) for q in parts], 1)
    eta = _unwrap_information(lam, eta, info)
    # The prior of frame 0: the filter's initial particles (before any weighting).
    g = rts_smooth(
        lam,
        eta,
        x[:, 0].mean(1),
        dt=1.0 / float(fps),
        accel_std=cfg.accel_std,
        init_std=cfg.init_std,
        init_velocity_std=cfg.init_velocity_std,
        velocity_damping=cfg.velocity_damping,
        position_std=cfg.position_std,
    )
    # Two-filter re-weighting of each frame's forward particles.
    lw_f = torch.stack(
        [_weights_to_blocks(st.log_weights.to(torch.float64), per_arm) for st in history], 1
    )
    lr = _gaussian_log_ratio(
        x.reshape(n * t_len, p, d),
        g.mean.reshape(n * t_len, d),
        g.cov.reshape(n * t_len, d, d),
        g.filtered_mean.reshape(n * t_len, d),
        g.filtered_cov.reshape(n * t_len, d, d),
    ).reshape(n, t_len, p)
    lw_s = normalize_log_weights(torch.nan_to_num(lw_f + lr, nan=-math.inf).reshape(-1, p))
    lw_s = lw_s.reshape(n, t_len, p)
    log_w = torch.stack(
        [_blocks_to_arm_weights(lw_s[:, t], b, p, a, per_arm) for t in range(t_len)], 1
    )  # (B, T, P, A)
    w = log_w.exp()
    mean, cov = _blocks_to_arms(g.mean, g.cov, b, a, j, per_arm)
    # The particles' mean on the smoothed track's branch.
    rel = _wrap(angles - mean.unsqueeze(2))  # (B, T, P, A, J)
    particle_angles = mean + torch.einsum("btpa,btpaj->btaj", w, rel)
    probs_out: list[torch.Tensor] = []
    free_out: list[torch.Tensor] = []
    w32 = w.to(torch.float32)
    for t, step in enumerate(history):
        pr = dynamics.primitive_probs(step.state, w32[:, t])
        if pr is not None:
            probs_out.append(pr)
        fr = dynamics.free_probs(step.state, w32[:, t])
        if fr is not None:
            free_out.append(fr)
    informative = (
        info.reshape(b, a, t_len).transpose(1, 2)
        if per_arm
        else info.unsqueeze(-1).expand(b, t_len, a)
    )
    return SmoothResult(
        angles=mean.to(torch.float32),
        std=cov.diagonal(dim1=-2, dim2=-1).clamp_min(0).sqrt().to(torch.float32),
        covariance=cov.to(torch.float32),
        particle_angles=particle_angles.to(torch.float32),
        log_weights=log_w.to(torch.float32),
        ess=(1.0 / (w**2).sum(2)).to(torch.float32),
        informative=informative,
        primitive_probs=torch.stack(probs_out, 1) if len(probs_out) == t_len else None,
        free_probs=torch.stack(free_out, 1) if len(free_out) == t_len else None,
    )


def _blocks_to_arm_weights(lw: torch.Tensor, b: int, p: int, a: int, per_arm: bool) -> torch.Tensor:
    """Block log-weights :math:`(N, P)` -> per arm :math:`(B, P, A)`."""
    if per_arm:
        return lw.reshape(b, a, p).permute(0, 2, 1)
    return lw.unsqueeze(-1).expand(b, p, a)


def _blocks_to_arms(
    mean: torch.Tensor, cov: torch.Tensor, b: int, a: int, j: int, per_arm: bool
) -> tuple[torch.Tensor, torch.Tensor]:
    """Block means :math:`(N, T, D)` and covariances -> per arm (B, T, A, J) and (B, T, A, J, J)."""
    t_len = mean.shape[1]
    if per_arm:
        m = mean.reshape(b, a, t_len, j).transpose(1, 2)
        c = cov.reshape(b, a, t_len, j, j).transpose(1, 2)
        return m, c
    m = mean.reshape(b, t_len, a, j)
    c = cov.reshape(b, t_len, a, j, a, j)
    idx = torch.arange(a)
    c = c[:, :, idx, :, idx, :]  # (A, B, T, J, J) by advanced indexing
    return m, c.permute(1, 2, 0, 3, 4)
