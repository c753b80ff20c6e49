"""Poses to symbols: fuzzy C-means, merging to a uniform resolution, anti-chatter.

Fuzzy C-means and the merging (stages 1 and 2) live in :mod:`torchballet.learn.fcm`
and are re-exported here; this module holds the anti-chatter and :func:`symbolize`.

The first step of learning (Zhao, Wang & Shum, Sec. 3.1): every frame's joint
angles are quantised into one of a few pose *symbols*, so that a mocap sequence
becomes a *sentence* over an alphabet of about 21 letters.

Method, in three stages:

1. **Fuzzy C-means** (:func:`fuzzy_cmeans`) over all frames with more clusters
   than wanted, and
2. **merging** (:func:`merge_clusters`) the closest pair until ``n_symbols`` remain:
   both described in :mod:`torchballet.learn.fcm`.
3. **Anti-chatter** (:func:`smooth_labels`): a pose held near a boundary between
   two clusters, plus mocap noise, would flip between them ("pdpdpd") and break
   repeated words.  Two rules fix that:

   * *hysteresis* on the fuzzy memberships: the label of frame ``t`` switches from
     the current symbol ``a`` to the best symbol ``b`` only when
     ``u_tb > u_ta + margin``;
   * *minimum dwell*: a run shorter than ``min_dwell`` frames is absorbed into the
     neighbouring run whose symbol has the larger mean membership over the short
     run's frames (shortest run first, repeated until every run is long enough or
     the sequence is a single run);
   * *oscillation collapse*: consecutive runs alternating between two symbols
     ``a b a b ...`` are merged into one run when every one of them is ambiguous,
     i.e. over the run the mean membership of the partner symbol is at least
     ``chatter_ratio`` times that of the run's own symbol (the pose never gets
     near either centre).  A real back-and-forth move reaches the centres, so its
     runs are not ambiguous and it keeps its letters.  The merged run takes the
     symbol with the larger total membership.

Letters: symbol ``i`` is ``SYMBOLS[i]`` with ``SYMBOLS = "a..zA..Z0..9"`` (62 at
most).  Symbols are numbered by their first appearance in the sequences, so the
first sequence starts with ``"a"``.
"""

from __future__ import annotations

import string
from dataclasses import dataclass, field

import torch

from torchballet._checks import check_sequences
from torchballet.errors import ConfigError, ValueRangeError
from torchballet.learn.fcm import (
    FCMResult,
    fcm_init,
    fcm_memberships,
    fuzzy_cmeans,
    merge_clusters,
)

__all__ = [
    "SYMBOLS",
    "FCMResult",
    "Symbolization",
    "fcm_init",
    "fuzzy_cmeans",
    "fcm_memberships",
    "merge_clusters",
    "smooth_labels",
    "labels_to_runs",
    "symbolize",
]

#: The letters used for symbols: symbol ``i`` is ``SYMBOLS[i]``.
SYMBOLS: str = string.ascii_lowercase + string.ascii_uppercase + string.digits


@dataclass(frozen=True)
class Symbolization:
    """Result of :func:`symbolize`.

    Attributes:
        centers: the ``C`` final symbol centres, shape :math:`(C, J)`.
        labels: per sequence the symbol of every frame after anti-chatter, long
            tensors of shape :math:`(T,)`.
        sentences: per sequence its sentence, repeats collapsed; symbol ``i`` is
            the letter ``SYMBOLS[i]``.
        runs: per sequence one ``(start, end_exclusive, symbol)`` per letter of
            its sentence.
        memberships: per sequence the fuzzy memberships of its frames in the final
            symbols, shape :math:`(T, C)`.
        hold_symbols: the hold symbols (indices into ``centers``), sorted; empty
            without ``hold_speed``.
    """

    centers: torch.Tensor
    labels: list[torch.Tensor]
    sentences: list[str]
    runs: list[list[tuple[int, int, int]]]
    memberships: list[torch.Tensor] = field(default_factory=list)
    hold_symbols: list[int] = field(default_factory=list)


def labels_to_runs(labels: torch.Tensor) -> list[tuple[int, int, int]]:
    """Runs of equal labels.

    Args:
        labels: symbol per frame, long tensor of shape :math:`(T,)`.

    Returns:
        One ``(start, end_exclusive, symbol)`` per maximal run.
    """
    seq = labels.tolist()
    runs: list[tuple[int, int, int]] = []
    start = 0
    for t in range(1, len(seq) + 1):
        if t == len(seq) or seq[t] != seq[start]:
            runs.append((start, t, int(seq[start])))
            start = t
    return runs


def _coalesce(runs: list[list[int]]) -> list[list[int]]:
    merged: list[list[int]] = []
    for r in runs:
        if merged and merged[-1][2] == r[2]:
            merged[-1][1] = r[1]
        else:
            merged.append(list(r))
    return merged


def _collapse_oscillation(u: torch.Tensor, runs: list[list[int]], ratio: float) -> list[list[int]]:
    """Merge chains of ambiguous runs alternating between two symbols."""
    out: list[list[int]] = []
    i = 0
    n = len(runs)
    while i < n:
        if i + 1 < n:
            a, b = runs[i][2], runs[i + 1][2]
            j = i + 1
            while j + 1 < n and runs[j + 1][2] == runs[j - 1][2]:
                j += 1
            # Longest prefix of the alternating chain [i, j] of ambiguous runs.
            k = i
            while k <= j:
                s, e, own = runs[k]
                other = b if own == a else a
                if float(u[s:e, other].mean()) < ratio * float(u[s:e, own].mean()):
                    break
                k += 1
            if k - i >= 2:
                s, e = runs[i][0], runs[k - 1][1]
                sym = a if float(u[s:e, a].sum()) >= float(u[s:e, b].sum()) else b
                out.append([s, e, sym])
                i = k
                continue
        out.append(list(runs[i]))
        i += 1
    return _coalesce(out)


def smooth_labels(
    memberships: torch.Tensor,
    *,
    margin: float = 0.1,
    min_dwell: int = 3,
    chatter_ratio: float | None = 0.5,
) -> torch.Tensor:
    """Anti-chatter labelling of one sequence: hysteresis, minimum dwell, collapse.

    Args:
        memberships: fuzzy memberships of the frames, shape :math:`(T, C)`.
        margin: the label switches from ``a`` to ``b`` only when
            ``u_tb > u_ta + margin``.
        min_dwell: runs shorter than this many frames are absorbed into the
            neighbour with the larger mean membership over the run.
        chatter_ratio: ambiguity threshold of the oscillation collapse (module
            docstring); ``None`` disables it.

    Returns:
        Labels, long tensor of shape :math:`(T,)`.
    """
    u = memberships.to(torch.float64)
    T = u.shape[0]
    best = torch.argmax(u, dim=1).tolist()
    rows = u.tolist()
    labels = [0] * T
    cur = best[0]
    for t in range(T):  # loop over frames (time)
        b = best[t]
        if b != cur and rows[t][b] > rows[t][cur] + margin:
            cur = b
        labels[t] = cur
    runs = [list(r) for r in labels_to_runs(torch.tensor(labels, dtype=torch.long))]
    # Minimum dwell: absorb the shortest too-short run into its better neighbour.
    while len(runs) > 1:
        lengths = [r[1] - r[0] for r in runs]
        k = min(range(len(runs)), key=lambda i: (lengths[i], i))
        if lengths[k] >= min_dwell:
            break
        s, e, _ = runs[k]
        cands = [i for i in (k - 1, k + 1) if 0 <= i < len(runs)]
        score = {i: float(u[s:e, runs[i][2]].mean()) for i in cands}
        tgt = max(cands, key=lambda i: (score[i], -i))
        if tgt < k:
            runs[tgt][1] = e
        else:
            runs[tgt][0] = s
        del runs[k]
        merged: list[list[int]] = []
        for r in runs:  # coalesce neighbours that now share a symbol
            if merged and merged[-1][2] == r[2]:
                merged[-1][1] = r[1]
            else:
                merged.append(r)
        runs = merged
    if chatter_ratio is not None:
        runs = _collapse_oscillation(u, runs, chatter_ratio)
    out = torch.empty(T, dtype=torch.long)
    for s, e, sym in runs:
        out[s:e] = sym
    return out


def _find_holds(seqs: list[torch.Tensor], hold_speed: float, hold_min: int) -> list[torch.Tensor]:
    """Per sequence a hold index per frame (``-1`` moving): slow runs of ``hold_min``+."""
    from torchballet.learn.instances import _speed  # one smoothed speed for holds

    speeds = [_speed(x) for x in seqs]
    peak = float(torch.quantile(torch.cat(speeds), 0.95))
    out = []
    n = 0
    for v in speeds:
        ids = torch.full((v.shape[0],), -1, dtype=torch.long)
        for a, b, slow in labels_to_runs((v < hold_speed * peak).long()):
            if slow and b - a >= hold_min:
                ids[a:b] = n
                n += 1
        out.append(ids)
    return out


def _hold_symbols(
    seqs: list[torch.Tensor],
    holds: list[torch.Tensor],
    raw: list[torch.Tensor],
    u_parts: list[torch.Tensor],
    centers: torch.Tensor,
    distance: float,
    min_dwell: int,
    approach: float,
) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
    """Give held runs their hold symbols ``n_fcm + h``; absorb the slivers between.

    A moving run next to a hold whose FCM centre lies within ``approach`` of the
    hold's pose (the slow start or end of a move, the same letter for every move
    that leaves or reaches the pose) joins the hold too.
    """
    n_fcm = int(centers.shape[0])
    runs = []  # (length, sequence, start, end, mean pose)
    for i, (x, ids) in enumerate(zip(seqs, holds)):
        for a, b, h in labels_to_runs(ids):
            if h >= 0:
                runs.append((b - a, i, a, b, x[a:b].to(torch.float64).mean(0)))
    runs.sort(key=lambda r: (-r[0], r[1], r[2]))
    poses: list[torch.Tensor] = []
    weight: list[float] = []
    labels = [lab.clone() for lab in raw]
    for n, i, a, b, pose in runs:  # leader clustering, longest holds first
        d = torch.stack([(pose - p).norm() for p in poses]) if poses else None
        k = int(torch.argmin(d)) if d is not None else -1
        if d is None or float(d[k]) > distance:
            poses.append(pose.clone())
            weight.append(float(n))
            k = len(poses) - 1
        else:
            poses[k] = (weight[k] * poses[k] + n * pose) / (weight[k] + n)
            weight[k] += n
        labels[i][a:b] = n_fcm + k
    n_hold = len(poses)
    c64 = centers.to(torch.float64)
    out_u = []
    for i, lab in enumerate(labels):
        rs = [list(r) for r in labels_to_runs(lab)]
        changed = True
        while changed:  # slivers, and a move's letters at the pose, join the hold
            changed = False
            for j, (a, b, sym) in enumerate(rs):
                if sym >= n_fcm:
                    continue
                nb = [q for q in (j - 1, j + 1) if 0 <= q < len(rs) and rs[q][2] >= n_fcm]
                near = [
                    q for q in nb if float((c64[sym] - poses[rs[q][2] - n_fcm]).norm()) < approach
                ]
                pick = nb[:1] if b - a < min_dwell else near[:1]
                if pick:
                    rs[j][2] = rs[pick[0]][2]
                    rs = _coalesce(rs)
                    changed = True
                    break
        for a, b, sym in rs:
            lab[a:b] = sym
        u = torch.cat([u_parts[i], torch.zeros(lab.shape[0], n_hold, dtype=u_parts[i].dtype)], 1)
        is_hold = lab >= n_fcm
        u[is_hold] = 0.0
        u[is_hold, lab[is_hold]] = 1.0
        out_u.append(u)
    pose_t = torch.stack(poses) if poses else torch.zeros(0, seqs[0].shape[1], dtype=torch.float64)
    return pose_t, labels, out_u


def symbolize(
    sequences: list[torch.Tensor],
    *,
    n_clusters: int = 30,
    n_symbols: int = 21,
    min_dwell: int = 3,
    margin: float = 0.1,
    chatter_ratio: float | None = 0.5,
    m: float = 2.0,
    merge_distance: float | None = None,
    refine_iter: int = 20,
    generator: torch.Generator | None = None,
    hold_speed: float = 0.0,
    hold_min: int = 4,
    hold_distance: float = 0.3,
    approach_distance: float = 0.45,
) -> Symbolization:
    """Quantise pose sequences into symbol sentences (FCM, merging, anti-chatter).

    With ``hold_speed > 0`` held poses get symbols of their own (*hold symbols*):
    a run of at least ``hold_min`` frames whose smoothed speed stays below
    ``hold_speed`` times the 95th percentile speed is a hold; holds whose mean
    poses lie within ``hold_distance`` of a hold symbol's pose share it (leader
    clustering, longest holds first), so every held pose is one letter however
    its jitter falls between FCM centres, and a move's letters never include the
    letter of the pose it starts from (which would make that pose's one-letter
    word a substring of every move word); the moving frames next to a hold that
    stay near its pose join it (``approach_distance``), so that moves do not share
    their first and last letters with every other move at that pose. FCM then
    clusters the moving frames only, its ``n_symbols`` centres all spent on the
    paths between poses.

    Args:
        sequences: pose sequences, each of shape :math:`(T, J)` (same ``J``).
        n_clusters: number of FCM clusters before merging (reduced to the number of
            frames when there are fewer).
        n_symbols: number of symbols after merging, ``2 <= n_symbols <= 62``.
        min_dwell: minimum run length in frames (see :func:`smooth_labels`); also
            the minimum length of a sequence.
        margin: hysteresis margin on the memberships.
        chatter_ratio: ambiguity threshold of the oscillation collapse (``None``
            disables it).
        m: fuzzifier.
        merge_distance: optional distance above which clusters are not merged (then
            more than ``n_symbols`` may remain, at most 62).
        refine_iter: FCM iterations run from the merged centres (0 to skip). A
            trade-off: refining moves the merged centres onto the data, so a path
            between poses crosses the same symbols every time (without it, 6 of 20
            noisy repeated-path cases in the tests skip a transit symbol), but it also
            re-concentrates centres where frames are dense: on synthetic ballet it
            leaves every held pose two centres closer together than the pose jitter
            (29% of the instances of a move share its most common string with
            refinement, 68% without; ``scripts/study_words.py``).
        generator: randomness for the FCM seeding; ``None`` uses seed 0.
        hold_speed: relative speed below which frames are held (``0``: no hold
            symbols, the paper's single FCM alphabet).
        hold_min: shortest hold in frames.
        hold_distance: holds closer than this (radians, Euclidean over ``J``) share
            a symbol.
        approach_distance: a moving run next to a hold whose FCM centre lies
            this close to the hold's pose joins the hold (the slow start or end
            of a move; the letter every move leaving or reaching that pose would
            share). 0.45 was chosen over 0.3 on synthetic ballet seed 1000 (MDL
            words as primitives: boundary F1 0.82 against 0.67).

    Returns:
        :class:`Symbolization`; with hold symbols, ``centers`` holds the FCM centres
        then the hold poses, and a held frame's membership is 1 in its hold symbol.

    Raises:
        ConfigError: no sequences or invalid options.
        ShapeError: a sequence is not 2-D or the ``J`` differ.
        ValueRangeError: NaN/inf frame (names sequence and frame) or a sequence
            shorter than ``min_dwell`` frames.

    Example:
        >>> seqs = [torch.linspace(0, 1, 40)[:, None].repeat(1, 4)]
        >>> sym = symbolize(seqs, n_clusters=6, n_symbols=3)
        >>> sym.centers.shape, sym.sentences
        (torch.Size([3, 4]), ['abc'])
    """
    if not isinstance(n_symbols, int) or n_symbols < 2:
        raise ConfigError(f"n_symbols must be an int >= 2, got {n_symbols!r}")
    if n_symbols > len(SYMBOLS):
        raise ConfigError(
            f"n_symbols must be <= {len(SYMBOLS)} (letters available), got {n_symbols}"
        )
    if not isinstance(n_clusters, int) or n_clusters < n_symbols:
        raise ConfigError(f"n_clusters must be an int >= n_symbols={n_symbols}, got {n_clusters!r}")
    if not isinstance(min_dwell, int) or min_dwell < 1:
        raise ConfigError(f"min_dwell must be an int >= 1, got {min_dwell!r}")
    if margin < 0:
        raise ConfigError(f"margin must be >= 0, got {margin}")
    if not (hold_speed >= 0 and hold_distance >= 0) or not (
        isinstance(hold_min, int) and hold_min >= 1
    ):
        raise ConfigError(
            f"need hold_speed >= 0, hold_distance >= 0 and an int hold_min >= 1, got "
            f"{hold_speed!r}, {hold_distance!r}, {hold_min!r}"
        )
    seqs = check_sequences(sequences, min_dwell)
    X = torch.cat(seqs, dim=0)
    n_total = X.shape[0]
    if n_total < n_symbols:
        raise ValueRangeError(
            f"the sequences have {n_total} frames in all; at least n_symbols={n_symbols} are needed"
        )
    holds = _find_holds(seqs, hold_speed, hold_min) if hold_speed > 0 else None
    moving = X
    if holds is not None:
        held = torch.cat([h >= 0 for h in holds])
        if int((~held).sum()) >= max(n_symbols, n_clusters // 2):
            moving = X[~held]
    n_fcm = min(n_clusters, moving.shape[0])
    res = fuzzy_cmeans(moving, n_fcm, m=m, generator=generator)
    centers, u = merge_clusters(
        res.centers, res.memberships, n_symbols, m=m, merge_distance=merge_distance
    )
    if centers.shape[0] > len(SYMBOLS):
        centers, u = merge_clusters(centers, u, len(SYMBOLS), m=m)
    if refine_iter > 0:
        ref = fuzzy_cmeans(moving, centers.shape[0], m=m, max_iter=refine_iter, init=centers)
        centers, u = ref.centers, ref.memberships
    if moving is not X:
        u = fcm_memberships(X.to(torch.float64), centers.to(torch.float64), m).to(u.dtype)
    # Split memberships per sequence, label, then renumber symbols by first use.
    sizes = [s.shape[0] for s in seqs]
    u_parts = list(torch.split(u, sizes, dim=0))
    raw = [
        smooth_labels(p, margin=margin, min_dwell=min_dwell, chatter_ratio=chatter_ratio)
        for p in u_parts
    ]
    if holds is not None:
        hold_poses, raw, u_parts = _hold_symbols(
            seqs, holds, raw, u_parts, centers, hold_distance, min_dwell, approach_distance
        )
        if centers.shape[0] + hold_poses.shape[0] > len(SYMBOLS):
            raise ConfigError(
                f"{int(centers.shape[0])} symbols and {int(hold_poses.shape[0])} hold symbols "
                f"exceed the {len(SYMBOLS)} letters; raise hold_distance or lower n_symbols"
            )
        centers = torch.cat([centers, hold_poses.to(centers.dtype)])
    order: list[int] = []
    seen: set[int] = set()
    for lab in raw:
        for r in labels_to_runs(lab):
            if r[2] not in seen:
                seen.add(r[2])
                order.append(r[2])
    order += [k for k in range(centers.shape[0]) if k not in seen]
    perm = torch.tensor(order, dtype=torch.long)
    inv = torch.empty_like(perm)
    inv[perm] = torch.arange(perm.numel())
    centers = centers[perm]
    labels = [inv[lab] for lab in raw]
    u_parts = [p[:, perm] for p in u_parts]
    runs = [labels_to_runs(lab) for lab in labels]
    sentences = ["".join(SYMBOLS[r[2]] for r in rs) for rs in runs]
    n_moving = int(centers.shape[0]) - (int(hold_poses.shape[0]) if holds is not None else 0)
    return Symbolization(
        centers=centers,
        labels=labels,
        sentences=sentences,
        runs=runs,
        memberships=u_parts,
        hold_symbols=sorted(int(inv[k]) for k in range(n_moving, int(centers.shape[0]))),
    )
