"""Joint-angle observations with missing frames: a Gaussian measurement model.

With :class:`AngleLikelihood` the video tracker filters noisy, gappy motion capture:
the observations are joint angles ``(B, T, A, J)`` instead of frames, NaN marking a
missing joint or frame. A missing term contributes 0 to the log-likelihood, so a fully
missing frame gives a flat likelihood (the filter then runs on its dynamics alone).

Angles are rotations, so a residual is taken modulo ``2 pi`` (:func:`wrap_angle`):
CMU tracks are continuous and leave ``(-pi, pi]`` (values of ``-8`` rad occur), and a
particle one turn away from the observation is the same pose. The shoulder's
``XYZ`` Euler triple has a second exact representation of every rotation,
``(x + pi, pi - y, z + pi)`` (:func:`euler_alias`); a humerus track that passes
through gimbal lock (``|ry| = pi / 2``) continues on that other branch, where a
model learned from other trials has few particles. ``euler_alias=True`` scores a
particle against the nearer of the two representations of the observation.
(:func:`wrap_angle` and :func:`euler_alias` live in :mod:`torchballet.body.angles`
and are re-exported here.)
"""

from __future__ import annotations

import math

import torch

from torchballet._checks import as_float_tensor, check_shape
from torchballet.body.angles import euler_alias, wrap_angle
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.track.contracts import MeasurementModel

__all__ = [
    "AngleLikelihood",
    "angle_log_likelihood",
    "angle_residual",
    "aligned_mean",
    "euler_alias",
    "wrap_angle",
]


def _residual(
    angles: torch.Tensor,
    reference: torch.Tensor,
    seen: torch.Tensor,
    std: torch.Tensor,
    wrap: bool,
    alias: bool,
) -> torch.Tensor:
    """``angles - reference`` (wrapped, nearer branch per arm); ``reference`` has no NaN."""
    r = angles - reference
    if not (wrap or alias):
        return r
    r = wrap_angle(r)
    if not alias:
        return r
    r2 = wrap_angle(angles - euler_alias(reference))
    zero = torch.zeros_like(r)
    d1 = torch.where(seen, (r / std) ** 2, zero).sum(-1, keepdim=True)
    d2 = torch.where(seen, (r2 / std) ** 2, zero).sum(-1, keepdim=True)
    return torch.where(d2 < d1, r2, r)


def angle_residual(
    angles: torch.Tensor,
    reference: torch.Tensor,
    wrap: bool = True,
    euler_alias: bool = False,
) -> torch.Tensor:
    """Per-joint angle differences that respect the periodicity of rotations.

    Args:
        angles: radians :math:`(..., A, J=4)`.
        reference: radians broadcastable against ``angles``, :math:`(..., A, J)`;
            NaN entries (missing) give NaN residuals and do not decide the branch.
        wrap: take the differences modulo ``2 pi`` into ``(-pi, pi]``.
        euler_alias: per arm, measure against the nearer (in summed squares over the
            non-missing joints) of the two Euler representations of ``reference``
            (:func:`euler_alias`); implies ``wrap``.

    Returns:
        ``angles - reference`` with shape of the broadcast, radians.

    Example:
        >>> angle_residual(torch.zeros(2, 4), torch.full((2, 4), 2 * math.pi)).abs().max() < 1e-6
        tensor(True)
    """
    check_shape(angles, ("...", 4), "angles")
    check_shape(reference, ("...", 4), "reference")
    ref = reference.to(angles.dtype)
    seen = ~torch.isnan(ref)
    seen, ref = torch.broadcast_tensors(seen, ref)
    filled = torch.where(seen, ref, torch.zeros_like(ref))
    one = torch.ones((), dtype=angles.dtype)
    r = _residual(angles, filled, seen, one, wrap, euler_alias)
    return torch.where(seen, r, torch.full_like(r, math.nan))


def angle_log_likelihood(
    angles: torch.Tensor,
    observation: torch.Tensor,
    std: torch.Tensor,
    per_arm: bool = False,
    wrap: bool = True,
    euler_alias: bool = False,
) -> torch.Tensor:
    """Gaussian log-likelihood of particle angles given observed angles, NaN = missing.

    Args:
        angles: particle angles, radians, :math:`(B, P, A, J)`.
        observation: observed angles :math:`(B, A, J)`; NaN entries are missing.
        std: observation noise, radians, broadcastable to :math:`(A, J)`.
        per_arm: return one value per arm, :math:`(B, P, A)`.
        wrap: Gaussian on the residual modulo ``2 pi`` (see :func:`angle_residual`).
        euler_alias: per arm, score against the nearer Euler representation of the
            observed shoulder rotation (see :func:`angle_residual`).

    Returns:
        log-likelihoods :math:`(B, P)` (or :math:`(B, P, A)`); 0 where all is missing.

    Example:
        >>> angle_log_likelihood(torch.zeros(2, 5, 2, 4), torch.zeros(2, 2, 4),
        ...                      torch.tensor(0.1)).shape
        torch.Size([2, 5])
    """
    obs = observation.to(angles.dtype).unsqueeze(1)  # (B, 1, A, J)
    seen = ~torch.isnan(obs)
    std = std.to(angles.dtype)
    filled = torch.where(seen, obs, torch.zeros_like(obs))
    z = _residual(angles, filled, seen, std, wrap, euler_alias) / std
    term = -0.5 * z * z - torch.log(std * math.sqrt(2 * math.pi))
    out = torch.where(seen, term, torch.zeros_like(term)).sum(dim=-1)
    return out if per_arm else out.sum(dim=-1)


def aligned_mean(
    angles: torch.Tensor,
    weights: torch.Tensor,
    reference: torch.Tensor,
    wrap: bool = True,
    euler_alias: bool = False,
) -> torch.Tensor:
    """Weighted mean of particle angles on the branch of a reference pose.

    With a wrapped (or Euler-alias) likelihood, particles a turn apart (or on the two
    Euler branches) get the same weight, and their plain weighted mean is a pose none
    of them shows. Here every particle is first moved to its representation nearest
    ``reference`` (:func:`angle_residual`), so the mean is taken on one branch:
    ``reference + sum_p w_p residual(angles_p, reference)``.

    Args:
        angles: particle angles, radians, :math:`(B, P, A, J)`.
        weights: normalised weights :math:`(B, P, A)` (per arm) or :math:`(B, P)`.
        reference: the pose whose branch the mean takes, :math:`(B, A, J)`, finite
            (the previous frame's estimate keeps the output track continuous).
        wrap: as in :func:`angle_residual`; ``False`` (with ``euler_alias=False``) is
            the plain weighted mean.
        euler_alias: as in :func:`angle_residual`.

    Returns:
        the mean angles :math:`(B, A, J)`.

    Example:
        >>> a = torch.tensor([0.1, -2 * math.pi - 0.1]).view(1, 2, 1, 1).expand(1, 2, 2, 4)
        >>> m = aligned_mean(a, torch.full((1, 2), 0.5), torch.zeros(1, 2, 4))
        >>> bool(m.abs().max() < 1e-6)
        True
    """
    check_shape(angles, ("B", "P", "A", 4), "angles")
    if tuple(weights.shape) not in (tuple(angles.shape[:3]), tuple(angles.shape[:2])):
        raise ShapeError(
            f"weights must have shape (B, P, A) = {tuple(angles.shape[:3])} or (B, P), "
            f"got {tuple(weights.shape)}"
        )
    w = weights.to(angles.dtype)
    if w.dim() == 2:
        w = w.unsqueeze(-1).expand(*angles.shape[:3])
    if not (wrap or euler_alias):
        return torch.einsum("bpa,bpaj->baj", w, angles)
    ref = reference.to(angles.dtype)
    check_shape(ref, (angles.shape[0], angles.shape[2], 4), "reference")
    seen = torch.ones_like(angles, dtype=torch.bool)
    one = torch.ones((), dtype=angles.dtype)
    r = _residual(angles, ref.unsqueeze(1), seen, one, wrap, euler_alias)
    return ref + torch.einsum("bpa,bpaj->baj", w, r)


class AngleLikelihood(MeasurementModel):
    """Measurement model of noisy joint-angle observations (missing entries as NaN).

    Args:
        std: observation noise in radians: a float, or a tensor broadcastable to
            :math:`(A, J)` (per joint).
        wrap: Gaussian on residuals modulo ``2 pi`` (a particle a full turn from the
            observation is the same pose). ``False`` is the plain difference.
        euler_alias: score each arm against the nearer of the two Euler
            representations of the observed shoulder rotation, so particles on either
            branch of a track that went through gimbal lock are weighted by the pose
            they show. Needs ``wrap``. The posterior mean then averages the particles'
            own angles, so compare estimates with :func:`angle_residual` (same flags).

    Attributes:
        observation_ndim: dims of one time step's observation of one video, ``(A, J)``;
            the tracker reads ``(T, A, J)`` as one sequence and ``(B, T, A, J)`` as a batch.

    Example:
        >>> lik = AngleLikelihood(0.1)
        >>> obs = lik.prepare(torch.zeros(3, 2, 4))
        >>> lik.log_likelihood(torch.zeros(3, 16, 2, 4), obs).shape
        torch.Size([3, 16])
    """

    observation_ndim = 2

    def __init__(
        self, std: float | torch.Tensor = 0.1, wrap: bool = True, euler_alias: bool = False
    ) -> None:
        s = as_float_tensor(std, "std")
        if not bool(torch.isfinite(s).all()) or not bool((s > 0).all()):
            raise ConfigError(f"AngleLikelihood std must be positive and finite, got {std}")
        try:
            torch.broadcast_shapes(s.shape, (2, 4))
        except RuntimeError:
            raise ShapeError(
                f"AngleLikelihood std must broadcast to (A=2, J=4), got {tuple(s.shape)}"
            ) from None
        if euler_alias and not wrap:
            raise ConfigError(
                "AngleLikelihood(euler_alias=True) needs wrap=True: the two Euler "
                "representations differ by pi in x and z, equal only modulo 2 pi"
            )
        self.std = s
        self.wrap = bool(wrap)
        self.euler_alias = bool(euler_alias)

    def __repr__(self) -> str:
        if self.std.numel() == 1:
            std = f"{float(self.std):g}"
        else:  # per joint: the shape and the range, never the whole tensor
            lo, hi = float(self.std.min()), float(self.std.max())
            std = f"<{tuple(self.std.shape)} in [{lo:g}, {hi:g}]>"
        return f"AngleLikelihood(std={std}, wrap={self.wrap}, euler_alias={self.euler_alias})"

    def prepare(self, observations: torch.Tensor) -> torch.Tensor:
        """Check one time step's observations of the ``B`` sequences.

        Args:
            observations: observed angles :math:`(B, A, J)`, NaN = missing.

        Returns:
            the observations as a float tensor :math:`(B, A, J)`.
        """
        obs = as_float_tensor(observations, "observations")
        check_shape(obs, ("B", 2, 4), "observations")
        if bool(torch.isinf(obs).any()):
            raise ValueRangeError(
                "observations must be finite or NaN (missing); got an infinite value"
            )
        return obs

    def log_likelihood(self, angles: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """Log-likelihood of particle angles.

        Args:
            angles: particle angles :math:`(B, P, A, J)`.
            observation: from :meth:`prepare`, :math:`(B, A, J)`.

        Returns:
            log values :math:`(B, P)`.
        """
        self._check(angles, observation)
        return angle_log_likelihood(
            angles, observation, self.std, wrap=self.wrap, euler_alias=self.euler_alias
        )

    def log_likelihood_arms(self, angles: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """Per-arm log-likelihood (the arms' terms are independent).

        Args:
            angles: particle angles :math:`(B, P, A, J)`.
            observation: from :meth:`prepare`, :math:`(B, A, J)`.

        Returns:
            log values :math:`(B, P, A)`; they sum to :meth:`log_likelihood`.
        """
        self._check(angles, observation)
        return angle_log_likelihood(
            angles,
            observation,
            self.std,
            per_arm=True,
            wrap=self.wrap,
            euler_alias=self.euler_alias,
        )

    def posterior_mean(
        self, angles: torch.Tensor, weights: torch.Tensor, previous: torch.Tensor
    ) -> torch.Tensor:
        """The tracker's estimate: weighted mean on the branch of the previous estimate.

        Args:
            angles: particle angles :math:`(B, P, A, J)`.
            weights: normalised weights :math:`(B, P, A)` or :math:`(B, P)`.
            previous: the previous frame's estimate (the initial pose at frame 0),
                :math:`(B, A, J)`.

        Returns:
            :func:`aligned_mean` with this likelihood's flags, :math:`(B, A, J)`.
        """
        return aligned_mean(angles, weights, previous, self.wrap, self.euler_alias)

    @staticmethod
    def _check(angles: torch.Tensor, observation: torch.Tensor) -> None:
        check_shape(angles, ("B", "P", 2, 4), "angles")
        if observation.shape[0] != angles.shape[0]:
            raise ShapeError(
                f"observation has {observation.shape[0]} sequences but angles has {angles.shape[0]}"
            )
