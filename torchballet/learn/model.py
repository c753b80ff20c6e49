"""MotionModel: the learned primitives, their dynamics and transitions, as tensors.

This is the contract between :mod:`torchballet.learn` (which builds it) and
:mod:`torchballet.track` (which only reads its tensors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.errors import ParseError, ValueRangeError

__all__ = ["Primitive", "MotionModel", "FORMAT_VERSION"]

#: Version of the file written by :meth:`MotionModel.save`.
FORMAT_VERSION = 1
_FORMAT = "torchballet.MotionModel"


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
    duration_min: int = 0
    duration_max: int = 0

    def duration_bounds(self) -> tuple[int, int]:
        """Shortest and longest duration (frames) allowed when segmenting new data.

        Uses ``duration_min`` / ``duration_max`` when set (``> 0``), otherwise
        ``mean -+ 3 std`` widened by half the mean; never below 2 frames.
        """
        lo = self.duration_min or int(0.5 * (self.duration_mean - 3 * self.duration_std))
        hi = self.duration_max or int(math.ceil(1.5 * (self.duration_mean + 3 * self.duration_std)))
        lo = max(2, lo)
        return lo, max(lo, hi)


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
        sentences: the symbol sentence of each training sequence.
        energies: the refinement energy ``E`` (eq. 1) per segmental K-means iteration.
        noise_var: per-angle variance of the training residuals to the mean
            trajectories (radians^2), the scale of :meth:`segment`'s data term.
        segment_penalty: cost added per segment in :meth:`segment` (nats).
    """

    primitives: list[Primitive]
    transitions: torch.Tensor
    initial: torch.Tensor
    fps: float
    segments: list[list[tuple[int, int, int]]] = field(default_factory=list)
    symbol_centers: torch.Tensor | None = None
    vocabulary: list[str] = field(default_factory=list)
    sentences: list[str] = field(default_factory=list)
    energies: list[float] = field(default_factory=list)
    noise_var: float = 0.01
    segment_penalty: float = 0.0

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
        if self.energies:
            lines.append(
                f"refinement energy: {self.energies[0]:.3f} -> {self.energies[-1]:.3f} "
                f"in {len(self.energies) - 1} accepted iterations"
            )
        return "\n".join(lines)

    # ------------------------------------------------------------- segment
    def segment(self, sequence: Any, *, max_durations: int = 24) -> list[tuple[int, int, int]]:
        """Label new data with primitives by a semi-Markov Viterbi search.

        Minimises, over segmentations into primitives with durations inside
        :meth:`Primitive.duration_bounds`, the sum of each segment's squared residual
        to its primitive's time-warped mean trajectory divided by ``2 * noise_var``,
        plus ``segment_penalty`` per segment, minus the log initial and transition
        probabilities.

        Args:
            sequence: joint angles of one arm, array-like of shape :math:`(T, J)`.
            max_durations: at most this many candidate durations per primitive
                (spread evenly over its bounds).

        Returns:
            ``(start, end, k)`` segments covering ``[0, T)``, ``end`` exclusive.

        Raises:
            ShapeError: when ``sequence`` is not ``(T, J)`` with the model's ``J``.
            ValueRangeError: on NaN/inf, or when ``T`` is shorter than every primitive.
        """
        x = as_float_tensor(sequence, "sequence").to(torch.float64)
        check_shape(x, ("T", self.n_joints), "sequence")
        check_finite(x, "sequence", frame_dim=0)
        t_len = int(x.shape[0])
        k_n = self.n_primitives
        durs, templates = [], []
        for p in self.primitives:
            lo, hi = p.duration_bounds()
            d = torch.unique(torch.linspace(lo, hi, max_durations).round().long())
            durs.append(d)
            m = p.mean.to(torch.float64)
            for di in d.tolist():
                templates.append(_warp(m, di))
        nd = max(int(d.numel()) for d in durs)
        dur = torch.zeros(k_n, nd, dtype=torch.long)
        dvalid = torch.zeros(k_n, nd, dtype=torch.bool)
        for k, d in enumerate(durs):
            dur[k, : d.numel()] = d
            dvalid[k, : d.numel()] = True
        dmax = int(dur.max())
        # residual of every template at every start: ||x||^2 - 2 <x, m> + ||m||^2
        bank = torch.zeros(len(templates), self.n_joints, dmax, dtype=torch.float64)
        m2 = torch.zeros(len(templates), dtype=torch.float64)
        for q, tpl in enumerate(templates):  # one template per (primitive, duration)
            bank[q, :, : tpl.shape[0]] = tpl.T
            m2[q] = tpl.square().sum()
        xp = torch.cat([x, torch.zeros(dmax, self.n_joints, dtype=torch.float64)]).T.unsqueeze(0)
        cross = torch.nn.functional.conv1d(xp, bank)[0, :, :t_len]  # (Q, T) starts 0..T-1
        c2 = torch.cat([torch.zeros(1, dtype=torch.float64), x.square().sum(1).cumsum(0)])
        flat_d = dur[dvalid]  # (Q,) in template order
        s_idx = torch.arange(t_len)
        e_idx = (s_idx.view(1, -1) + flat_d.view(-1, 1)).clamp(max=t_len)
        x2 = c2[e_idx] - c2[s_idx].view(1, -1)
        res = (x2 - 2 * cross + m2.view(-1, 1)).clamp(min=0)
        res = torch.where(s_idx.view(1, -1) + flat_d.view(-1, 1) <= t_len, res, torch.inf)
        cost_q = res / (2 * self.noise_var) + self.segment_penalty
        cost = torch.full((k_n, nd, t_len), float("inf"), dtype=torch.float64)
        cost[dvalid] = cost_q
        with np.errstate(divide="ignore"):
            log_t = np.log(self.transitions.to(torch.float64).numpy())
            log_0 = np.log(self.initial.to(torch.float64).numpy())
        cost_np, dur_np, dval_np = cost.numpy(), dur.numpy(), dvalid.numpy()
        inf = np.inf
        delta = np.full((t_len + 1, k_n), inf)
        arg_d = np.zeros((t_len + 1, k_n), dtype=np.int64)
        best_in = np.full((t_len + 1, k_n), inf)
        arg_prev = np.full((t_len + 1, k_n), -1, dtype=np.int64)
        best_in[0] = -log_0
        kk = np.arange(k_n)[:, None]
        for e in range(1, t_len + 1):  # Viterbi over frames
            s = e - dur_np
            ok = dval_np & (s >= 0)
            sc = np.where(ok, s, 0)
            cand = np.where(ok, best_in[sc, kk] + cost_np[kk, np.arange(nd)[None, :], sc], inf)
            arg_d[e] = cand.argmin(1)
            delta[e] = cand[np.arange(k_n), arg_d[e]]
            if e < t_len:
                tot = delta[e][:, None] - log_t  # (K_prev, K)
                arg_prev[e] = tot.argmin(0)
                best_in[e] = tot[arg_prev[e], np.arange(k_n)]
        if not np.isfinite(delta[t_len]).any():
            shortest = min(int(d.min()) for d in durs)
            raise ValueRangeError(
                f"sequence of {t_len} frames cannot be segmented: the shortest primitive lasts "
                f"{shortest} frames"
            )
        out: list[tuple[int, int, int]] = []
        e, k = t_len, int(delta[t_len].argmin())
        while e > 0:
            s0 = e - int(dur_np[k, arg_d[e, k]])
            out.append((s0, e, k))
            k_prev = int(arg_prev[s0, k]) if s0 > 0 else -1
            e, k = s0, k_prev
        out.reverse()
        return out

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
        if n_frames < 1:
            raise ValueRangeError(f"n_frames must be >= 1, got {n_frames}")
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
            traj = _warp(p.mean.to(torch.float64), d)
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
        return {
            "format": _FORMAT,
            "version": FORMAT_VERSION,
            "fps": float(self.fps),
            "primitives": [
                {
                    "name": p.name,
                    "kind": p.kind,
                    "mean": p.mean.detach().clone(),
                    "A": p.A.detach().clone(),
                    "D": p.D.detach().clone(),
                    "B": p.B.detach().clone(),
                    "duration_mean": float(p.duration_mean),
                    "duration_std": float(p.duration_std),
                    "speed_std": float(p.speed_std),
                    "duration_min": int(p.duration_min),
                    "duration_max": int(p.duration_max),
                }
                for p in self.primitives
            ],
            "transitions": self.transitions.detach().clone(),
            "initial": self.initial.detach().clone(),
            "segments": [[[int(s), int(e), int(k)] for s, e, k in seq] for seq in self.segments],
            "symbol_centers": None
            if self.symbol_centers is None
            else self.symbol_centers.detach().clone(),
            "vocabulary": list(self.vocabulary),
            "sentences": list(self.sentences),
            "energies": [float(v) for v in self.energies],
            "noise_var": float(self.noise_var),
            "segment_penalty": float(self.segment_penalty),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>") -> MotionModel:
        """Inverse of :meth:`to_dict`.

        Raises:
            ParseError: when the dict is not a MotionModel of a known version.
        """
        if not isinstance(d, dict) or d.get("format") != _FORMAT:
            raise ParseError("not a torchballet MotionModel file (missing format key)", path=source)
        if d.get("version") != FORMAT_VERSION:
            raise ParseError(
                f"MotionModel format version {d.get('version')!r} is not supported "
                f"(this torchballet reads version {FORMAT_VERSION})",
                path=source,
            )
        try:
            prims = [
                Primitive(
                    name=str(p["name"]),
                    kind=p["kind"],
                    mean=p["mean"],
                    A=p["A"],
                    D=p["D"],
                    B=p["B"],
                    duration_mean=float(p["duration_mean"]),
                    duration_std=float(p["duration_std"]),
                    speed_std=float(p["speed_std"]),
                    duration_min=int(p["duration_min"]),
                    duration_max=int(p["duration_max"]),
                )
                for p in d["primitives"]
            ]
            model = cls(
                primitives=prims,
                transitions=d["transitions"],
                initial=d["initial"],
                fps=float(d["fps"]),
                segments=[[(int(s), int(e), int(k)) for s, e, k in seq] for seq in d["segments"]],
                symbol_centers=d["symbol_centers"],
                vocabulary=[str(w) for w in d["vocabulary"]],
                sentences=[str(w) for w in d["sentences"]],
                energies=[float(v) for v in d["energies"]],
                noise_var=float(d["noise_var"]),
                segment_penalty=float(d["segment_penalty"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ParseError(f"corrupt MotionModel file: {exc!r}", path=source) from exc
        k = model.n_primitives
        if k == 0 or tuple(model.transitions.shape) != (k, k) or tuple(model.initial.shape) != (k,):
            raise ParseError(
                f"corrupt MotionModel file: {k} primitives but transitions "
                f"{tuple(model.transitions.shape)} and initial {tuple(model.initial.shape)}",
                path=source,
            )
        return model

    def save(self, path: str | Path) -> None:
        """Write the model with :func:`torch.save` (plain dicts and tensors)."""
        torch.save(self.to_dict(), Path(path))

    @classmethod
    def load(cls, path: str | Path) -> MotionModel:
        """Read a file written by :meth:`save` (``weights_only=True``).

        Raises:
            ParseError: when the file is missing, corrupt or not a MotionModel.
        """
        p = Path(path)
        if not p.is_file():
            raise ParseError("no such MotionModel file", path=str(p))
        try:
            d = torch.load(p, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many types on corrupt input
            raise ParseError(
                f"cannot read MotionModel file ({type(exc).__name__}: {exc})", path=str(p)
            ) from exc
        return cls.from_dict(d, source=str(p))


def _warp(mean: torch.Tensor, d: int) -> torch.Tensor:
    """Mean trajectory :math:`(L, J)` linearly stretched to ``d`` rows -> :math:`(d, J)`."""
    length = mean.shape[0]
    if d == 1 or length == 1:
        return mean[:1].expand(d, -1).clone()
    u = torch.arange(d, dtype=mean.dtype) * ((length - 1) / (d - 1))
    i0 = u.floor().long().clamp(max=length - 1)
    i1 = (i0 + 1).clamp(max=length - 1)
    w = (u - i0.to(mean.dtype)).unsqueeze(1)
    return mean[i0] * (1 - w) + mean[i1] * w
