"""Joint-angle observations with missing frames: a Gaussian measurement model.

With :class:`AngleLikelihood` the video tracker filters noisy, gappy motion capture:
the observations are joint angles ``(B, T, A, J)`` instead of frames, NaN marking a
missing joint or frame. A missing term contributes 0 to the log-likelihood, so a fully
missing frame gives a flat likelihood (the filter then runs on its dynamics alone).
"""

from __future__ import annotations

import math

import torch

from torchballet._checks import as_float_tensor, check_shape
from torchballet.errors import ConfigError, ShapeError, ValueRangeError

__all__ = ["AngleLikelihood", "angle_log_likelihood"]


def angle_log_likelihood(
    angles: torch.Tensor, observation: torch.Tensor, std: torch.Tensor, per_arm: bool = False
) -> torch.Tensor:
    """Gaussian log-likelihood of particle angles given observed angles, NaN = missing.

    Args:
        angles: particle angles, radians, :math:`(B, P, A, J)`.
        observation: observed angles :math:`(B, A, J)`; NaN entries are missing.
        std: observation noise, radians, broadcastable to :math:`(A, J)`.
        per_arm: return one value per arm, :math:`(B, P, A)`.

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
    z = (angles - torch.where(seen, obs, torch.zeros_like(obs))) / std
    term = -0.5 * z * z - torch.log(std * math.sqrt(2 * math.pi))
    out = torch.where(seen, term, torch.zeros_like(term)).sum(dim=-1)
    return out if per_arm else out.sum(dim=-1)


class AngleLikelihood:
    """Measurement model of noisy joint-angle observations (missing entries as NaN).

    Args:
        std: observation noise in radians: a float, or a tensor broadcastable to
            :math:`(A, J)` (per joint).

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

    def __init__(self, std: float | torch.Tensor = 0.1) -> None:
        s = as_float_tensor(std, "std")
        if not bool(torch.isfinite(s).all()) or not bool((s > 0).all()):
            raise ConfigError(f"AngleLikelihood std must be positive and finite, got {std}")
        try:
            torch.broadcast_shapes(s.shape, (2, 4))
        except RuntimeError:
            raise ShapeError(
                f"AngleLikelihood std must broadcast to (A=2, J=4), got {tuple(s.shape)}"
            ) from None
        self.std = s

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
        check_shape(angles, ("B", "P", 2, 4), "angles")
        if observation.shape[0] != angles.shape[0]:
            raise ShapeError(
                f"observation has {observation.shape[0]} sequences but angles has {angles.shape[0]}"
            )
        return angle_log_likelihood(angles, observation, self.std)

    def log_likelihood_arms(self, angles: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """Per-arm log-likelihood (the arms' terms are independent).

        Args:
            angles: particle angles :math:`(B, P, A, J)`.
            observation: from :meth:`prepare`, :math:`(B, A, J)`.

        Returns:
            log values :math:`(B, P, A)`; they sum to :meth:`log_likelihood`.
        """
        self.log_likelihood(angles[:, :1], observation)  # checks only
        return angle_log_likelihood(angles, observation, self.std, per_arm=True)
