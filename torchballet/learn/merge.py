"""Merging primitives that the energy of eq. (1) says are one.

Segmental K-means (:func:`~torchballet.learn.refine.refine_segments`) moves
boundaries but never changes the number of primitives ``K``: every word (or every
pair of held poses with ``group_moves``) the vocabulary stage produced stays its own
primitive, even when two of them are the same move reached from near-identical
poses. On real mocap that over-fragments the model (one or two instances per
primitive).

:func:`merge_primitives` is the missing step of the same objective,

``E = alpha * sum_k L_k + beta * M + sum_i ||x_i - warp(m_{k_i}, |x_i|)||^2``:

merging primitives ``i`` and ``j`` (same kind) replaces their two mean trajectories
by one (``L`` the median duration of the pooled instances, the mean their resampled
average, a static pose the average of all their frames), so

``dE(i, j) = alpha * (L_ij - L_i - L_j) + R_ij - R_i - R_j``

with ``R`` the summed warped residuals of the instances. ``L`` counts the mean
frames a primitive stores: ``L_k`` for a move, one for a held pose (its mean is a
single pose repeated), so a hold is not priced by how long it is held. The merge is exact
bookkeeping of ``E``, not a distance threshold: the greedy search takes the most
negative ``dE`` of all same-kind pairs, merges, recomputes, and stops when no merge
lowers ``E``. All pairs are evaluated at once (every pair's pooled instances are
resampled and scored in one batch); the only Python loop is over accepted merges.

The weight ``alpha`` is the price of one frame of a mean trajectory in squared
radians. :func:`mdl_alpha` gives the price a two-part description length assigns to
it: a Gaussian residual of variance ``sigma^2`` per angle makes ``E / (2 sigma^2)``
a code length in nats, and coding the ``J`` numbers of a mean frame to the
precision the data support costs ``(J / 2) log N`` nats (BIC), i.e.
``alpha = J sigma^2 log N`` in the units of ``E``; ``sigma^2`` is the unbiased
residual variance of the segmentation before merging, so the criterion has no free
constant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torchballet.errors import ConfigError
from torchballet.learn.refine import (
    IndexSegment,
    _flatten,
    check_segments,
    primitive_means,
    warped_residuals,
)

__all__ = ["MergeResult", "merge_deltas", "merge_primitives", "mdl_alpha"]


@dataclass(frozen=True)
class MergeResult:
    """Result of :func:`merge_primitives`.

    Attributes:
        segments: per sequence ``(start, end, k)`` with ``k`` in ``[0, K')``, same
            boundaries as given except that consecutive instances of one merged
            static pose are joined into one hold.
        groups: per new primitive the old indices it pools: its representative
            (the member with the most frames) first, then the others ascending. New
            indices follow the smallest old member.
        mapping: per old primitive its new index, length ``K`` (``-1`` for an old
            primitive without instances).
        energies: ``E`` before the first merge and after every accepted merge;
            strictly decreasing.
        alpha: the ``alpha`` the energy used.
    """

    segments: list[list[IndexSegment]]
    groups: list[list[int]]
    mapping: list[int]
    energies: list[float]
    alpha: float

    @property
    def n_merges(self) -> int:
        """Number of accepted merges."""
        return len(self.energies) - 1


def _inputs(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
    static: Sequence[bool],
) -> tuple[torch.Tensor, list[int], torch.Tensor]:
    """Checked inputs: all frames ``(N, J)`` float64, sequence offsets, static flags ``(K,)``."""
    if len(static) != n_primitives:
        raise ConfigError(
            f"static needs {n_primitives} flags (one per primitive), got {len(static)}"
        )
    check_segments(sequences, segments, n_primitives)
    data = torch.cat([x.to(torch.float64) for x in sequences])
    return data, _offsets(sequences), torch.tensor([bool(v) for v in static])


def _median_lengths(
    lengths: torch.Tensor, groups: torch.Tensor, n_groups: int, min_length: int
) -> torch.Tensor:
    """``L_g``: the lower median duration per group (as ``refine``), ``min_length`` if empty."""
    key = groups * (int(lengths.max()) + 1) + lengths
    srt = lengths[torch.argsort(key)]
    counts = torch.bincount(groups, minlength=n_groups)
    first = torch.cumsum(counts, 0) - counts
    mid = (first + (counts - 1).clamp(min=0) // 2).clamp(max=max(0, srt.numel() - 1))
    med = torch.where(counts > 0, srt[mid], torch.full_like(counts, min_length))
    return med.clamp(min=min_length)


def _group_costs(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    groups: torch.Tensor,
    n_groups: int,
    static: torch.Tensor,
    alpha: float,
    min_length: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per group ``alpha * L_g + R_g`` and ``L_g``, one mean per group, shape ``(G,)``."""
    ml = _median_lengths(lengths, groups, n_groups, min_length)
    means = primitive_means(data, starts, lengths, groups, ml, static)
    res = warped_residuals(data, starts, lengths, groups, means, ml)
    r = torch.zeros(n_groups, dtype=data.dtype).index_add_(0, groups, res)
    # stored mean frames: L_k for a move, one pose for a hold (its mean is constant)
    stored = torch.where(static, torch.ones_like(ml), ml).to(data.dtype)
    return alpha * stored + r, ml


def _pair_costs(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    pi: torch.Tensor,
    pj: torch.Tensor,
    static: torch.Tensor,
    alpha: float,
    min_length: int,
) -> torch.Tensor:
    """``alpha * L_ij + R_ij`` of every candidate pair ``(pi[p], pj[p])``, shape ``(Q,)``."""
    member = (labels.view(1, -1) == pi.view(-1, 1)) | (labels.view(1, -1) == pj.view(-1, 1))
    q_idx, seg_idx = torch.nonzero(member, as_tuple=True)  # every pair's pooled instances
    n_pairs = int(pi.numel())
    cost, _ = _group_costs(
        data,
        starts[seg_idx],
        lengths[seg_idx],
        q_idx,
        n_pairs,
        static[pi],
        alpha,
        min_length,
    )
    return cost


def merge_deltas(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
    *,
    static: Sequence[bool],
    alpha: float,
    min_length: int = 2,
) -> torch.Tensor:
    """Change of ``E`` (eq. 1) when primitives ``i`` and ``j`` are merged, for all pairs.

    ``beta * M`` does not change (the segments stay), so
    ``dE(i, j) = alpha * (L_ij - L_i - L_j) + R_ij - R_i - R_j``.

    Args:
        sequences: per sequence its joint angles, shape :math:`(T, J)`.
        segments: per sequence ``(start, end, k)`` covering ``[0, T)``.
        n_primitives: ``K``.
        static: per primitive whether it is a held pose; only primitives of the
            same kind are merged.
        alpha: weight of ``sum_k L_k`` in ``E``.
        min_length: shortest mean trajectory ``L`` in frames.

    Returns:
        Symmetric ``dE`` of shape :math:`(K, K)`, ``inf`` on the diagonal, between
        kinds and for primitives without instances.

    Raises:
        ConfigError: on segments that do not tile the sequences or bad labels.
    """
    data, offsets, st = _inputs(sequences, segments, n_primitives, static)
    starts, lengths, labels = _flatten(segments, offsets)
    return _deltas(data, starts, lengths, labels, n_primitives, st, alpha, min_length)


def _deltas(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    k: int,
    static: torch.Tensor,
    alpha: float,
    min_length: int,
    rows: torch.Tensor | None = None,
    out: torch.Tensor | None = None,
) -> torch.Tensor:
    """``dE`` matrix :math:`(K, K)`; with ``rows`` only the pairs touching them are redone."""
    own, _ = _group_costs(data, starts, lengths, labels, k, static, alpha, min_length)
    used = torch.bincount(labels, minlength=k) > 0
    ok = (static.view(-1, 1) == static.view(1, -1)) & used.view(-1, 1) & used.view(1, -1)
    ok.fill_diagonal_(False)
    if out is None or rows is None:
        out = torch.full((k, k), math.inf, dtype=data.dtype)
        ok = torch.triu(ok, diagonal=1)
    else:
        out = out.clone()
        out[~used] = math.inf
        out[:, ~used] = math.inf
        sel = torch.zeros(k, dtype=torch.bool)
        sel[rows] = True
        out[sel] = math.inf
        out[:, sel] = math.inf
        ok = ok & sel.view(-1, 1)  # each touched pair once, from its touched row
    pi, pj = torch.nonzero(ok, as_tuple=True)
    if pi.numel():
        pair = _pair_costs(data, starts, lengths, labels, pi, pj, static, alpha, min_length)
        d = pair - own[pi] - own[pj]
        out[pi, pj] = d
        out[pj, pi] = d
    return out


def _offsets(sequences: Sequence[torch.Tensor]) -> list[int]:
    offsets = [0]
    for x in list(sequences)[:-1]:
        offsets.append(offsets[-1] + int(x.shape[0]))
    return offsets


def mdl_alpha(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
    *,
    static: Sequence[bool],
    min_length: int = 2,
) -> float:
    """The description-length price of one mean-trajectory frame, ``J sigma^2 log N``.

    ``sigma^2`` is the unbiased residual variance per angle of the given
    segmentation: the summed warped residuals over ``N J - p`` degrees of freedom,
    ``N`` the number of frames and ``p = J * (sum of stored mean frames)`` (``L_k``
    per move, one pose per hold), so a move seen once, which its own mean fits
    exactly, does not pull ``sigma^2`` down. With Gaussian residuals
    ``E / (2 sigma^2)`` is the code length of the data in nats, and BIC prices each
    of a mean frame's ``J`` numbers at ``(1 / 2) log N`` nats. Measure it on the
    segmentation before any merge: re-measuring after merges would let the residual
    a merge adds raise the price of keeping primitives apart.

    Args:
        sequences: per sequence its joint angles, shape :math:`(T, J)`.
        segments: per sequence ``(start, end, k)`` covering ``[0, T)``.
        n_primitives: ``K``.
        static: per primitive whether it is a held pose.
        min_length: shortest mean trajectory ``L`` in frames.

    Returns:
        ``alpha`` in squared radians per mean frame.

    Raises:
        ConfigError: on segments that do not tile the sequences or bad labels.
    """
    data, offsets, st = _inputs(sequences, segments, n_primitives, static)
    starts, lengths, labels = _flatten(segments, offsets)
    cost, ml = _group_costs(data, starts, lengths, labels, n_primitives, st, 0.0, min_length)
    used = torch.bincount(labels, minlength=n_primitives) > 0
    n, j = int(data.shape[0]), int(data.shape[1])
    p = j * int(torch.where(st, torch.ones_like(ml), ml)[used].sum())
    sigma2 = max(float(cost.sum()) / max(n * j - p, 1), 1e-12)
    return j * sigma2 * math.log(max(n, 2))


def merge_primitives(
    sequences: Sequence[torch.Tensor],
    segments: Sequence[Sequence[IndexSegment]],
    n_primitives: int,
    *,
    static: Sequence[bool],
    alpha: float,
    beta: float = 0.0,
    min_length: int = 2,
    max_merges: int | None = None,
) -> MergeResult:
    """Greedily merge same-kind primitives while that lowers ``E`` (eq. 1).

    Each step evaluates :func:`merge_deltas` for all pairs, merges the pair with the
    most negative ``dE`` and relabels its instances; consecutive instances of one
    static primitive then become one hold when that lowers ``E`` too (``beta`` per
    segment saved). Stops when no merge lowers ``E``.

    Args:
        sequences: per sequence its joint angles, shape :math:`(T, J)`.
        segments: per sequence ``(start, end, k)`` covering ``[0, T)``.
        n_primitives: ``K``.
        static: per primitive whether it is a held pose (``K`` flags).
        alpha: weight of ``sum_k L_k`` in ``E``; :func:`mdl_alpha` gives a value
            from the data.
        beta: weight of the number of segments ``M`` in ``E``.
        min_length: shortest mean trajectory ``L`` in frames.
        max_merges: stop after this many merges (``None``: no limit).

    Returns:
        The relabelled segmentation, the groups and the energy trace.

    Raises:
        ConfigError: on segments that do not tile the sequences, bad labels or a
            negative ``alpha`` / ``beta``.

    Example:
        >>> x = torch.zeros(40, 4)
        >>> x[20:] = 1.0
        >>> segs = [[(0, 10, 0), (10, 20, 1), (20, 40, 2)]]
        >>> r = merge_primitives([x], segs, 3, static=[True] * 3, alpha=0.1, beta=0.1)
        >>> r.groups, r.segments
        ([[0, 1], [2]], [[(0, 20, 0), (20, 40, 1)]])
    """
    if alpha < 0 or beta < 0 or min_length < 1:
        raise ConfigError(
            f"alpha >= 0, beta >= 0 and min_length >= 1 needed, got {alpha}, {beta}, {min_length}"
        )
    data, offsets, st = _inputs(sequences, segments, n_primitives, static)

    def energy_of(segs: Sequence[Sequence[IndexSegment]]) -> float:
        return _energy(data, *_flatten(segs, offsets), n_primitives, st, alpha, beta, min_length)

    cur = [list(s) for s in segments]
    starts, lengths, labels = _flatten(cur, offsets)
    energy = energy_of(cur)
    energies = [energy]
    limit = n_primitives if max_merges is None else max_merges
    d = _deltas(data, starts, lengths, labels, n_primitives, st, alpha, min_length)
    root = list(range(n_primitives))  # current label of every old primitive
    while len(energies) - 1 < limit:
        best = int(d.argmin())
        i, j = divmod(best, n_primitives)
        if not float(d[i, j]) < 0:
            break
        keep, drop = min(i, j), max(i, j)
        root = [keep if r == drop else r for r in root]
        new = [[(s, e, keep if k == drop else k) for s, e, k in segs] for segs in cur]
        if bool(st[keep]):
            fused = [_fuse(segs, keep) for segs in new]
            if energy_of(fused) <= energy_of(new):
                new = fused
        starts, lengths, labels = _flatten(new, offsets)
        e_new = energy_of(new)
        assert e_new < energy + 1e-9 * max(1.0, abs(energy)), (e_new, energy)
        cur, energy = new, e_new
        energies.append(energy)
        # only pairs with the merged primitive change (its mean and instances did)
        d = _deltas(
            data,
            starts,
            lengths,
            labels,
            n_primitives,
            st,
            alpha,
            min_length,
            rows=torch.tensor([keep]),
            out=d,
        )
    # compact labels; a group's representative is its member with the most frames
    orig_frames = torch.zeros(n_primitives, dtype=torch.long)
    _, l0, lab0 = _flatten(segments, offsets)
    orig_frames.index_add_(0, lab0, l0)
    members: dict[int, list[int]] = {}
    for o in sorted(set(lab0.tolist())):
        members.setdefault(root[o], []).append(o)
    ordered = sorted(members)  # new index order follows the smallest old member
    mapping = [-1] * n_primitives
    groups: list[list[int]] = []
    for g, r in enumerate(ordered):
        rep = max(members[r], key=lambda o: (int(orig_frames[o]), -o))
        groups.append([rep] + [o for o in members[r] if o != rep])
        for o in members[r]:
            mapping[o] = g
    relabel = {r: g for g, r in enumerate(ordered)}
    out = [[(s, e, relabel[k]) for s, e, k in segs] for segs in cur]
    return MergeResult(
        segments=out, groups=groups, mapping=mapping, energies=energies, alpha=float(alpha)
    )


def _fuse(segs: list[IndexSegment], k: int) -> list[IndexSegment]:
    """Join consecutive segments labelled ``k`` (one held pose split in two)."""
    out: list[IndexSegment] = []
    for s, e, lab in segs:
        if out and lab == k and out[-1][2] == k:
            out[-1] = (out[-1][0], e, k)
        else:
            out.append((s, e, lab))
    return out


def _energy(
    data: torch.Tensor,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    labels: torch.Tensor,
    k: int,
    static: torch.Tensor,
    alpha: float,
    beta: float,
    min_length: int,
) -> float:
    """``E`` of eq. (1) summed over the primitives that have instances."""
    cost, _ = _group_costs(data, starts, lengths, labels, k, static, alpha, min_length)
    used = torch.bincount(labels, minlength=k) > 0
    return float(cost[used].sum()) + beta * int(starts.numel())
