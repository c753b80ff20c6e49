"""Segmental K-means refinement in the continuous domain (Sec. 3.3).

After the word instances (:mod:`torchballet.learn.instances`),
:func:`refine_segments` runs segmental K-means on the joint-angle curves,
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

import torch

from torchballet._warp import interp_rows
from torchballet.errors import ConfigError

__all__ = [
    "RefineResult",
    "resample_segments",
    "primitive_means",
    "warped_residuals",
    "segment_energy",
    "refine_segments",
]

#: A segment of one sequence: ``(start, end_exclusive, primitive_index)``.
IndexSegment = tuple[int, int, int]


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
    out = interp_rows(data, pos, upper)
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
    warped = interp_rows(flat_means, pos, upper)  # (M, dmax, J)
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
