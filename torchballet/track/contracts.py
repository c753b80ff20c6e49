"""The two contracts the tracker depends on: a measurement model and a dynamics model.

:class:`~torchballet.track.tracker.Tracker` calls a likelihood and a particle
dynamics only through these interfaces (in the spirit of torchfilter's
``MeasurementModel`` / ``DynamicsModel``): it never inspects signatures, probes for
attributes or checks concrete classes. A user's own likelihood or dynamics that
subclasses them (implementing the abstract methods) works with the tracker.

Shapes use the project's glossary: ``B`` videos, ``P`` particles, ``A`` arms (2),
``J`` joint angles per arm, ``K`` primitives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Generic, NamedTuple, TypeVar

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError

__all__ = [
    "MeasurementModel",
    "DynamicsModel",
    "FrameScore",
    "weighted_mean",
    "check_init_angles",
]

S = TypeVar("S")  # a particle state: a NamedTuple of (B, P, A, ...) tensors


def weighted_mean(particles: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Per-arm weighted mean of particle angles.

    Args:
        particles: :math:`(B, P, A, J)`.
        weights: normalised per-arm weights :math:`(B, P, A)` (each ``(b, :, a)`` sums to 1).

    Returns:
        :math:`(B, A, J)`.

    Example:
        >>> weighted_mean(torch.ones(1, 3, 2, 4), torch.full((1, 3, 2), 1 / 3)).shape
        torch.Size([1, 2, 4])
    """
    return torch.einsum("bpa,bpaj->baj", weights, particles)


def check_init_angles(init_angles: torch.Tensor, n_joints: int, n_particles: int) -> None:
    """Raise a typed error unless ``init_angles`` is finite :math:`(B, 2, J)` and ``P >= 1``."""
    check_shape(init_angles, ("B", 2, n_joints), "init_angles")
    check_finite(init_angles, "init_angles")
    if n_particles < 1:
        raise ConfigError(f"n_particles must be >= 1, got {n_particles}")


class MeasurementModel(ABC):
    """What the tracker needs of a likelihood.

    Required: :meth:`prepare` (per-frame work independent of the particles) and
    :meth:`log_likelihood_arms` (one log value per particle and arm). The likelihood
    is assumed to factorise over the arms, ``log p(z | x) = sum_a l_a(x_a)``, which
    lets the tracker weight and resample each arm on its own.

    Defaulted: :meth:`log_likelihood` (sum over arms), :meth:`initialize` (nothing to
    learn), :meth:`posterior_mean` (weighted mean), :meth:`keypoints` (none).

    Attributes:
        observation_ndim: dims of one observation of one video (3 for a
            ``(3, H, W)`` frame, 2 for ``(A, J)`` joint angles).
    """

    observation_ndim: int = 3

    @abstractmethod
    def prepare(self, observations: Any) -> Any:
        """Per-frame precomputation for the ``B`` videos.

        Args:
            observations: frame ``t`` of every video, e.g. :math:`(B, 3, H, W)`.

        Returns:
            whatever :meth:`log_likelihood_arms` reads.
        """

    @abstractmethod
    def log_likelihood_arms(self, angles: torch.Tensor, prepared: Any) -> torch.Tensor:
        """Per-arm log-likelihoods.

        Args:
            angles: particle angles, radians, :math:`(B, P, A, J)`.
            prepared: from :meth:`prepare`.

        Returns:
            log values :math:`(B, P, A)` (``-inf`` allowed, NaN read as ``-inf``).
        """

    def log_likelihood(self, angles: torch.Tensor, prepared: Any) -> torch.Tensor:
        """Joint log-likelihood :math:`(B, P)`: the sum over the arms."""
        return self.log_likelihood_arms(angles, prepared).sum(-1)

    def proposal_log_likelihood_arms(self, angles: torch.Tensor, prepared: Any) -> torch.Tensor:
        """A cheaper per-arm score that proposals may draw by, :math:`(B, P, A)`.

        Proposals (the image re-draws of the mixture) only need *some* function of the
        frame to draw by: the filter's importance factors keep the weights exact with
        whichever is used. The default is :meth:`log_likelihood_arms` itself.
        """
        return self.log_likelihood_arms(angles, prepared)

    def initialize(self, first_observation: Any, pose: torch.Tensor) -> None:  # noqa: B027
        """Learn what the likelihood needs from the first frame at a known pose.

        Args:
            first_observation: frame 0 of every video, e.g. :math:`(B, 3, H, W)`.
            pose: the pose in that frame, radians :math:`(B, A, J)`.
        """

    def initial_pose(self, first_observation: Any, model: Any) -> torch.Tensor:
        """Find the first pose when the user gives none (``Tracker.track(video)``).

        Args:
            first_observation: frame 0 of every video, e.g. :math:`(B, 3, H, W)`.
            model: the :class:`~torchballet.learn.model.MotionModel` (its learned poses
                are candidates).

        Returns:
            radians :math:`(B, A, J)`.

        Raises:
            ConfigError: this measurement model cannot find a pose by itself.
        """
        raise ConfigError(
            f"{type(self).__name__} cannot find the first pose by itself: pass init_angles"
        )

    def update(self, observation: Any, estimate: torch.Tensor, confidence: torch.Tensor) -> None:  # noqa: B027
        """Adapt to the images met so far, after each frame (default: nothing).

        Args:
            observation: frame ``t`` of every video, e.g. :math:`(B, 3, H, W)`.
            estimate: the frame's pose estimate, radians :math:`(B, A, J)`.
            confidence: :meth:`confidence` of that estimate, :math:`(B, A)`.
        """

    def posterior_mean(
        self, particles: torch.Tensor, weights: torch.Tensor, previous: torch.Tensor
    ) -> torch.Tensor:
        """The estimate of one frame from weighted particles.

        Args:
            particles: :math:`(B, P, A, J)`.
            weights: normalised per-arm weights :math:`(B, P, A)`.
            previous: the previous frame's estimate :math:`(B, A, J)` (lets a model
                with angle wrap-around average on the right branch).

        Returns:
            :math:`(B, A, J)`.
        """
        return weighted_mean(particles, weights)

    def confidence(self, particles: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """How sure the posterior is of each arm, in ``[0, 1]``, :math:`(B, A)`.

        The default reads the weighted spread ``s`` of the particles' joint angles
        (radians, root mean square over joints) as ``exp(-(s / 0.15)^2)``; a model
        with a camera can measure the spread in the image instead.

        Args:
            particles: :math:`(B, P, A, J)`.
            weights: normalised per-arm weights :math:`(B, P, A)`.
        """
        mean = weighted_mean(particles, weights)
        d2 = ((particles - mean.unsqueeze(1)) ** 2).mean(-1)  # (B, P, A)
        spread = (weights * d2).sum(1).clamp_min(0).sqrt()
        return torch.exp(-((spread / 0.15) ** 2))

    def keypoints(self, angles: torch.Tensor) -> torch.Tensor | None:
        """Shoulder, elbow and wrist pixels of poses, or ``None`` without a camera.

        Args:
            angles: :math:`(B, T, A, J)`.

        Returns:
            :math:`(B, T, A, 3, 2)` pixels ``(x, y)``, or ``None``.
        """
        return None


class FrameScore(NamedTuple):
    """This frame's likelihood, as the tracker hands it to :meth:`DynamicsModel.refine`.

    Attributes:
        arms: ``angles (B, N, A, J) -> (B, N, A)`` per-arm log-likelihoods (any ``N``).
        grad: ``angles (B, N, A, J) -> (B, N, A, J)``, the gradient of ``arms(...).sum()``.
        proposal: ``angles (B, N, A, J) -> (B, N, A)``, a cheaper score to draw
            proposals by (:meth:`MeasurementModel.proposal_log_likelihood_arms`);
            ``None``: ``arms``.
    """

    arms: Callable[[torch.Tensor], torch.Tensor]
    grad: Callable[[torch.Tensor], torch.Tensor]
    proposal: Callable[[torch.Tensor], torch.Tensor] | None = None


class DynamicsModel(ABC, Generic[S]):
    """What the tracker needs of a particle dynamics.

    Required: :meth:`initialize`, :meth:`predict`, :meth:`angles`. Defaulted:
    :meth:`primitive_probs` and :meth:`free_probs` (``None``: no discrete state) and
    :meth:`log_weight_correction` (``None``: the proposal is the prior).

    A state is a NamedTuple of tensors with leading dims :math:`(B, P, A)` (``None``
    fields allowed); the filter resamples each arm by gathering along dim 1.

    Attributes:
        n_primitives: ``K``, the size of the discrete state (0 when there is none).
        resamples_in_refine: True when :meth:`refine` resamples the particles (an
            annealed search): it then needs equal incoming weights, so the tracker
            resamples after every frame whatever its ``ess_threshold``.
    """

    n_primitives: int = 0
    resamples_in_refine: bool = False

    @abstractmethod
    def initialize(
        self, init_angles: torch.Tensor, n_particles: int, generator: torch.Generator | None
    ) -> S:
        """Particles around the first pose.

        Args:
            init_angles: radians :math:`(B, A, J)`.
            n_particles: ``P``.
            generator: the source of randomness.

        Returns:
            the state, tensors :math:`(B, P, A, ...)`.
        """

    @abstractmethod
    def predict(self, state: S, generator: torch.Generator | None) -> S:
        """Move every particle by one frame."""

    @abstractmethod
    def angles(self, state: S) -> torch.Tensor:
        """Joint angles :math:`(B, P, A, J)` of the particles."""

    def refine(
        self, state: S, previous: S, frame: FrameScore, generator: torch.Generator | None
    ) -> S:
        """Move predicted particles using this frame's likelihood (default: no move).

        Proposals from the image (draws among poses the frame supports) or from the
        gradient. A dynamics that refines must record the importance factor of its
        proposal so that :meth:`log_weight_correction` returns it (the filter stays a
        valid sampler).

        Args:
            state: the prediction from ``previous``.
            previous: the particles before :meth:`predict`.
            frame: this frame's per-arm log-likelihood and its gradient.
            generator: the source of randomness.

        Returns:
            the refined state.
        """
        return state

    def primitive_probs(self, state: S, weights: torch.Tensor) -> torch.Tensor | None:
        """Posterior probability of each primitive per arm, or ``None``.

        Args:
            state: the weighted particles.
            weights: normalised per-arm weights :math:`(B, P, A)`.

        Returns:
            :math:`(B, A, K)` or ``None``.
        """
        return None

    def free_probs(self, state: S, weights: torch.Tensor) -> torch.Tensor | None:
        """Posterior probability of the generic ("free") mode per arm, or ``None``.

        Args:
            state: the weighted particles.
            weights: normalised per-arm weights :math:`(B, P, A)`.

        Returns:
            :math:`(B, A)` or ``None``.
        """
        return None

    def log_weight_correction(self, state: S) -> torch.Tensor | None:
        """Log importance factor ``log p(x) - log q(x)`` of the last prediction.

        Args:
            state: particles from :meth:`predict`.

        Returns:
            :math:`(B, P, A)` log factors added to the per-arm log-likelihoods, or
            ``None`` when the particles were drawn from the prior itself.
        """
        return None
