"""MotionModel: the learned primitives, their dynamics and transitions, as tensors.

This is the contract between :mod:`torchballet.learn` (which builds it) and
:mod:`torchballet.track` (which only reads its tensors).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import torch

__all__ = ["Primitive", "MotionModel"]


@dataclass
class Primitive:
    """One motion primitive (a word of the vocabulary, or a static pose).

    Attributes:
        name: the word (symbol string) or ``"static:<symbol>"``.
        kind: ``"static"`` (a held pose) or ``"dynamic"`` (a move).
        mean: length-normalised mean trajectory, shape :math:`(L, J)`.
        A: dynamics matrix, shape :math:`(J, J)`; ``theta_n = A theta_{n-1} + D + B w``
            for one step of the length-normalised trajectory.
        D: dynamics offset, shape :math:`(J,)`.
        B: noise factor (Cholesky of the residual covariance), shape :math:`(J, J)`.
        duration_mean: mean duration of an instance in frames.
        duration_std: standard deviation of the duration in frames.
        speed_std: standard deviation of the speed factor ``L / duration`` across
            instances (relative to 1).
    """

    name: str
    kind: Literal["static", "dynamic"]
    mean: torch.Tensor
    A: torch.Tensor
    D: torch.Tensor
    B: torch.Tensor
    duration_mean: float
    duration_std: float
    speed_std: float = 0.1


@dataclass
class MotionModel:
    """The learned motion model.

    Attributes:
        primitives: the ``K`` primitives.
        transitions: row-stochastic matrix of shape :math:`(K, K)`;
            ``transitions[i, j]`` is the probability that ``j`` follows ``i``.
        initial: probability of each primitive starting a sequence, shape :math:`(K,)`.
        fps: frame rate of the training data.
        segments: per training sequence a list of ``(start, end, k)`` (end exclusive).
        symbol_centers: pose-symbol centres from quantisation, shape :math:`(C, J)`.
        vocabulary: the MDL words (symbol strings).
    """

    primitives: list[Primitive]
    transitions: torch.Tensor
    initial: torch.Tensor
    fps: float
    segments: list[list[tuple[int, int, int]]] = field(default_factory=list)
    symbol_centers: torch.Tensor | None = None
    vocabulary: list[str] = field(default_factory=list)

    @property
    def n_primitives(self) -> int:
        """Number of primitives ``K``."""
        return len(self.primitives)

    @property
    def n_joints(self) -> int:
        """Joint angles per arm ``J``."""
        return int(self.primitives[0].mean.shape[-1])

    def stacked(self, dtype: torch.dtype = torch.float32) -> dict[str, torch.Tensor]:
        """All primitives stacked for vectorised use by the tracker.

        Returns:
            ``means`` :math:`(K, L_{max}, J)` padded by repeating the last row,
            ``lengths`` :math:`(K,)` long, ``A`` :math:`(K, J, J)`, ``D`` :math:`(K, J)`,
            ``B`` :math:`(K, J, J)`, ``is_static`` :math:`(K,)` bool,
            ``duration_mean`` / ``duration_std`` / ``speed_std`` :math:`(K,)`,
            ``transitions`` :math:`(K, K)`, ``initial`` :math:`(K,)`.
        """
        lmax = max(int(p.mean.shape[0]) for p in self.primitives)
        means = []
        for p in self.primitives:
            m = p.mean.to(dtype)
            pad = m[-1:].expand(lmax - m.shape[0], -1)
            means.append(torch.cat([m, pad], dim=0))
        return {
            "means": torch.stack(means),
            "lengths": torch.tensor([int(p.mean.shape[0]) for p in self.primitives]),
            "A": torch.stack([p.A.to(dtype) for p in self.primitives]),
            "D": torch.stack([p.D.to(dtype) for p in self.primitives]),
            "B": torch.stack([p.B.to(dtype) for p in self.primitives]),
            "is_static": torch.tensor([p.kind == "static" for p in self.primitives]),
            "duration_mean": torch.tensor([p.duration_mean for p in self.primitives], dtype=dtype),
            "duration_std": torch.tensor([p.duration_std for p in self.primitives], dtype=dtype),
            "speed_std": torch.tensor([p.speed_std for p in self.primitives], dtype=dtype),
            "transitions": self.transitions.to(dtype),
            "initial": self.initial.to(dtype),
        }
