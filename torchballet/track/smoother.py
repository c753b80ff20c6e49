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

The pseudo-observations are made in :mod:`torchballet.track.pseudo_observations`, the
Gaussian pass is :mod:`torchballet.track.rts`; this module holds the configuration,
the two-filter re-weighting of the particles and :class:`SmoothResult` (and
re-exports the public names of the other two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from torchballet.body.angles import wrap_angle
from torchballet.errors import ConfigError
from torchballet.track.contracts import DynamicsModel
from torchballet.track.pseudo_observations import (
    history_log_likelihoods,
    likelihood_information,
    unwrap_information,
)
from torchballet.track.resampling import ess_of_normalized, normalize_log_weights
from torchballet.track.result import TrackResult
from torchballet.track.rts import GaussianTrack, rts_smooth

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
    ds = wrap_angle(x - mean_s.unsqueeze(1))
    df = wrap_angle(x - mean_f.unsqueeze(1))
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
    eta = unwrap_information(lam, eta, info)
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
    rel = wrap_angle(angles - mean.unsqueeze(2))  # (B, T, P, A, J)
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
        ess=ess_of_normalized(log_w.movedim(2, -1)).to(torch.float32),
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
