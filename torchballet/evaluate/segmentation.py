"""Temporal segmentation scores, human label files and change-point baselines.

How a segmentation of motion is scored here, and against what:

* :func:`boundary_scores`: boundary precision, recall and F1 with a one-to-one
  matching (Hungarian), a predicted boundary matching a true one within
  ``+-tolerance`` frames or inside the true boundary's label window ``[lo, hi]``;
* :func:`frame_accuracy`: the share of frames whose predicted cluster, mapped one
  to one onto the true labels by the Hungarian algorithm on the confusion matrix
  (:func:`scipy.optimize.linear_sum_assignment`), equals the true label (how HACA,
  Zhou et al. TPAMI 2013, reports temporal clustering);
* :func:`read_haca_labels`: the label files of the HACA release (``label a b c``
  per segment after a header line, frames at 120 fps, ``b`` the segment's last
  frame, 1-based, and ``[a, c]`` the window the transition may lie in);
* :func:`arm_features` and :func:`ruptures_boundaries`: the peers, the change-point
  library ``ruptures`` (Pelt with an rbf kernel and a fixed penalty; KernelCPD
  told the true number of boundaries) on the sin and cos of the arm angles.

``ruptures`` is an optional dependency (the ``eval`` extra); only
:func:`ruptures_boundaries` needs it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet._checks import check_finite
from torchballet.errors import ConfigError, ParseError, ShapeError

__all__ = [
    "HacaLabels",
    "arm_features",
    "boundaries_of",
    "boundary_scores",
    "evaluate_ballet",
    "evaluate_cmu05",
    "evaluate_cmu86",
    "evaluate_exercises",
    "frame_accuracy",
    "frame_labels",
    "pool_scores",
    "read_haca_labels",
    "ruptures_boundaries",
]

#: Frame rate of the CMU captures and of the HACA label files.
HACA_FPS = 120.0


@dataclass(frozen=True)
class HacaLabels:
    """A human segmentation read from a HACA label file, at a chosen frame rate.

    Attributes:
        segments: ``(start, end, label)`` covering ``[0, n_frames)``, end exclusive.
        boundaries: start frame of every segment but the first (0-based).
        windows: per boundary the inclusive frame window ``(lo, hi)`` in which a
            predicted boundary matches it (the file's ``[a, c]``).
        fps: frame rate of all frame numbers here.
        n_frames: frames of the labelled clip at ``fps``.
    """

    segments: list[tuple[int, int, str]]
    boundaries: list[int]
    windows: list[tuple[int, int]]
    fps: float
    n_frames: int

    def labels(self) -> list[str]:
        """Per-frame label, a list of length ``n_frames``."""
        return frame_labels(self.segments, self.n_frames)


def read_haca_labels(
    path: str | Path,
    *,
    fps: float = HACA_FPS,
    source_fps: float = HACA_FPS,
    n_frames: int | None = None,
) -> HacaLabels:
    r"""Read a HACA label file (``label a b c`` per segment) at frame rate ``fps``.

    The file holds a header line (subject and trial), then one line per segment:
    ``b`` is its last frame (1-based, inclusive), so the next segment starts at
    0-based frame ``b``; a boundary matches inside ``[a, c]``. On the last line
    ``a = b = c`` is the clip's frame count. Frames are converted by ``fps /
    source_fps`` and rounded.

    Args:
        path: the label file.
        fps: frame rate wanted for the result (e.g. 30 for resampled arm angles).
        source_fps: frame rate of the file's frame numbers (CMU: 120).
        n_frames: frames of the clip at ``fps``; the last segment is clipped or
            extended to it (default: the file's last ``b`` converted).

    Returns:
        :class:`HacaLabels`.

    Raises:
        ParseError: a malformed line (names the file and line), no segment, or
            boundaries out of order.
        ConfigError: a non-positive frame rate.

    Example:
        >>> import tempfile, os
        >>> f = tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False)
        >>> _ = f.write("86 01\nwalk 90 100 110\njump 240 240 240\n"); f.close()
        >>> lab = read_haca_labels(f.name, fps=30.0)
        >>> lab.segments, lab.windows
        ([(0, 25, 'walk'), (25, 60, 'jump')], [(22, 28)])
        >>> os.unlink(f.name)
    """
    if not (fps > 0 and source_fps > 0):
        raise ConfigError(f"frame rates must be positive, got fps={fps}, source_fps={source_fps}")
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ParseError(f"cannot read label file: {exc}", str(p)) from exc
    rows: list[tuple[str, int, int, int]] = []
    for ln, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if ln == 1 or not parts:
            continue  # header "subject trial", blank lines
        if len(parts) != 4:
            raise ParseError(f"expected 'label a b c', got {line.strip()!r}", str(p), ln)
        try:
            a, b, c = (int(x) for x in parts[1:])
        except ValueError:
            raise ParseError(
                f"a, b, c must be integer frames, got {parts[1:]!r}", str(p), ln
            ) from None
        if not a <= b <= c:
            raise ParseError(f"need a <= b <= c, got {a} {b} {c}", str(p), ln)
        if rows and b <= rows[-1][2]:
            raise ParseError(
                f"segment end {b} is not after the previous one ({rows[-1][2]})", str(p), ln
            )
        rows.append((parts[0], a, b, c))
    if not rows:
        raise ParseError("no segment lines after the header", str(p))
    scale = fps / source_fps
    total = round(rows[-1][2] * scale) if n_frames is None else int(n_frames)
    segments: list[tuple[int, int, str]] = []
    windows: list[tuple[int, int]] = []
    start = 0
    for i, (lab, a, b, c) in enumerate(rows):
        end = total if i == len(rows) - 1 else min(round(b * scale), total)
        if end <= start:
            continue
        segments.append((start, end, lab))
        if i < len(rows) - 1:
            windows.append((round(a * scale), round(c * scale)))
        start = end
    bounds = [s for s, _, _ in segments[1:]]
    return HacaLabels(
        segments=segments,
        boundaries=bounds,
        windows=windows[: len(bounds)],
        fps=fps,
        n_frames=total,
    )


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


def arm_features(angles: torch.Tensor) -> np.ndarray:
    """Sin and cos of every arm angle: the change-point features of the baselines.

    Args:
        angles: joint angles, shape :math:`(T, A, J)` or :math:`(T, A J)`, radians.

    Returns:
        float64 array of shape :math:`(T, 2 A J)`: ``[sin, cos]`` of each angle
        (continuous across the wrap at ``+-pi``).

    Raises:
        ShapeError: ``angles`` has fewer than 2 dimensions.
        ValueRangeError: NaN or infinite angles (names the frame).

    Example:
        >>> arm_features(torch.zeros(10, 2, 4)).shape
        (10, 16)
    """
    if not isinstance(angles, torch.Tensor) or angles.dim() < 2:
        raise ShapeError(
            f"angles must be a (T, A, J) tensor, got {getattr(angles, 'shape', type(angles))}"
        )
    check_finite(angles, "angles", frame_dim=0)
    x = angles.detach().to(torch.float64).reshape(angles.shape[0], -1)
    return torch.cat([torch.sin(x), torch.cos(x)], dim=1).numpy()


def ruptures_boundaries(
    features: np.ndarray,
    method: str = "pelt",
    *,
    penalty: float = 10.0,
    n_boundaries: int | None = None,
    kernel: str = "rbf",
    min_size: int = 2,
    jump: int = 1,
) -> list[int]:
    """Change points of ``features`` by the ``ruptures`` library (the peer baseline).

    Args:
        features: per frame a feature vector, shape :math:`(T, F)`.
        method: ``"pelt"`` (``ruptures.Pelt(model=kernel)``, penalised by
            ``penalty``) or ``"kernelcpd"`` (``ruptures.KernelCPD(kernel)`` with
            ``n_boundaries`` change points, dynamic programming).
        penalty: penalty of ``"pelt"`` (ruptures' own scale).
        n_boundaries: number of change points of ``"kernelcpd"`` (required there).
        kernel: cost model / kernel name (``"rbf"``, ``"linear"``, ``"l2"``, ...).
        min_size: shortest segment in frames.
        jump: candidate change points on every ``jump``-th frame.

    Returns:
        The interior boundaries (0-based start frames of the segments after the
        first), increasing.

    Raises:
        ConfigError: unknown ``method``, missing ``n_boundaries``, or ``ruptures``
            not installed (install the ``eval`` extra).
        ShapeError: ``features`` is not 2-D.
    """
    try:
        import ruptures as rpt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError(
            "ruptures is not installed: pip install 'torchballet[eval]' (or ruptures)"
        ) from exc
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2:
        raise ShapeError(f"features must have shape (T, F), got {x.shape}")
    if method == "pelt":
        algo = rpt.Pelt(model=kernel, min_size=min_size, jump=jump).fit(x)
        ends = algo.predict(pen=penalty)
    elif method == "kernelcpd":
        if n_boundaries is None:
            raise ConfigError("method 'kernelcpd' needs n_boundaries (the number of change points)")
        if n_boundaries == 0:
            return []
        algo = rpt.KernelCPD(kernel=kernel, min_size=min_size, jump=jump).fit(x)
        ends = algo.predict(n_bkps=int(n_boundaries))
    else:
        raise ConfigError(f"unknown method {method!r}; valid: ['kernelcpd', 'pelt']")
    return [int(e) for e in ends[:-1]]


# ------------------------------------------------------------------ studies
def _peers(
    angles: torch.Tensor,
    n_true: int,
    windows: Sequence[tuple[int, int]] | None,
    true: list[int],
    tolerance: int | None,
    labels: list[Any] | None,
    penalty: float = 10.0,
) -> dict[str, Any]:
    """Pelt (rbf, ``penalty``) and KernelCPD (rbf, the true count) on sin/cos of the angles."""
    feats = arm_features(angles)
    out: dict[str, Any] = {}
    for name, kw in (
        ("ruptures_pelt_rbf", {"method": "pelt", "penalty": penalty}),
        ("ruptures_kernelcpd_true_count", {"method": "kernelcpd", "n_boundaries": n_true}),
    ):
        b = ruptures_boundaries(feats, **kw)  # type: ignore[arg-type]
        res: dict[str, Any] = boundary_scores(b, true, tolerance=tolerance, windows=windows)
        if labels is not None:
            edges = [0, *b, len(labels)]
            pred = [i for i in range(len(edges) - 1) for _ in range(edges[i + 1] - edges[i])]
            res["frame_accuracy"] = frame_accuracy([pred], [labels])
        out[name] = res
    return out


def evaluate_cmu86(
    cmu: str | Path, *, fps: float = 30.0, options: dict[str, Any] | None = None
) -> dict[str, Any]:
    """CMU 86_01 against its human labels: torchballet's behaviours and primitives, and peers.

    One clip, learned from itself (``fit_clips([clip])``); a boundary matches one to
    one inside its label window ``[a, c]``; frame accuracy after Hungarian matching.

    Args:
        cmu: the folder with ``86.asf``, ``86_01.amc`` and ``86_01_labels.txt``.
        fps: the frame rate the arm angles are resampled to.
        options: :func:`~torchballet.learn.fit_clips` options.

    Returns:
        A plain dict of scores, counts and times.
    """
    import time

    from torchballet.data import load_amc
    from torchballet.learn import fit_clips

    d = Path(cmu)
    clip = load_amc(d / "86.asf", d / "86_01.amc").resample(fps)
    lab = read_haca_labels(d / "86_01_labels.txt", fps=fps, n_frames=clip.n_frames)
    t0 = time.perf_counter()
    model = fit_clips([clip], **(options or {}))
    took = time.perf_counter() - t0
    truth = lab.labels()
    beh = model.behaviour_segments[0] if model.behaviour_segments else [(0, clip.n_frames, "")]
    out: dict[str, Any] = {
        "frames": clip.n_frames,
        "fps": fps,
        "fit_s": took,
        "true_boundaries": len(lab.boundaries),
        "primitives": model.n_primitives,
        "behaviours": boundary_scores(boundaries_of(beh), lab.boundaries, windows=lab.windows),
        "behaviour_segments": [list(s) for s in beh],
    }
    out["behaviours"]["frame_accuracy"] = frame_accuracy(
        [frame_labels(beh, clip.n_frames)], [truth]
    )
    for a, arm in ((0, "right"), (1, "left")):
        segs = model.segments[a]
        out[f"primitives_{arm}"] = boundary_scores(
            boundaries_of(segs), lab.boundaries, windows=lab.windows
        )
        out[f"primitives_{arm}"]["frame_accuracy"] = frame_accuracy(
            [frame_labels(segs, clip.n_frames)], [truth]
        )
    out.update(_peers(clip.angles, len(lab.boundaries), lab.windows, lab.boundaries, None, truth))
    return out


def evaluate_exercises(
    seed: int = 2000,
    n_sequences: int = 4,
    *,
    fps: float = 25.0,
    tolerance: int = 5,
    options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The exercise family (:mod:`torchballet.data.synthetic_moves`), never used for tuning.

    Primitives: boundary P/R/F1 of every arm's training segmentation against the
    true holds and moves within ``+-tolerance`` frames, and the number of
    primitives against the true number of distinct holds and moves. Behaviours:
    each clip's behaviours against its exercises (a boundary matches inside the
    transition between two exercises, or, stricter, inside the rest between
    them), frame accuracy after Hungarian matching, and the peers on each clip
    (transition windows).

    Args:
        seed: seed of :func:`~torchballet.data.synthetic_moves.synthetic_exercises`.
        n_sequences: clips.
        fps: frame rate.
        tolerance: primitive boundary tolerance in frames.
        options: :func:`~torchballet.learn.fit_clips` options.

    Returns:
        A plain dict of scores, counts and times.
    """
    import time

    from torchballet.data.synthetic_moves import synthetic_exercises
    from torchballet.learn import fit_clips

    clips = synthetic_exercises(n_sequences, fps=fps, seed=seed)
    t0 = time.perf_counter()
    model = fit_clips(clips, **(options or {}))
    took = time.perf_counter() - t0
    prim = [
        boundary_scores(
            boundaries_of(model.segments[2 * i + a]),
            boundaries_of(c.segments[a]),
            tolerance=tolerance,
        )
        for i, c in enumerate(clips)
        for a in range(2)
    ]
    true_k = len({lab for c in clips for arm in c.segments for _, _, lab in arm})
    beh, beh_rest, peers, pred, truth = [], [], [], [], []
    for i, c in enumerate(clips):
        segs = model.behaviour_segments[i] if model.behaviour_segments else [(0, c.n_frames, "")]
        tb = boundaries_of(c.behaviours)
        beh.append(boundary_scores(boundaries_of(segs), tb, windows=c.behaviour_windows))
        beh_rest.append(boundary_scores(boundaries_of(segs), tb, windows=c.rest_windows))
        pred.append(frame_labels(segs, c.n_frames))
        truth.append(frame_labels(c.behaviours, c.n_frames))
        peers.append(_peers(c.angles, len(tb), c.behaviour_windows, tb, None, truth[-1]))
    counts: dict[int, int] = {}
    for prim_segs in model.segments:
        for _, _, k in prim_segs:
            counts[k] = counts.get(k, 0) + 1
    out: dict[str, Any] = {
        "seed": seed,
        "clips": n_sequences,
        "frames": int(sum(c.n_frames for c in clips)),
        "fit_s": took,
        "primitives": model.n_primitives,
        "true_primitives": true_k,
        "min_instances": min(counts.values()),
        "primitive_boundaries": pool_scores(prim),
        "behaviours": pool_scores(beh),
        "behaviours_rest_windows": pool_scores(beh_rest),
        "behaviour_frame_accuracy": frame_accuracy(pred, truth),
        "behaviour_counts": [len(s) for s in model.behaviour_segments],
        "true_behaviour_counts": [len(c.behaviours) for c in clips],
    }
    for name in peers[0]:
        out[name] = pool_scores([p[name] for p in peers])
        out[name]["frame_accuracy"] = float(
            np.average(
                [p[name]["frame_accuracy"] for p in peers], weights=[c.n_frames for c in clips]
            )
        )
    return out


def evaluate_cmu05(
    cmu: str | Path, *, fps: float = 25.0, options: dict[str, Any] | None = None
) -> dict[str, Any]:
    """CMU subject 05 (all trials together): primitives and how often each is seen.

    Args:
        cmu: the folder with ``05.asf`` and the ``05_*.amc`` trials.
        fps: the frame rate the arm angles are resampled to.
        options: :func:`~torchballet.learn.fit_clips` options.

    Returns:
        A plain dict: counts, instances per primitive, behaviours per trial, time.
    """
    import time

    from torchballet.data import load_amc
    from torchballet.learn import fit_clips

    d = Path(cmu)
    trials = sorted(d.glob("05_*.amc"))
    clips = [load_amc(d / "05.asf", p).resample(fps) for p in trials]
    t0 = time.perf_counter()
    model = fit_clips(clips, **(options or {}))
    took = time.perf_counter() - t0
    counts: dict[int, int] = {}
    for prim_segs in model.segments:
        for _, _, k in prim_segs:
            counts[k] = counts.get(k, 0) + 1
    return {
        "trials": [p.stem for p in trials],
        "frames": int(sum(c.n_frames for c in clips)),
        "fit_s": took,
        "primitives": model.n_primitives,
        "static": sum(p.kind == "static" for p in model.primitives),
        "min_instances": min(counts.values()),
        "seen_fewer_than_3": sum(1 for v in counts.values() if v < 3),
        "names": [p.name for p in model.primitives],
        "behaviour_counts": [len(s) for s in model.behaviour_segments],
    }


def evaluate_ballet(
    seed: int = 1000,
    n_sequences: int = 10,
    *,
    fps: float = 25.0,
    tolerance: int = 5,
    options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Synthetic ballet (the tuning family): primitives against the true holds and moves.

    Args:
        seed: seed of :func:`~torchballet.data.synthetic.synthetic_ballet`.
        n_sequences: clips.
        fps: frame rate.
        tolerance: boundary tolerance in frames.
        options: :func:`~torchballet.learn.fit_clips` options.

    Returns:
        A plain dict: primitives (and true number), pooled boundary scores, MDL
        words and their mean length, behaviours per clip, time.
    """
    import time

    from torchballet.data.synthetic import synthetic_ballet
    from torchballet.learn import fit_clips

    clips = synthetic_ballet(n_sequences, fps=fps, seed=seed)
    t0 = time.perf_counter()
    model = fit_clips(clips, **(options or {}))
    took = time.perf_counter() - t0
    scores = [
        boundary_scores(
            boundaries_of(model.segments[2 * i + a]),
            boundaries_of(c.segments[a]),
            tolerance=tolerance,
        )
        for i, c in enumerate(clips)
        for a in range(2)
    ]
    words = list(model.vocabulary)
    return {
        "seed": seed,
        "frames": int(sum(c.n_frames for c in clips)),
        "fit_s": took,
        "primitives": model.n_primitives,
        "true_primitives": len({lab for c in clips for arm in c.segments for _, _, lab in arm}),
        "primitive_boundaries": pool_scores(scores),
        "words": len(words),
        "mean_word_letters": sum(len(w) for w in words) / max(1, len(words)),
        "behaviour_counts": [len(s) for s in model.behaviour_segments],
    }
