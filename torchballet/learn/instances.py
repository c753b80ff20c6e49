"""Word instances and static primitives: the first frame segmentation.

The step of the paper's Section 3 between the MDL vocabulary and segmental
K-means (:mod:`torchballet.learn.refine`): :func:`initial_segments` turns the word
parses of the symbol sentences into a frame segmentation.  Every word instance
covers the frames of its letters' runs; a run at a word boundary that lasts
longer than ``static_min_s`` seconds is cut out as an instance of a static
primitive ``"static:<symbol>"`` (a held pose).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

from torchballet.errors import ShapeError
from torchballet.learn.refine import IndexSegment

__all__ = ["InitialSegmentation", "initial_segments"]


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
