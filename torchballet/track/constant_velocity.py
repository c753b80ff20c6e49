"""Constant-velocity particle dynamics: the generic baseline of section 4.1.

``theta += v + e``, ``v += u`` with Gaussian ``e`` and ``u``, vectorised over ``B``
videos, ``P`` particles and ``A`` arms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import torch

from torchballet.errors import ConfigError
from torchballet.track import generators as G
from torchballet.track.contracts import DynamicsModel, check_init_angles
from torchballet.track.generators import Generators

__all__ = ["ConstantVelocityConfig", "ConstantVelocityState", "ConstantVelocityDynamics"]


@dataclass(frozen=True)
class ConstantVelocityConfig:
    """Hyper-parameters of :class:`ConstantVelocityDynamics`.

    Attributes:
        position_std: radians of noise on the angles per frame.
        velocity_std: radians per frame of noise on the velocity per frame.
        damping: factor in ``[0, 1]`` on the velocity each frame (1 = constant velocity).
        init_std: radians of jitter around the initial angles.
    """

    position_std: float = 0.03
    velocity_std: float = 0.01
    damping: float = 1.0
    init_std: float = 0.02

    def __post_init__(self) -> None:
        for name in ("position_std", "velocity_std", "init_std"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"ConstantVelocityConfig.{name} must be >= 0, got {v}")
        if not 0.0 <= self.damping <= 1.0:
            raise ConfigError(
                f"ConstantVelocityConfig.damping must be in [0, 1], got {self.damping}"
            )


class ConstantVelocityState(NamedTuple):
    """Particles of the constant-velocity baseline.

    Attributes:
        angles: joint angles, radians, :math:`(B, P, A, J)`.
        velocity: radians per frame, :math:`(B, P, A, J)`.
    """

    angles: torch.Tensor
    velocity: torch.Tensor


class ConstantVelocityDynamics(DynamicsModel[ConstantVelocityState]):
    """Constant-velocity baseline (section 4.1): ``theta += v + e``, ``v += u``.

    Args:
        config: hyper-parameters; defaults when ``None``.
        n_joints: ``J``.
        dtype: floating type of the particle tensors.
    """

    n_primitives = 0

    def __init__(
        self,
        config: ConstantVelocityConfig | None = None,
        n_joints: int = 4,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        self.config = config or ConstantVelocityConfig()
        self.n_joints = n_joints
        self.dtype = dtype

    def initialize(
        self, init_angles: torch.Tensor, n_particles: int, generator: Generators = None
    ) -> ConstantVelocityState:
        """Particles around the initial angles, at rest.

        Args:
            init_angles: radians with shape :math:`(B, A, J)`.
            n_particles: ``P``.
            generator: source of randomness: one generator, or one per video.
        """
        check_init_angles(init_angles, self.n_joints, n_particles)
        init = init_angles.to(self.dtype)
        b, a, j = init.shape
        noise = G.randn((b, n_particles, a, j), generator, self.dtype)
        angles = init.unsqueeze(1) + self.config.init_std * noise
        return ConstantVelocityState(angles, torch.zeros_like(angles))

    def predict(
        self, state: ConstantVelocityState, generator: Generators = None
    ) -> ConstantVelocityState:
        """Advance every particle by one frame."""
        c = self.config
        th, v = state
        u = G.randn(v.shape, generator, v.dtype)
        e = G.randn(th.shape, generator, th.dtype)
        v = c.damping * v + c.velocity_std * u
        return ConstantVelocityState(th + v + c.position_std * e, v)

    def angles(self, state: ConstantVelocityState) -> torch.Tensor:
        """Joint angles :math:`(B, P, A, J)` of the particles."""
        return state.angles
