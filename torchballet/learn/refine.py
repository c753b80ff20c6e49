"""Static primitives and segmental K-means refinement in the continuous domain.

Two steps of the paper's Section 3 after the MDL vocabulary:

1. :func:`initial_segments` turns the word parses of the symbol sentences into a
   frame segmentation. Every word instance covers the frames of its letters' runs;
   a run at a word boundary that lasts longer than ``static_min_s`` seconds is cut
   out as an instance of a static primitive ``"static:<symbol>"`` (a held pose).
2. :func:`refine_segments` runs segmental K-means on the joint-angle curves,
   minimising the energy of eq. (1),

   ``E = alpha * sum_k L_k + beta * M + sum_i ||x_i - warp(m_{k_i}, |x_i|)||^2``

   with ``L_k`` the length of primitive ``k``'s mean trajectory ``m_k``, ``M`` the
   number of segments and the last term the squared residual of every segment to
   its primitive's mean trajectory, linearly time-warped to the segment's duration
   (so every frame counts once). It alternates (a) mean trajectories from the
   instances resampled to ``L_k``, (b) boundaries moved by dynamic programming in a
   window of ``+-window`` frames around the current ones with the label sequence
   fixed, and accepts a step only when ``E`` does not increase.

All residuals are computed for all segments (and all candidate boundaries) at once
over the concatenated sequences; the only Python loop is the dynamic programme along
each sequence's chain of boundaries.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

from torchballet.errors import ConfigError, ShapeError

__all__ = [
    "InitialSegmentation",
    "RefineResult",
    "initial_segments",
    "resample_segments",
    "primitive_means",
    "warped_residuals",
    "segment_energy",
    "refine_segments",
]

#: A segment of one sequence: ``(start, end_exclusive, primitive_index)``.
IndexSegment = tuple[int, int, int]


@dataclass(frozen=True)
class InitialSegmentation:
    """The frame segmentation read off the word parses.

    Attributes:
        names: the ``K`` primitive names: the dynamic words first (vocabulary order
            of first appearance), then ``"static:<symbol>"`` sorted.
        kinds: ``"dynamic"`` or ``"static"`` per primitive.
        segments: per sequence a list of ``(start, end, k)`` covering ``[0, T)`` in
            order, ``end`` exclusive.
    """

    names: list[str]
    kinds: list[str]
    segments: list[list[IndexSegment]]


@dataclass(frozen=True)
class RefineResult:
    """Result of :func:`refine_segments`.

    Attributes:
        segments: per sequence the refined ``(start, end, k)``, same labels as given.
        means: per primitive its mean trajectory of shape :math:`(L_k, J)`.
        energies: ``E`` after initialisation and after every accepted iteration;
            non-increasing.
        n_iter: number of iterations run.
        converged: ``True`` when the boundaries stopped moving before ``max_iter``.
    """

    segments: list[list[IndexSegment]]
    means: list[torch.Tensor]
    energies: list[float]
    n_iter: int
    converged: bool


def initial_segments(
    runs: Sequence[Sequence[tuple[int, int, object]]],
    sentences: Sequence[str],
    parses: Sequence[Sequence[str]],
    n_frames: Sequence[int],
    fps: float,
    *,
    static_min_s: float = 0.5,
    sequences: Sequence[torch.Tensor] | None = None,
    tau_min: float = 0.05,
    group_moves: bool = False,
    hold_speed: float = 0.1,
    pose_merge_distance: float = 0.3,
) -> InitialSegmentation:
    """Segment frames by word instances and cut long boundary runs out as static poses.

    Args:
        runs: per sequence one ``(start, end_excl, symbol)`` per letter of its sentence.
        sentences: per sequence the symbol string (one letter per run).
        parses: per sequence the words whose concatenation is the sentence.
        n_frames: per sequence its number of frames ``T``.
        fps: frames per second of the data.
        static_min_s: runs at a word boundary longer than this many seconds become
            static primitives (paper: 0.5 s).
        sequences: optional joint angles, per sequence :math:`(T, J)`. When given,
            each static instance is trimmed to its held core (the frames around
            its most central frame within ``max(3 * median distance, tau_min)`` of
            the run's median pose) and the trimmed frames go to the neighbouring
            move: a symbol run usually also covers the slow start or end of a move.
        tau_min: smallest distance threshold of the trimming (radians).
        group_moves: merge the consecutive word instances between two held poses
            into one move named ``"move:<a>-><b>"`` after the static symbols it
            connects (``^`` / ``$`` at a sequence start / end without a hold).
            Robust when the vocabulary is fragmented (many short words per move).
            With ``sequences`` and ``hold_speed > 0`` a run also counts as held
            when the smoothed speed somewhere inside it drops below ``hold_speed``
            times the 95th percentile speed (short holds between moves).
        hold_speed: relative speed threshold of a short hold (``0`` disables).
        pose_merge_distance: with ``sequences``, static primitives whose mean poses
            are closer than this (radians, Euclidean over ``J``) are one pose
            (a held pose can straddle two symbols); ``0`` disables.

    Returns:
        The primitive names and kinds and the per-sequence segments; segments are
        made contiguous (each starts where the previous ends, the last ends at ``T``).

    Raises:
        ShapeError: when runs, sentences and parses disagree.
    """
    if not (len(runs) == len(sentences) == len(parses) == len(n_frames)):
        raise ShapeError(
            f"runs, sentences, parses and n_frames need one entry per sequence, got "
            f"{len(runs)}, {len(sentences)}, {len(parses)}, {len(n_frames)}"
        )
    min_run = static_min_s * fps
    slow: list[torch.Tensor] | None = None
    if sequences is not None and hold_speed > 0:
        speeds = [_speed(x) for x in sequences]
        peak = float(torch.quantile(torch.cat(speeds), 0.95))
        slow = [v < hold_speed * peak for v in speeds]
    raw: list[list[tuple[int, int, str, str]]] = []  # (start, end, name, kind)
    for i, (rs, sent, words) in enumerate(zip(runs, sentences, parses)):
        if len(rs) != len(sent):
            raise ShapeError(f"sequence {i}: {len(rs)} runs but sentence has {len(sent)} letters")
        if "".join(words) != sent:
            raise ShapeError(f"sequence {i}: parse {list(words)!r} does not spell {sent!r}")
        out: list[tuple[int, int, str, str]] = []
        pos = 0
        if group_moves and slow is not None:
            # every held run is a pose, wherever it falls in the words
            for r, (a, b, _) in enumerate(rs):
                held = b - a > min_run or bool(slow[i][int(a) : int(b)].any())
                kind = "static" if held else "dynamic"
                out.append((int(a), int(b), f"static:{sent[r]}" if held else sent[r], kind))
            words = []
        for word in words:
            lo, hi = pos, pos + len(word)  # letters [lo, hi) of the sentence
            pos = hi
            head: list[tuple[int, int, str, str]] = []
            tail: list[tuple[int, int, str, str]] = []
            # peel long runs off both ends of the word: held poses
            while lo < hi and rs[lo][1] - rs[lo][0] > min_run:
                head.append((int(rs[lo][0]), int(rs[lo][1]), f"static:{sent[lo]}", "static"))
                lo += 1
            while hi > lo and rs[hi - 1][1] - rs[hi - 1][0] > min_run:
                tail.insert(
                    0, (int(rs[hi - 1][0]), int(rs[hi - 1][1]), f"static:{sent[hi - 1]}", "static")
                )
                hi -= 1
            out.extend(head)
            if lo < hi:
                # the word less its held poses: named by the letters that remain
                out.append((int(rs[lo][0]), int(rs[hi - 1][1]), sent[lo:hi], "dynamic"))
            out.extend(tail)
        raw.append(_merge_static(out))
    if sequences is not None and pose_merge_distance > 0:
        rename = _merge_poses(raw, sequences, pose_merge_distance)
        raw = [_merge_static([(a, b, rename.get(n, n), k) for a, b, n, k in segs]) for segs in raw]
    for i in range(len(raw)):
        if group_moves:
            raw[i] = _group_moves(raw[i])
        if sequences is not None:
            raw[i] = _trim_static(raw[i], sequences[i], tau_min)
    names_dyn: list[str] = []
    names_static: set[str] = set()
    for segs in raw:
        for _, _, name, kind in segs:
            if kind == "dynamic" and name not in names_dyn:
                names_dyn.append(name)
            elif kind == "static":
                names_static.add(name)
    names = names_dyn + sorted(names_static)
    kinds = ["dynamic"] * len(names_dyn) + ["static"] * len(names_static)
    index = {n: k for k, n in enumerate(names)}
    segments: list[list[IndexSegment]] = []
    for segs, t in zip(raw, n_frames):
        fixed: list[IndexSegment] = []
        for j, (_, e, name, _) in enumerate(segs):
            s = 0 if j == 0 else fixed[-1][1]
            e = int(t) if j == len(segs) - 1 else max(int(e), s + 1)
            fixed.append((s, e, index[name]))
        segments.append(fixed)
    return InitialSegmentation(names=names, kinds=kinds, segments=segments)


def _onset(y: torch.Tensor) -> int:
    """Frame where a movement starts: least-squares fit of ``y_t = g (t - t0)_+^3``.

    ``y`` :math:`(n, J)` are deviations from the held pose, the hold first; a
    minimum-jerk start grows like ``(t - t0)^3``, so the hinge locates ``t0`` a few
    frames before the deviation rises above the noise.
    """
    n = int(y.shape[0])
    if n < 5:
        return n
    t0 = torch.arange(1, n - 2, dtype=y.dtype)
    t = torch.arange(n, dtype=y.dtype)
    u = (t.view(1, -1) - t0.view(-1, 1)).clamp(min=0) ** 3  # (n_t0, n)
    uy = u @ y  # (n_t0, J)
    res = -(uy.square().sum(1) / u.square().sum(1).clamp(min=1e-12))
    return int(t0[int(res.argmin())])


def _trim_static(
    segs: list[tuple[int, int, str, str]], x: torch.Tensor, tau_min: float
) -> list[tuple[int, int, str, str]]:
    """Shrink static instances to the hold; the neighbouring moves take the rest.

    The hold's pose is the mean of its core (frames near the run's median pose);
    each boundary with a move is placed at the move's onset (:func:`_onset`).
    """
    out: list[list[Any]] = [list(seg) for seg in segs]
    xd = x.to(torch.float64)
    for j, (s, e, _, kind) in enumerate(segs):  # one pass at initialisation
        if kind != "static" or e - s < 4:
            continue
        run = xd[s:e]
        dist = (run - run.median(0).values).norm(dim=1)
        tau = max(3.0 * float(dist.median()), tau_min)
        ok = dist <= tau
        c = int(dist.argmin())
        bad = torch.nonzero(~ok).squeeze(1)
        left = bad[bad < c]
        right = bad[bad > c]
        lo = int(left.max()) + 1 if left.numel() else 0
        hi = int(right.min()) if right.numel() else e - s
        if hi - lo < 2:
            continue
        pose = run[lo:hi].mean(0)
        if j + 1 < len(out) and out[j + 1][3] == "dynamic" and hi < e - s:
            y = xd[s + c : int(out[j + 1][1])] - pose
            d = y.norm(dim=1)
            stop = torch.nonzero(d > 0.2 * float(d.max())).squeeze(1)
            y = y[: int(stop[0]) if stop.numel() else y.shape[0]]
            b = s + c + _onset(y)
            if s + lo + 1 < b < int(out[j + 1][1]) - 1:
                out[j][1] = b
                out[j + 1][0] = b
        if j > 0 and out[j - 1][3] == "dynamic" and lo > 0:
            y = xd[int(out[j - 1][0]) : s + c + 1].flip(0) - pose
            d = y.norm(dim=1)
            stop = torch.nonzero(d > 0.2 * float(d.max())).squeeze(1)
            y = y[: int(stop[0]) if stop.numel() else y.shape[0]]
            b = s + c + 1 - _onset(y)
            if int(out[j - 1][0]) + 1 < b < int(out[j][1]) - 1:
                out[j - 1][1] = b
                out[j][0] = b
    return [(int(a), int(b), str(n), str(k)) for a, b, n, k in out]


def _group_moves(segs: list[tuple[int, int, str, str]]) -> list[tuple[int, int, str, str]]:
    """Merge runs of dynamic segments between statics into moves named by their poses."""
    out: list[tuple[int, int, str, str]] = []
    j = 0
    while j < len(segs):
        if segs[j][3] == "static":
            out.append(segs[j])
            j += 1
            continue
        k = j
        while k < len(segs) and segs[k][3] == "dynamic":
            k += 1
        a = segs[j - 1][2].removeprefix("static:") if j > 0 else "^"
        b = segs[k][2].removeprefix("static:") if k < len(segs) else "$"
        out.append((segs[j][0], segs[k - 1][1], f"move:{a}->{b}", "dynamic"))
        j = k
    return out


def _merge_poses(
    raw: list[list[tuple[int, int, str, str]]],
    sequences: Sequence[torch.Tensor],
    distance: float,
) -> dict[str, str]:
    """Map static names with nearby mean poses to one representative (single linkage)."""
    sums: dict[str, torch.Tensor] = {}
    counts: dict[str, int] = {}
    for segs, x in zip(raw, sequences):
        for a, b, name, kind in segs:
            if kind == "static":
                sums[name] = sums.get(name, 0) + x[a:b].to(torch.float64).sum(0)
                counts[name] = counts.get(name, 0) + (b - a)
    names = sorted(sums, key=lambda n: -counts[n])  # the most held name represents
    if len(names) < 2:
        return {}
    poses = torch.stack([sums[n] / counts[n] for n in names])
    close = torch.cdist(poses, poses) < distance
    parent = list(range(len(names)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, j in torch.nonzero(torch.triu(close, diagonal=1)).tolist():
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    return {n: names[root(i)] for i, n in enumerate(names) if root(i) != i}


def _speed(x: torch.Tensor) -> torch.Tensor:
    """Speed per frame (radians/frame) of the 5-frame moving average, shape ``(T,)``."""
    xd = x.to(torch.float64)
    if xd.shape[0] < 3:
        return torch.zeros(xd.shape[0], dtype=torch.float64)
    pad = torch.cat([xd[:1].expand(2, -1), xd, xd[-1:].expand(2, -1)])
    sm = pad.unfold(0, 5, 1).mean(-1)  # (T, J)
    v = torch.zeros(xd.shape[0], dtype=torch.float64)
    v[1:-1] = (sm[2:] - sm[:-2]).norm(dim=1) / 2
    v[0], v[-1] = v[1], v[-2]
    return v


def _merge_static(segs: list[tuple[int, int, str, str]]) -> list[tuple[int, int, str, str]]:
    """Merge consecutive static instances (one hold split over two runs or words).

    The merged hold takes the symbol of its longer part.
    """
    out: list[tuple[int, int, str, str]] = []
    for seg in segs:
        if out and seg[3] == "static" and out[-1][3] == "static":
            prev = out[-1]
            name = prev[2] if prev[1] - prev[0] >= seg[1] - seg[0] else seg[2]
            out[-1] = (prev[0], seg[1], name, "static")
        else:
            out.append(seg)
    return out


def _interp_rows(table: torch.Tensor, pos: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """Linear interpolation of rows of ``table`` (N, J) at float positions ``pos`` (...).

    ``upper`` (broadcastable to ``pos``) is the last valid row index for each position.
    """
    i0 = pos.floor().long()
    i0 = torch.minimum(i0, upper)
    i1 = torch.minimum(i0 + 1, upper)
    w = (pos - i0.to(pos.dtype)).clamp(0.0, 1.0).unsqueeze(-1)
    return table[i0] * (1 - w) + table[i1] * w


def resample_segments(
    data: torch.Tensor, starts: torch.Tensor, lengths: torch.Tensor, n_out: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Resample every segment linearly to its own number of output rows.

    Args:
        data: concatenated frames of shape :math:`(N, J)`.
        starts: segment start rows in ``data``, long, shape :math:`(M,)`.
        lengths: segment durations in frames, long, shape :math:`(M,)`, all ``>= 1``.
        n_out: output length per segment, long, shape :math:`(M,)`, all ``>= 1``.

    Returns:
        ``(resampled, mask)``: shape :math:`(M, L_{max}, J)` (rows past ``n_out``
        repeat the last one) and the bool mask :math:`(M, L_{max})` of valid rows.
    """
    lmax = int(n_out.max())
    j = torch.arange(lmax, dtype=data.dtype)
    denom = (n_out - 1).clamp(min=1).to(data.dtype).unsqueeze(1)
    frac = (j.unsqueeze(0) / denom).clamp(max=1.0)
    pos = starts.to(data.dtype).unsqueeze(1) + frac * (lengths - 1).to(data.dtype).unsqueeze(1)
    upper = (starts + lengths - 1).unsqueeze(1)
    out = _interp_rows(data, pos, upper)
    mask = j.unsqueeze(0) < n_out.unsqueeze(1)
    return out, mask


def primitive_means(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    mean_lengths: torch.Tensor,
    static: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean trajectory of each primitive from its instances resampled to ``L_k``.

    Args:
        data: concatenated frames, shape :math:`(N, J)`.
        starts: segment start rows, long :math:`(M,)`.
        lengths: segment durations, long :math:`(M,)`.
        labels: primitive index per segment, long :math:`(M,)`.
        mean_lengths: ``L_k`` per primitive, long :math:`(K,)`.
        static: optional bool :math:`(K,)`; a static primitive's mean is its pose
            (the average of all its frames) repeated ``L_k`` times.

    Returns:
        Means padded by repeating the last row, shape :math:`(K, L_{max}, J)`. A
        primitive without instances gets zeros.
    """
    k = int(mean_lengths.shape[0])
    res, _ = resample_segments(data, starts, lengths, mean_lengths[labels])
    sums = torch.zeros(k, res.shape[1], res.shape[2], dtype=data.dtype)
    sums.index_add_(0, labels, res)
    counts = torch.bincount(labels, minlength=k).clamp(min=1).to(data.dtype)
    means = sums / counts.view(-1, 1, 1)
    if static is not None and bool(static.any()):
        # a held pose: the frame-weighted mean of all its frames, constant over L_k
        frame_seg = torch.repeat_interleave(torch.arange(starts.numel()), lengths)
        frame_idx = torch.repeat_interleave(starts - torch.cumsum(lengths, 0) + lengths, lengths)
        frame_idx = frame_idx + torch.arange(frame_seg.numel())
        psum = torch.zeros(k, data.shape[1], dtype=data.dtype)
        psum.index_add_(0, labels[frame_seg], data[frame_idx])
        pcount = torch.zeros(k, dtype=data.dtype).index_add_(0, labels, lengths.to(data.dtype))
        pose = psum / pcount.clamp(min=1).unsqueeze(1)
        means = torch.where(static.view(-1, 1, 1), pose.unsqueeze(1).expand_as(means), means)
    return means


def warped_residuals(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    means: torch.Tensor,
    mean_lengths: torch.Tensor,
) -> torch.Tensor:
    """Sum of squared residuals of each segment to its time-warped mean trajectory.

    The mean ``m_k`` of length ``L_k`` is linearly stretched to the segment's
    duration ``d``; the residual sums over the segment's ``d`` frames and ``J`` angles.

    Args:
        data: concatenated frames, shape :math:`(N, J)`.
        starts: segment start rows, long :math:`(M,)`.
        lengths: segment durations ``>= 1``, long :math:`(M,)`.
        labels: primitive per segment, long :math:`(M,)`.
        means: padded mean trajectories, shape :math:`(K, L_{max}, J)`.
        mean_lengths: ``L_k``, long :math:`(K,)`.

    Returns:
        Residuals, shape :math:`(M,)`.
    """
    if starts.numel() == 0:
        return torch.zeros(0, dtype=data.dtype)
    dmax = int(lengths.max())
    t = torch.arange(dmax, dtype=data.dtype).unsqueeze(0)  # (1, dmax)
    lk = mean_lengths[labels]
    scale = (lk - 1).to(data.dtype) / (lengths - 1).clamp(min=1).to(data.dtype)
    u = t * scale.unsqueeze(1)  # (M, dmax) position in the mean
    flat_means = means.reshape(-1, means.shape[-1])
    base = labels * means.shape[1]
    pos = base.to(data.dtype).unsqueeze(1) + u
    upper = (base + lk - 1).unsqueeze(1)
    warped = _interp_rows(flat_means, pos, upper)  # (M, dmax, J)
    idx = (starts.unsqueeze(1) + t.long()).clamp(max=data.shape[0] - 1)
    valid = t < lengths.unsqueeze(1).to(data.dtype)
    diff = (data[idx] - warped).square().sum(-1)
    return (diff * valid).sum(-1)


def check_segments(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
) -> None:
    """Check that each sequence's segments cover ``[0, T)`` contiguously with labels in ``[0, K)``.

    Raises:
        ConfigError: naming the sequence and the offending segment or frame.
    """
    if len(sequences) != len(segments):
        raise ConfigError(f"{len(sequences)} sequences but {len(segments)} segment lists")
    for i, (segs, x) in enumerate(zip(segments, sequences)):
        t = int(x.shape[0])
        if not segs or segs[0][0] != 0 or segs[-1][1] != t:
            raise ConfigError(f"sequence {i}: segments must cover [0, {t}) in order")
        for (_, e0, _), (s1, _, _) in zip(segs[:-1], segs[1:]):
            if e0 != s1:
                raise ConfigError(f"sequence {i}: segments are not contiguous at frame {e0}/{s1}")
        for s, e, k in segs:
            if not 0 <= k < n_primitives or e <= s:
                raise ConfigError(f"sequence {i}: invalid segment {(s, e, k)} for K={n_primitives}")


def _flatten(
    segments: Sequence[Sequence[IndexSegment]], offsets: Sequence[int]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    starts, lengths, labels = [], [], []
    for segs, off in zip(segments, offsets):
        for s, e, k in segs:
            starts.append(off + s)
            lengths.append(e - s)
            labels.append(k)
    return torch.tensor(starts), torch.tensor(lengths), torch.tensor(labels)


def segment_energy(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    means: torch.Tensor,
    mean_lengths: torch.Tensor,
    *,
    alpha: float,
    beta: float,
) -> float:
    """Energy of eq. (1): ``alpha * sum_k L_k + beta * M + sum of residuals``.

    Args:
        data: concatenated frames, shape :math:`(N, J)`.
        starts: segment start rows, long :math:`(M,)`.
        lengths: segment durations, long :math:`(M,)`.
        labels: primitive per segment, long :math:`(M,)`.
        means: padded mean trajectories, shape :math:`(K, L_{max}, J)`.
        mean_lengths: ``L_k``, long :math:`(K,)`.
        alpha: weight of the total mean-trajectory length.
        beta: weight of the number of segments.

    Returns:
        The energy as a Python float.
    """
    res = warped_residuals(data, starts, lengths, labels, means, mean_lengths)
    return float(alpha * mean_lengths.sum().item() + beta * starts.numel() + res.sum().item())


def _mean_lengths(
    lengths: torch.Tensor, labels: torch.Tensor, k: int, min_length: int
) -> torch.Tensor:
    """``L_k``: the rounded median instance duration of each primitive."""
    out = torch.full((k,), min_length, dtype=torch.long)
    for i in range(k):  # K is a handful
        sel = lengths[labels == i]
        if sel.numel():
            out[i] = max(min_length, int(sel.double().median().round()))
    return out


def refine_segments(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
    *,
    alpha: float = 0.01,
    beta: float = 0.1,
    window: int = 4,
    max_iter: int = 20,
    min_length: int = 2,
    static: Sequence[bool] | None = None,
    chunk: int = 2_000_000,
) -> RefineResult:
    """Segmental K-means: alternate mean trajectories and windowed DP boundaries.

    Args:
        sequences: per sequence its joint angles, shape :math:`(T, J)`.
        segments: per sequence the initial ``(start, end, k)`` covering ``[0, T)``.
        n_primitives: ``K``; every label must be in ``[0, K)``.
        alpha: weight of ``sum_k L_k`` in ``E``.
        beta: weight of the number of segments ``M`` in ``E``.
        window: a boundary may move by at most this many frames per iteration.
        max_iter: maximum number of iterations.
        min_length: shortest allowed segment in frames.
        static: per primitive whether it is a held pose (constant mean trajectory).
        chunk: bound on the number of frame residuals evaluated at once (memory).

    Returns:
        The refined segmentation, mean trajectories and the energy trace.

    Raises:
        ConfigError: on invalid options or segments.
    """
    if window < 0 or max_iter < 0 or min_length < 1:
        raise ConfigError(
            "window >= 0, max_iter >= 0 and min_length >= 1 needed, "
            f"got {window}, {max_iter}, {min_length}"
        )
    check_segments(sequences, segments, n_primitives)
    lens_t = [int(x.shape[0]) for x in sequences]
    if static is not None and len(static) != n_primitives:
        raise ConfigError(f"static needs {n_primitives} flags, got {len(static)}")
    is_static = None if static is None else torch.tensor([bool(v) for v in static])
    data = torch.cat([x.to(torch.float64) for x in sequences])
    offsets = [0]
    for t in lens_t[:-1]:
        offsets.append(offsets[-1] + t)
    cur = [list(s) for s in segments]
    starts, lengths, labels = _flatten(cur, offsets)
    ml = _mean_lengths(lengths, labels, n_primitives, min_length)
    means = primitive_means(data, starts, lengths, labels, ml, is_static)
    energy = segment_energy(data, starts, lengths, labels, means, ml, alpha=alpha, beta=beta)
    energies = [energy]
    converged = False
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007 - n_iter is reported
        new = _dp_boundaries(data, cur, offsets, lens_t, means, ml, window, min_length, chunk)
        if new == cur:
            converged = True
            n_iter -= 1
            break
        s2, l2, lab2 = _flatten(new, offsets)
        ml2 = _mean_lengths(l2, lab2, n_primitives, min_length)
        means2 = primitive_means(data, s2, l2, lab2, ml2, is_static)
        e2 = segment_energy(data, s2, l2, lab2, means2, ml2, alpha=alpha, beta=beta)
        if e2 > energy:
            # (a) after (b) can raise E (the mean is fitted in the resampled domain);
            # keep the old means with the new boundaries: the DP guarantees no increase.
            means2, ml2 = means, ml
            e2 = segment_energy(data, s2, l2, lab2, means2, ml2, alpha=alpha, beta=beta)
            if e2 > energy:  # cannot happen up to rounding; keep the old state
                converged = True
                break
        cur, means, ml, energy = new, means2, ml2, e2
        energies.append(energy)
    mean_list = [means[k, : int(ml[k])].to(sequences[0].dtype) for k in range(n_primitives)]
    return RefineResult(
        segments=cur, means=mean_list, energies=energies, n_iter=n_iter, converged=converged
    )


def _dp_boundaries(
    data: torch.Tensor,
    segments: list[list[IndexSegment]],
    offsets: list[int],
    lens_t: list[int],
    means: torch.Tensor,
    mean_lengths: torch.Tensor,
    window: int,
    min_length: int,
    chunk: int,
) -> list[list[IndexSegment]]:
    """(b): move every boundary within ``+-window`` by DP along each sequence."""
    w = 2 * window + 1
    off = torch.arange(-window, window + 1)
    starts, lengths, labels = _flatten(segments, offsets)
    m = int(starts.numel())
    seq_of = torch.cat([torch.full((len(s),), i) for i, s in enumerate(segments)])
    first = torch.zeros(m, dtype=torch.bool)
    last = torch.zeros(m, dtype=torch.bool)
    pos = 0
    for segs in segments:
        first[pos] = True
        last[pos + len(segs) - 1] = True
        pos += len(segs)
    seq_off = torch.tensor(offsets)[seq_of]
    seq_len = torch.tensor(lens_t)[seq_of]
    # candidate (start offset a, end offset b) for every segment: (M, W, W)
    s_loc = (starts - seq_off).view(m, 1, 1) + off.view(1, w, 1)
    e_loc = (starts - seq_off + lengths).view(m, 1, 1) + off.view(1, 1, w)
    s_loc = s_loc.expand(m, w, w)
    e_loc = e_loc.expand(m, w, w)
    valid = (e_loc - s_loc >= min_length) & (s_loc >= 0) & (e_loc <= seq_len.view(m, 1, 1))
    valid &= ~first.view(m, 1, 1) | (off.view(1, w, 1) == 0)
    valid &= ~last.view(m, 1, 1) | (off.view(1, 1, w) == 0)
    # the current boundaries stay feasible, so the DP never does worse than them
    valid |= (off.view(1, w, 1) == 0) & (off.view(1, 1, w) == 0)
    cs = (s_loc + seq_off.view(m, 1, 1)).reshape(-1)
    cl = (e_loc - s_loc).clamp(min=1).reshape(-1)
    ck = labels.view(m, 1, 1).expand(m, w, w).reshape(-1)
    vflat = valid.reshape(-1)
    cost = torch.full((cs.numel(),), float("inf"), dtype=data.dtype)
    idx = torch.nonzero(vflat).squeeze(1)
    dmax = int(cl.max()) if cl.numel() else 1
    step = max(1, chunk // max(1, dmax * data.shape[1]))
    for c0 in range(0, idx.numel(), step):  # memory chunks, not a per-segment loop
        sel = idx[c0 : c0 + step]
        cost[sel] = warped_residuals(data, cs[sel], cl[sel], ck[sel], means, mean_lengths)
    cost = cost.view(m, w, w)
    out: list[list[IndexSegment]] = []
    pos = 0
    for i, segs in enumerate(segments):
        n = len(segs)
        c = cost[pos : pos + n]
        pos += n
        # V[b]: best cost with the current segment's start at offset b
        v = torch.full((w,), float("inf"), dtype=data.dtype)
        v[window] = 0.0
        back = torch.zeros(n, w, dtype=torch.long)
        for j in range(n):  # the DP chain along the sequence
            tot = v.view(w, 1) + c[j]
            v, back[j] = tot.min(dim=0)
        bo = [window]
        for j in range(n - 1, 0, -1):
            bo.append(int(back[j, bo[-1]]))
        bo.reverse()  # end offsets of segments 0..n-2 (= start offsets of 1..n-1)
        bounds = [0] + [segs[j][1] + bo[j] - window for j in range(n - 1)] + [lens_t[i]]
        out.append([(bounds[j], bounds[j + 1], segs[j][2]) for j in range(n)])
    return out
