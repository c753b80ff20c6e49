"""Containers for motion clips."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError

__all__ = ["MotionClip", "LabeledClip", "Segment"]

#: A ground-truth or predicted segment: ``(start, end, label)``, frames
#: ``start <= t < end`` (end exclusive).
Segment = tuple[int, int, str]


def _check_fps(fps: object, what: str) -> float:
    """A positive finite frame rate as float, else a :class:`ConfigError`."""
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real):
        raise ConfigError(f"{what} must be a number, got {type(fps).__name__}")
    value = float(fps)
    if not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"{what} must be positive and finite, got {fps}")
    return value


@dataclass
class MotionClip:
    """Joint angles of both arms over time.

    Attributes:
        angles: float32 radians with shape :math:`(T, A=2, J=4)` (see
            :mod:`torchballet.body.kinematics` for the convention).
        fps: frames per second.
        name: a name for messages and plots.
        skeleton: optional full-skeleton data (for ASF/AMC clips: the parsed
            skeleton and per-frame raw degrees of every joint), used for checks.
    """

    angles: torch.Tensor
    fps: float
    name: str = "clip"
    skeleton: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        check_shape(self.angles, ("T", 2, 4), f"{self.name}.angles")
        self.fps = _check_fps(self.fps, f"{self.name}: fps")

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.angles.shape[0])

    def resample(self, fps: float) -> MotionClip:
        """Linearly resample to ``fps`` frames per second (full skeleton dropped).

        Frame ``i`` of the result is at time ``i / fps``; the last frame is at or
        before the original clip's last time.
        """
        fps = _check_fps(fps, "fps")
        check_finite(self.angles, f"{self.name}.angles", frame_dim=0)
        t_old = self.n_frames
        duration = (t_old - 1) / self.fps
        t_new = int(duration * fps + 1e-9) + 1
        src = torch.arange(t_new, dtype=torch.float64) * (self.fps / fps)
        src = src.clamp(max=t_old - 1)
        i0 = src.floor().long().clamp(max=t_old - 1)
        i1 = (i0 + 1).clamp(max=t_old - 1)
        w = (src - i0.double()).to(self.angles.dtype).view(-1, 1, 1)
        angles = self.angles[i0] * (1 - w) + self.angles[i1] * w
        return MotionClip(angles=angles, fps=float(fps), name=self.name)


@dataclass
class LabeledClip(MotionClip):
    """A motion clip with ground-truth segments per arm.

    Attributes:
        segments: per arm (index 0 right, 1 left) a list of ``(start, end, label)``
            covering every frame in order; ``end`` exclusive. Labels name holds
            (``"hold:2nd"``) and moves (``"move:1st->3rd"``).
    """

    segments: list[list[Segment]] = field(default_factory=lambda: [[], []])

    def labels(self, arm: int) -> list[str]:
        """Per-frame ground-truth label of ``arm``, a list of length ``T``."""
        out = [""] * self.n_frames
        for s, e, lab in self.segments[arm]:
            for t in range(s, e):
                out[t] = lab
        return out
