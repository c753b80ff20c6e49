"""MotionModel: the learned primitives, their dynamics and transitions, as tensors.

This is the contract between :mod:`torchballet.learn` (which builds it) and
:mod:`torchballet.track` (which reads only :meth:`MotionModel.primitive_table`).
A model is frozen and validated when it is made: every tensor has its shape and
is finite, transition rows and the initial distribution sum to one, kinds are
known and durations positive.  What training found on the way (segments,
sentences, vocabulary, energies) is kept apart in a :class:`TrainingReport`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet._warp import time_warp
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.free_mode import FreeModeStats
from torchballet.learn.segment import segment_sequence

__all__ = [
    "Primitive",
    "PrimitiveTable",
    "TrainingReport",
    "MotionModel",
    "FORMAT_VERSION",
    "pad_means",
]

#: Version of the file written by :meth:`MotionModel.save`.
FORMAT_VERSION = 1
KINDS = ("static", "dynamic")
# Tolerance of "sums to one" (float32 rows of a few dozen entries).
_STOCHASTIC_ATOL = 1e-4


def _tensor(x: object, name: str, shape: Sequence[int | str]) -> torch.Tensor:
    t = as_float_tensor(x, name)
    check_shape(t, shape, name)
    check_finite(t, name)
    return t


def _number(x: object, name: str, *, positive: bool = False) -> float:
    """A finite real number (``> 0`` when ``positive``, else ``>= 0``)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueRangeError(f"{name} must be a number, got {type(x).__name__}")
    v = float(x)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        want = "> 0" if positive else ">= 0"
        raise ValueRangeError(f"{name} must be finite and {want}, got {v}")
    return v


def _distribution(p: torch.Tensor, name: str, *, zero_rows: bool = False) -> None:
    """Non-negative entries that sum to one along the last dimension.

    With ``zero_rows`` a row may also be all zeros (no successor was seen).
    """
    if bool((p < 0).any()):
        raise ValueRangeError(f"{name} has a negative entry")
    sums = p.to(torch.float64).sum(-1).reshape(-1)
    off = (sums - 1).abs() > _STOCHASTIC_ATOL
    if zero_rows:
        off &= sums != 0
    bad = torch.nonzero(off).flatten()
    if bad.numel():
        i = int(bad[0])
        where = (
            f" (row {i} sums to {float(sums[i]):.6g})"
            if p.dim() > 1
            else f" (sums to {float(sums[0]):.6g})"
        )
        raise ValueRangeError(f"{name} must sum to 1 along its last dimension{where}")


@dataclass(frozen=True, eq=False)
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
        duration_mean: mean duration of an instance in frames (``> 0``).
        duration_std: standard deviation of the duration in frames (``>= 0``).
        speed_std: standard deviation of the speed factor ``L / duration`` across
            instances (relative to 1, ``>= 0``).
        duration_min: shortest duration allowed when segmenting (frames, ``0``: derived).
        duration_max: longest duration allowed when segmenting (frames, ``0``: derived).

    Raises:
        ConfigError: an empty name or an unknown kind.
        ShapeError: tensors of inconsistent shapes.
        ValueRangeError: NaN/inf, a non-positive duration or a negative spread.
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
    duration_min: int = 0
    duration_max: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"primitive name must be a non-empty str, got {self.name!r}")
        where = f"primitive {self.name!r}"
        if self.kind not in KINDS:
            raise ConfigError(f"{where}: kind must be one of {list(KINDS)}, got {self.kind!r}")
        mean = _tensor(self.mean, f"{where}: mean", ("L", "J"))
        length, j = mean.shape
        if length < 1 or j < 1:
            raise ShapeError(
                f"{where}: mean must have shape (L, J) with L, J >= 1, got {(length, j)}"
            )
        set_ = object.__setattr__
        set_(self, "mean", mean)
        set_(self, "A", _tensor(self.A, f"{where}: A", (j, j)))
        set_(self, "D", _tensor(self.D, f"{where}: D", (j,)))
        set_(self, "B", _tensor(self.B, f"{where}: B", (j, j)))
        set_(
            self,
            "duration_mean",
            _number(self.duration_mean, f"{where}: duration_mean", positive=True),
        )
        set_(self, "duration_std", _number(self.duration_std, f"{where}: duration_std"))
        set_(self, "speed_std", _number(self.speed_std, f"{where}: speed_std"))
        for key in ("duration_min", "duration_max"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueRangeError(f"{where}: {key} must be an int >= 0, got {v!r}")
        if self.duration_min and self.duration_max and self.duration_min > self.duration_max:
            raise ValueRangeError(
                f"{where}: duration_min {self.duration_min} > duration_max {self.duration_max}"
            )

    def duration_bounds(self) -> tuple[int, int]:
        """Shortest and longest duration (frames) allowed when segmenting new data.

        Uses ``duration_min`` / ``duration_max`` when set (``> 0``), otherwise
        ``mean -+ 3 std`` widened by half the mean; never below 2 frames.
        """
        lo = self.duration_min or int(0.5 * (self.duration_mean - 3 * self.duration_std))
        hi = self.duration_max or int(math.ceil(1.5 * (self.duration_mean + 3 * self.duration_std)))
        lo = max(2, lo)
        return lo, max(lo, hi)


class PrimitiveTable(NamedTuple):
    """All primitives stacked for vectorised use: what the tracker reads of a model.

    Attributes:
        means: mean trajectories :math:`(K, L, J)`, ``L`` the longest, padded by
            repeating each one's last row.
        lengths: valid length of each mean, long :math:`(K,)`.
        A: dynamics matrices :math:`(K, J, J)`.
        D: dynamics offsets :math:`(K, J)`.
        B: noise factors :math:`(K, J, J)`.
        is_static: held poses, bool :math:`(K,)`.
        duration_mean: mean durations in frames :math:`(K,)`.
        duration_std: duration standard deviations in frames :math:`(K,)`.
        speed_std: speed-factor standard deviations :math:`(K,)`.
        transitions: row-stochastic :math:`(K, K)`.
        initial: start probabilities :math:`(K,)`.
    """

    means: torch.Tensor
    lengths: torch.Tensor
    A: torch.Tensor
    D: torch.Tensor
    B: torch.Tensor
    is_static: torch.Tensor
    duration_mean: torch.Tensor
    duration_std: torch.Tensor
    speed_std: torch.Tensor
    transitions: torch.Tensor
    initial: torch.Tensor


@dataclass(frozen=True, eq=False)
class TrainingReport:
    """What training found on the way; not needed to track or sample.

    Attributes:
        segments: per training sequence a list of ``(start, end, k)`` (end exclusive).
        sentences: the symbol sentence of each training sequence.
        vocabulary: the MDL words (symbol strings).
        symbol_centers: pose-symbol centres from quantisation, shape :math:`(C, J)`.
        energies: the refinement energy ``E`` (eq. 1) per segmental K-means iteration.
        behaviour_segments: per training clip its behaviours, ``(start, end,
            label)`` covering the clip at its frame rate, end exclusive
            (:func:`~torchballet.learn.fit_clips`; empty from :func:`~torchballet.learn.fit`).
    """

    segments: list[list[tuple[int, int, int]]] = field(default_factory=list)
    sentences: list[str] = field(default_factory=list)
    vocabulary: list[str] = field(default_factory=list)
    symbol_centers: torch.Tensor | None = None
    energies: list[float] = field(default_factory=list)
    behaviour_segments: list[list[tuple[int, int, str]]] = field(default_factory=list)


def pad_means(means: Sequence[torch.Tensor], dtype: torch.dtype | None = None) -> torch.Tensor:
    """Stack mean trajectories :math:`(L_k, J)` into :math:`(K, L, J)`, repeating last rows.

    Args:
        means: the ``K`` mean trajectories.
        dtype: the result's floating type; ``None`` keeps the means' type.

    Returns:
        Shape :math:`(K, L, J)` with ``L`` the longest ``L_k``.

    Example:
        >>> pad_means([torch.zeros(2, 4), torch.ones(3, 4)]).shape
        torch.Size([2, 3, 4])
    """
    lmax = max(int(m.shape[0]) for m in means)
    out = []
    for m in means:
        m = m if dtype is None else m.to(dtype)
        out.append(torch.cat([m, m[-1:].expand(lmax - m.shape[0], -1)], dim=0))
    return torch.stack(out)


@dataclass(frozen=True, eq=False)
class MotionModel:
    """The learned motion model (frozen; validated when made).

    Attributes:
        primitives: the ``K >= 1`` primitives (a tuple), all with the same ``J``.
        transitions: row-stochastic matrix of shape :math:`(K, K)`;
            ``transitions[i, j]`` is the probability that ``j`` follows ``i``.  A
            row of zeros says that no successor of ``i`` was seen (the tracker then
            restarts from ``initial``); :func:`~torchballet.learn.fit` never makes one.
        initial: probability of each primitive starting a sequence, shape :math:`(K,)`.
        fps: frame rate of the training data (``> 0``).
        training: what training found (segments, sentences, vocabulary, energies).
        noise_var: per-angle variance of the training residuals to the mean
            trajectories (radians^2), the scale of :meth:`segment`'s data term.
        segment_penalty: cost added per segment in :meth:`segment` (nats).
        free_mode: the tracker's free-mode parameters estimated from the training
            data (:func:`~torchballet.learn.free_mode.estimate_free_mode`), or ``None``.

    Raises:
        ConfigError: no primitives, or an element that is not a :class:`Primitive`.
        ShapeError: primitives of different ``J``, or transitions/initial not
            :math:`(K, K)` / :math:`(K,)`.
        ValueRangeError: NaN/inf, negative probabilities, rows that do not sum
            to 1, or a non-positive ``fps`` / ``noise_var``.
    """

    primitives: Sequence[Primitive]
    transitions: torch.Tensor
    initial: torch.Tensor
    fps: float
    training: TrainingReport = field(default_factory=TrainingReport)
    noise_var: float = 0.01
    segment_penalty: float = 0.0
    free_mode: FreeModeStats | None = None

    def __post_init__(self) -> None:
        prims = tuple(self.primitives)
        if not prims:
            raise ConfigError("a MotionModel needs at least one primitive")
        for i, p in enumerate(prims):
            if not isinstance(p, Primitive):
                raise ConfigError(f"primitives[{i}] must be a Primitive, got {type(p).__name__}")
        j = int(prims[0].mean.shape[1])
        for i, p in enumerate(prims):
            if int(p.mean.shape[1]) != j:
                raise ShapeError(
                    f"all primitives need the same J: primitives[0] has J={j}, "
                    f"primitives[{i}] ({p.name!r}) has J={int(p.mean.shape[1])}"
                )
        k = len(prims)
        trans = _tensor(self.transitions, "transitions", (k, k))
        initial = _tensor(self.initial, "initial", (k,))
        _distribution(trans, "transitions", zero_rows=True)
        _distribution(initial, "initial")
        if self.free_mode is not None and not isinstance(self.free_mode, FreeModeStats):
            raise ConfigError(
                f"free_mode must be FreeModeStats or None, got {type(self.free_mode).__name__}"
            )
        if not isinstance(self.training, TrainingReport):
            raise ConfigError(
                f"training must be a TrainingReport, got {type(self.training).__name__}"
            )
        for i, segs in enumerate(self.training.segments):
            for s, e, kk in segs:
                if not (0 <= s < e and 0 <= kk < k):
                    raise ValueRangeError(
                        f"training.segments[{i}] has an invalid segment {(s, e, kk)} for K={k}"
                    )
        for i, behs in enumerate(self.training.behaviour_segments):
            ends = [0] + [e for _, e, _ in behs]
            if any(s != e0 or e <= s for (s, e, _), e0 in zip(behs, ends)) or any(
                not isinstance(lab, str) for _, _, lab in behs
            ):
                raise ValueRangeError(
                    f"training.behaviour_segments[{i}] must be contiguous (start, end, label) "
                    f"from frame 0 with str labels, got {behs[:3]!r}..."
                )
        set_ = object.__setattr__
        set_(self, "primitives", prims)
        set_(self, "transitions", trans)
        set_(self, "initial", initial)
        set_(self, "fps", _number(self.fps, "fps", positive=True))
        set_(self, "noise_var", _number(self.noise_var, "noise_var", positive=True))
        set_(self, "segment_penalty", _number(self.segment_penalty, "segment_penalty"))

    @property
    def n_primitives(self) -> int:
        """Number of primitives ``K``."""
        return len(self.primitives)

    @property
    def n_joints(self) -> int:
        """Joint angles per arm ``J``."""
        return int(self.primitives[0].mean.shape[-1])

    # Training diagnostics under their old names, until every caller reads
    # ``model.training`` (commands/learn.py, scripts/eval_learn.py).
    @property
    def segments(self) -> list[list[tuple[int, int, int]]]:
        """``training.segments``."""
        return self.training.segments

    @property
    def behaviour_segments(self) -> list[list[tuple[int, int, str]]]:
        """``training.behaviour_segments``: per training clip its behaviours."""
        return self.training.behaviour_segments

    @property
    def sentences(self) -> list[str]:
        """``training.sentences``."""
        return self.training.sentences

    @property
    def vocabulary(self) -> list[str]:
        """``training.vocabulary``."""
        return self.training.vocabulary

    @property
    def symbol_centers(self) -> torch.Tensor | None:
        """``training.symbol_centers``."""
        return self.training.symbol_centers

    @property
    def energies(self) -> list[float]:
        """``training.energies``."""
        return self.training.energies

    def primitive_table(self, dtype: torch.dtype = torch.float32) -> PrimitiveTable:
        """All primitives stacked for vectorised use by the tracker.

        Args:
            dtype: floating type of the float fields.

        Returns:
            The :class:`PrimitiveTable`.
        """
        prims = self.primitives
        return PrimitiveTable(
            means=pad_means([p.mean for p in prims], dtype),
            lengths=torch.tensor([int(p.mean.shape[0]) for p in prims]),
            A=torch.stack([p.A.to(dtype) for p in prims]),
            D=torch.stack([p.D.to(dtype) for p in prims]),
            B=torch.stack([p.B.to(dtype) for p in prims]),
            is_static=torch.tensor([p.kind == "static" for p in prims]),
            duration_mean=torch.tensor([p.duration_mean for p in prims], dtype=dtype),
            duration_std=torch.tensor([p.duration_std for p in prims], dtype=dtype),
            speed_std=torch.tensor([p.speed_std for p in prims], dtype=dtype),
            transitions=self.transitions.to(dtype),
            initial=self.initial.to(dtype),
        )

    def stacked(self, dtype: torch.dtype = torch.float32) -> dict[str, torch.Tensor]:
        """:meth:`primitive_table` as a dict keyed by field name (kept for old callers)."""
        return dict(self.primitive_table(dtype)._asdict())

    # ------------------------------------------------------------------ text
    def __repr__(self) -> str:
        return (
            f"MotionModel(K={self.n_primitives}, J={self.n_joints}, fps={self.fps:g}, "
            f"vocabulary={self.vocabulary!r}, primitives={[p.name for p in self.primitives]!r})"
        )

    def summary(self) -> str:
        """A readable multi-line description: vocabulary, primitives, transitions."""
        n_static = sum(p.kind == "static" for p in self.primitives)
        lines = [
            f"MotionModel: K={self.n_primitives} primitives "
            f"({self.n_primitives - n_static} dynamic, {n_static} static), "
            f"J={self.n_joints}, fps={self.fps:g}",
            f"vocabulary ({len(self.vocabulary)} words): {' '.join(self.vocabulary)}",
            f"{'k':>3} {'name':<16} {'kind':<8} {'L':>4} {'dur':>7} {'+-':>6} {'speed+-':>8}"
            "  top next",
        ]
        for k, p in enumerate(self.primitives):
            row = self.transitions[k]
            top = torch.argsort(row, descending=True)[:3].tolist()
            nxt = ", ".join(f"{j}:{float(row[j]):.2f}" for j in top)
            lines.append(
                f"{k:>3} {p.name[:16]:<16} {p.kind:<8} {int(p.mean.shape[0]):>4} "
                f"{p.duration_mean:>7.1f} {p.duration_std:>6.1f} {p.speed_std:>8.3f}  {nxt}"
            )
        energies = self.energies
        if energies:
            lines.append(
                f"refinement energy: {energies[0]:.3f} -> {energies[-1]:.3f} "
                f"in {len(energies) - 1} accepted iterations"
            )
        return "\n".join(lines)

    # ------------------------------------------------------------- segment
    def segment(self, sequence: Any, *, max_durations: int = 24) -> list[tuple[int, int, int]]:
        """Label new data with primitives (:func:`~torchballet.learn.segment.segment_sequence`).

        Args:
            sequence: joint angles of one arm, array-like of shape :math:`(T, J)`.
            max_durations: at most this many candidate durations per primitive.

        Returns:
            ``(start, end, k)`` segments covering ``[0, T)``, ``end`` exclusive.

        Raises:
            ShapeError: when ``sequence`` is not ``(T, J)`` with the model's ``J``.
            ValueRangeError: on NaN/inf, or when ``T`` is shorter than every primitive.
        """
        return segment_sequence(
            sequence,
            [p.mean for p in self.primitives],
            [p.duration_bounds() for p in self.primitives],
            self.transitions,
            self.initial,
            noise_var=self.noise_var,
            segment_penalty=self.segment_penalty,
            max_durations=max_durations,
        )

    # -------------------------------------------------------------- sample
    def sample(
        self, n_frames: int, generator: torch.Generator | None = None, *, noise_rho: float = 0.8
    ) -> torch.Tensor:
        """Draw new motion by a random walk on the transitions.

        Each visited primitive contributes its mean trajectory played at a random
        speed (``1 + speed_std * N(0, 1)``; holds draw their duration from
        ``duration_mean +- duration_std``), shifted so that it starts where the
        previous one ended (the shift fades out over the segment), plus smooth noise
        ``e_n = noise_rho e_{n-1} + B w_n`` from the primitive's dynamics.

        Args:
            n_frames: number of frames ``T`` to draw (``>= 1``).
            generator: the random source; same generator state, same motion.
            noise_rho: AR(1) coefficient of the added noise.

        Returns:
            Joint angles of shape :math:`(T, J)`, float32.

        Raises:
            ValueRangeError: when ``n_frames < 1``.
        """
        if isinstance(n_frames, bool) or not isinstance(n_frames, int) or n_frames < 1:
            raise ValueRangeError(f"n_frames must be an int >= 1, got {n_frames!r}")
        gen = generator if generator is not None else torch.Generator().manual_seed(0)
        j = self.n_joints
        pieces: list[torch.Tensor] = []
        total = 0
        k = int(torch.multinomial(self.initial.double(), 1, generator=gen))
        last: torch.Tensor | None = None
        noise = torch.zeros(j, dtype=torch.float64)
        while total < n_frames:
            p = self.primitives[k]
            lo, hi = p.duration_bounds()
            z = float(torch.randn((), generator=gen, dtype=torch.float64))
            if p.kind == "static":
                d = round(p.duration_mean + p.duration_std * z)
            else:
                speed = min(2.0, max(0.5, 1.0 + p.speed_std * z))
                d = round(p.mean.shape[0] / speed)
            d = int(min(max(d, lo), hi))
            traj = time_warp(p.mean.to(torch.float64), d)
            if last is not None:
                fade = torch.linspace(1.0, 0.0, d, dtype=torch.float64).unsqueeze(1)
                traj = traj + (last - traj[0]) * fade
            w = torch.randn(d, j, generator=gen, dtype=torch.float64) @ p.B.to(torch.float64).T
            noisy = torch.empty_like(traj)
            for n in range(d):  # AR(1) over frames
                noise = noise_rho * noise + w[n]
                noisy[n] = traj[n] + noise
            pieces.append(noisy)
            last = traj[-1]
            total += d
            k = int(torch.multinomial(self.transitions[k].double(), 1, generator=gen))
        return torch.cat(pieces)[:n_frames].to(torch.float32)

    # ----------------------------------------------------------- save/load
    def to_dict(self) -> dict[str, Any]:
        """Plain dict of tensors, numbers, strings and lists (``weights_only``-loadable)."""
        from torchballet.learn.model_file import model_to_dict  # (model_file imports this module)

        return model_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>") -> MotionModel:
        """Inverse of :meth:`to_dict`; validates every field.

        Raises:
            ParseError: naming ``source`` and the field, when the dict is not a
                valid MotionModel of a known version.
        """
        from torchballet.learn.model_file import model_from_dict  # (model_file imports this module)

        return model_from_dict(d, source)

    def save(self, path: str | Path) -> None:
        """Write the model with :func:`torch.save` (plain dicts and tensors)."""
        torch.save(self.to_dict(), Path(path))

    @classmethod
    def load(cls, path: str | Path) -> MotionModel:
        """Read a file written by :meth:`save` (``weights_only=True``).

        Raises:
            ParseError: when the file is missing, corrupt or not a valid MotionModel.
        """
        from torchballet.learn.model_file import load_model  # (model_file imports this module)

        return load_model(path)
