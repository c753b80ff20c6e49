"""Noise and gaps for the offline smoothing study: the corruptions of clean mocap.

A :class:`Condition` names one corruption (Gaussian noise on every angle, a share of
the frames removed in gaps of a few frames up to a second); :data:`CONDITIONS` are the
study's, the issue's setting first. :func:`corrupt` applies one with an explicit
generator, seeded per trial, condition and repeat by :func:`hash_seed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torchballet.errors import ConfigError

__all__ = ["Condition", "CONDITIONS", "gap_mask", "corrupt", "hash_seed"]


@dataclass(frozen=True)
class Condition:
    """One corruption of the clean mocap.

    Attributes:
        name: for tables, e.g. ``"6deg_gaps5-15"``.
        noise_deg: standard deviation of the Gaussian noise on every angle, degrees.
        gap_min: shortest gap, frames.
        gap_max: longest gap, frames.
        missing: share of the frames removed (gaps are added until it is reached).
    """

    name: str
    noise_deg: float
    gap_min: int
    gap_max: int
    missing: float = 0.3

    def __post_init__(self) -> None:
        if not (self.noise_deg > 0 and math.isfinite(self.noise_deg)):
            raise ConfigError(f"Condition {self.name}: noise_deg must be > 0")
        if not 1 <= self.gap_min <= self.gap_max:
            raise ConfigError(f"Condition {self.name}: need 1 <= gap_min <= gap_max")
        if not 0.0 < self.missing < 0.9:
            raise ConfigError(f"Condition {self.name}: missing must be in (0, 0.9)")


#: The issue's setting (6 degrees, 30% in gaps of 5-15 frames at 25 fps) first, then
#: other noise levels and gap lengths (up to 25 frames: one second).
CONDITIONS = (
    Condition("6deg_gaps5-15", 6.0, 5, 15),
    Condition("2deg_gaps5-15", 2.0, 5, 15),
    Condition("10deg_gaps5-15", 10.0, 5, 15),
    Condition("6deg_gaps2-4", 6.0, 2, 4),
    Condition("6deg_gaps15-25", 6.0, 15, 25),
)


def gap_mask(
    n_frames: int, gap_min: int, gap_max: int, share: float, generator: torch.Generator
) -> torch.Tensor:
    """Missing frames in gaps of ``gap_min..gap_max`` frames until ``share`` is reached.

    The first and the last frame are always kept (every method starts from a seen
    frame and no gap is open-ended); gaps may touch and merge into longer ones.

    Args:
        n_frames: ``T``.
        gap_min: shortest gap.
        gap_max: longest gap.
        share: target share of missing frames.
        generator: the source of randomness.

    Returns:
        bool :math:`(T,)`, True where missing.

    Example:
        >>> m = gap_mask(100, 5, 10, 0.3, torch.Generator().manual_seed(0))
        >>> bool(m[0] or m[-1]), 0.3 <= float(m.float().mean()) < 0.45
        (False, True)
    """
    if n_frames < gap_max + 2:
        raise ConfigError(f"{n_frames} frames are too few for gaps of up to {gap_max}")
    miss = torch.zeros(n_frames, dtype=torch.bool)
    while float(miss.float().mean()) < share:
        length = int(torch.randint(gap_min, gap_max + 1, (1,), generator=generator))
        start = int(torch.randint(1, n_frames - length, (1,), generator=generator))
        miss[start : start + length] = True
    return miss


def corrupt(
    truth: torch.Tensor, condition: Condition, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Noisy observations with missing frames (NaN).

    Args:
        truth: clean angles :math:`(T, A, J)`, radians.
        condition: the noise and gaps.
        generator: the source of randomness.

    Returns:
        ``(observations (T, A, J) with NaN rows, missing (T,) bool)``.
    """
    miss = gap_mask(
        truth.shape[0], condition.gap_min, condition.gap_max, condition.missing, generator
    )
    noise = math.radians(condition.noise_deg) * torch.randn(truth.shape, generator=generator)
    obs = truth + noise
    obs[miss] = math.nan
    return obs, miss


def hash_seed(trial: str, condition: int, repeat: int) -> int:
    """A seed per trial, condition index and repeat, stable across runs and platforms."""
    digits = int("".join(ch for ch in trial if ch.isdigit()) or "0")
    return (digits * 1000 + condition) * 1000 + repeat
