"""Temporal segmentation studies: human label files, change-point baselines, scores.

How a segmentation of motion is scored here, and against what (the scores live in
:mod:`torchballet.evaluate.boundaries` and are re-exported here):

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
from torchballet.evaluate.boundaries import (
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
    pool_scores,
)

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
def timed_fit(clips: Sequence[Any], options: dict[str, Any] | None = None) -> tuple[Any, float]:
    """:func:`~torchballet.learn.fit_clips` on ``clips`` and the seconds it took.

    Args:
        clips: the training clips.
        options: :func:`~torchballet.learn.fit_clips` options (``None``: defaults).

    Returns:
        ``(model, seconds)``.
    """
    import time

    from torchballet.learn import fit_clips

    t0 = time.perf_counter()
    model = fit_clips(clips, **(options or {}))
    return model, time.perf_counter() - t0


def _primitive_boundaries(model: Any, clips: Sequence[Any], tolerance: int) -> list[dict]:
    """Boundary scores of each clip's and arm's training segmentation against its truth."""
    return [
        boundary_scores(
            boundaries_of(model.segments[2 * i + a]),
            boundaries_of(c.segments[a]),
            tolerance=tolerance,
        )
        for i, c in enumerate(clips)
        for a in range(2)
    ]


def _instance_counts(model: Any) -> dict[int, int]:
    """Training instances of each primitive that has any."""
    counts: dict[int, int] = {}
    for prim_segs in model.segments:
        for _, _, k in prim_segs:
            counts[k] = counts.get(k, 0) + 1
    return counts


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
    from torchballet.data import load_amc

    d = Path(cmu)
    clip = load_amc(d / "86.asf", d / "86_01.amc").resample(fps)
    lab = read_haca_labels(d / "86_01_labels.txt", fps=fps, n_frames=clip.n_frames)
    model, took = timed_fit([clip], options)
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
    from torchballet.data.synthetic_moves import synthetic_exercises

    clips = synthetic_exercises(n_sequences, fps=fps, seed=seed)
    model, took = timed_fit(clips, options)
    prim = _primitive_boundaries(model, clips, tolerance)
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
    counts = _instance_counts(model)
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
    from torchballet.data import load_amc

    d = Path(cmu)
    trials = sorted(d.glob("05_*.amc"))
    clips = [load_amc(d / "05.asf", p).resample(fps) for p in trials]
    model, took = timed_fit(clips, options)
    counts = _instance_counts(model)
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
    from torchballet.data.synthetic import synthetic_ballet

    clips = synthetic_ballet(n_sequences, fps=fps, seed=seed)
    model, took = timed_fit(clips, options)
    scores = _primitive_boundaries(model, clips, tolerance)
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
