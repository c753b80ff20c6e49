"""Scores of a temporal segmentation against true labels.

* :func:`boundary_scores`: boundary precision, recall and F1 with a one-to-one
  matching (Hungarian), a predicted boundary matching a true one within
  ``+-tolerance`` frames or inside the true boundary's label window ``[lo, hi]``;
  :func:`pool_scores` pools them over sequences;
* :func:`frame_accuracy`: the share of frames whose predicted cluster, mapped one
  to one onto the true labels by the Hungarian algorithm on the confusion matrix
  (:func:`scipy.optimize.linear_sum_assignment`), equals the true label (how HACA,
  Zhou et al. TPAMI 2013, reports temporal clustering);
* :func:`boundaries_of` and :func:`frame_labels`: a segmentation's boundaries and
  per-frame labels.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from torchballet.errors import ShapeError

__all__ = ["boundaries_of", "boundary_scores", "frame_accuracy", "frame_labels", "pool_scores"]


def boundaries_of(segments: Sequence[tuple[int, int, Any]]) -> list[int]:
    """Interior boundaries of a segmentation (start frames of all segments but the first).

    Args:
        segments: ``(start, end, label)`` in order.

    Returns:
        The boundary frames.

    Example:
        >>> boundaries_of([(0, 5, "a"), (5, 9, "b"), (9, 12, "a")])
        [5, 9]
    """
    return [int(s) for s, _, _ in list(segments)[1:]]


def frame_labels(segments: Sequence[tuple[int, int, Any]], n_frames: int) -> list[Any]:
    """Per-frame label from ``(start, end, label)`` segments (``None`` where uncovered).

    Example:
        >>> frame_labels([(0, 2, "a"), (2, 3, "b")], 3)
        ['a', 'a', 'b']
    """
    out: list[Any] = [None] * n_frames
    for s, e, lab in segments:
        out[max(0, int(s)) : min(int(e), n_frames)] = [lab] * (
            min(int(e), n_frames) - max(0, int(s))
        )
    return out


def boundary_scores(
    predicted: Sequence[int],
    true: Sequence[int],
    *,
    tolerance: int | None = 5,
    windows: Sequence[tuple[int, int]] | None = None,
) -> dict[str, float]:
    """Boundary precision, recall and F1 with a one-to-one matching.

    A predicted boundary ``p`` may match a true boundary ``b`` when
    ``|p - b| <= tolerance`` or, with ``windows``, when ``lo <= p <= hi`` for the
    true boundary's window; the matching maximises the number of matches, then
    minimises the total distance (Hungarian algorithm).

    Args:
        predicted: predicted boundary frames.
        true: true boundary frames.
        tolerance: frames either side (ignored when ``windows`` is given).
        windows: per true boundary its inclusive ``(lo, hi)`` frame window.

    Returns:
        ``{"precision", "recall", "f1", "matched", "n_pred", "n_true"}``; with no
        predicted (true) boundary the precision (recall) is 0.

    Raises:
        ShapeError: ``windows`` does not give one window per true boundary.

    Example:
        >>> s = boundary_scores([10, 31, 50], [12, 30], tolerance=2)
        >>> s["precision"], s["recall"]
        (0.6666666666666666, 1.0)
    """
    from scipy.optimize import linear_sum_assignment

    p = np.asarray(list(predicted), dtype=np.float64).reshape(-1)
    b = np.asarray(list(true), dtype=np.float64).reshape(-1)
    w = None
    if windows is not None:
        w = np.asarray(list(windows), dtype=np.float64).reshape(-1, 2)
        if w.shape[0] != b.size:
            raise ShapeError(
                f"windows must give one (lo, hi) per true boundary: {b.size}, got {w.shape[0]}"
            )
    matched = 0
    if p.size and b.size:
        dist = np.abs(p[:, None] - b[None, :])
        if w is not None:
            ok = (p[:, None] >= w[None, :, 0]) & (p[:, None] <= w[None, :, 1])
        else:
            ok = dist <= (tolerance if tolerance is not None else 0)
        # a match is worth more than any total distance: 1 + d / (max d + 1) < 2
        cost = np.where(ok, dist / (dist.max() + 1.0), 2.0 * (p.size + b.size))
        rows, cols = linear_sum_assignment(cost)
        matched = int(ok[rows, cols].sum())
    prec = matched / p.size if p.size else 0.0
    rec = matched / b.size if b.size else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return {
        "precision": prec,
        "recall": rec,
        "f1": f1,
        "matched": float(matched),
        "n_pred": float(p.size),
        "n_true": float(b.size),
    }


def pool_scores(scores: Sequence[dict[str, float]]) -> dict[str, float]:
    """Pool :func:`boundary_scores` results (micro average over all boundaries).

    Example:
        >>> a = boundary_scores([1], [1]); b = boundary_scores([19], [4])
        >>> pool_scores([a, b])["f1"]
        0.5
    """
    m = sum(s["matched"] for s in scores)
    n_p = sum(s["n_pred"] for s in scores)
    n_t = sum(s["n_true"] for s in scores)
    prec, rec = (m / n_p if n_p else 0.0), (m / n_t if n_t else 0.0)
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"precision": prec, "recall": rec, "f1": f1, "matched": m, "n_pred": n_p, "n_true": n_t}


def frame_accuracy(predicted: Sequence[Sequence[Any]], true: Sequence[Sequence[Any]]) -> float:
    """Frame accuracy after the best one-to-one map of predicted clusters to true labels.

    Args:
        predicted: per sequence the predicted cluster of every frame (any hashable).
        true: per sequence the true label of every frame (same lengths).

    Returns:
        Fraction of frames whose mapped cluster equals the true label (Hungarian
        matching on the pooled confusion matrix; clusters left unmatched count
        wrong, so over-segmenting into many clusters is not rewarded).

    Raises:
        ShapeError: the sequences or their lengths differ.

    Example:
        >>> frame_accuracy([[0, 0, 1, 1, 2]], [["w", "w", "j", "j", "j"]])
        0.8
    """
    from scipy.optimize import linear_sum_assignment

    if len(predicted) != len(true):
        raise ShapeError(f"{len(predicted)} predicted sequences but {len(true)} true ones")
    for i, (a, b) in enumerate(zip(predicted, true)):
        if len(a) != len(b):
            raise ShapeError(f"sequence {i}: {len(a)} predicted frames but {len(b)} true ones")
    pk = [x for seq in predicted for x in seq]
    tk = [x for seq in true for x in seq]
    if not pk:
        return 0.0
    p_index = {v: i for i, v in enumerate(dict.fromkeys(pk))}
    t_index = {v: i for i, v in enumerate(dict.fromkeys(tk))}
    conf = np.zeros((len(p_index), len(t_index)))
    np.add.at(conf, ([p_index[x] for x in pk], [t_index[x] for x in tk]), 1.0)
    rows, cols = linear_sum_assignment(-conf)
    return float(conf[rows, cols].sum() / len(pk))
