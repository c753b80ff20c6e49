"""Figures of a tracking result: primitive probabilities, confidence, segmentation.

Drawn with matplotlib's object API on the Agg canvas (no pyplot state, no display),
each saved as one PNG. The names of primitives come from :func:`display_names`
(the model's own names, or readable ones when the model has only symbol names) and
the primitive of a frame from :func:`frame_labels`, so the figures, the overlay
video and ``track.json`` all say the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.body.kinematics import ArmBody
from torchballet.learn.model import MotionModel
from torchballet.report.video import ARM_BGR, ARM_NAMES
from torchballet.track.result import TrackResult

__all__ = [
    "FREE_NAME",
    "display_names",
    "frame_labels",
    "plot_primitive_probs",
    "plot_confidence",
    "plot_segments",
]

#: What the overlay and the figures call the dynamics' generic ("free") mode.
FREE_NAME = "free motion (no primitive)"
_DPI = 90
#: Per arm ``(start, end, label)``, end exclusive.
TrueSegments = Sequence[Sequence[tuple[int, int, Any]]]


def display_names(model: MotionModel, body: ArmBody | None = None) -> list[str]:
    """The names a report gives the model's ``K`` primitives.

    The model's own names (readable ones by default, see
    :class:`~torchballet.learn.fit_config.FitConfig` ``readable_names``), unless any is a
    symbol name (``"move:f->g"``, ``"static:f"``) or they repeat: then all are named
    from their mean trajectories by :func:`~torchballet.learn.naming.primitive_names`.
    """
    from torchballet.learn.naming import primitive_names

    prims = model.primitives
    own = [p.name for p in prims]
    symbolic = any(n.startswith(("move:", "static:")) for n in own)
    if not symbolic and len(set(own)) == len(own):
        return own
    return primitive_names([p.mean for p in prims], [p.kind for p in prims], body=body)


def frame_labels(result: TrackResult, names: Sequence[str], video: int = 0) -> list[list[str]]:
    """Per arm, per frame the name of the most probable primitive (or the free mode).

    Args:
        result: the tracker's result.
        names: one name per primitive (``K``).
        video: which of the result's ``B`` videos.

    Returns:
        ``A`` lists of ``T`` names; :data:`FREE_NAME` where the free mode holds more
        of the posterior than any primitive; ``"(constant velocity: no primitives)"``
        without primitive probabilities.
    """
    t_len, n_arms = result.n_frames, int(result.angles.shape[2])
    if result.primitive_probs is None:
        return [["(constant velocity: no primitives)"] * t_len for _ in range(n_arms)]
    probs = result.primitive_probs[video].float()  # (T, A, K)
    best_p, best = probs.max(-1)  # (T, A)
    free = torch.zeros_like(best_p) if result.free_probs is None else result.free_probs[video]
    is_free = free.float() > best_p
    return [
        [FREE_NAME if f else names[int(k)] for k, f in zip(best[:, a].tolist(),
                                                           is_free[:, a].tolist())]
        for a in range(n_arms)
    ]


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _colours(k: int) -> np.ndarray:
    """``k`` distinct RGB colours in [0, 1], ``(k, 3)``."""
    from matplotlib import colormaps

    cmap = colormaps["tab20"] if k > 10 else colormaps["tab10"]
    return np.array([cmap(i % cmap.N)[:3] for i in range(k)])


def _arm_rgb(a: int) -> np.ndarray:
    return np.array(ARM_BGR[a][::-1]) / 255.0


def _truth_colours(truth: TrueSegments) -> dict[str, np.ndarray]:
    """Pastel colours of the true labels (not the primitives': they are not the same)."""
    from matplotlib import colormaps

    labels = sorted({str(lab) for arm in truth for _, _, lab in arm})
    cmap = colormaps["Pastel1"] if len(labels) <= 9 else colormaps["Set3"]
    return {lab: np.array(cmap(i % cmap.N)[:3]) for i, lab in enumerate(labels)}


def _draw_truth(ax: Any, segments: Sequence[tuple[int, int, Any]], colours: dict[str, Any],
                t_len: int, y: float = 0.5, height: float = 1.0) -> None:
    for s, e, lab in segments:
        ax.barh(y, e - s, left=s - 0.5, height=height, color=colours[str(lab)], lw=0)
        if e - s > 0.05 * t_len:
            ax.text((s + e) / 2 - 0.5, y, str(lab)[:20], ha="center", va="center", fontsize=6)


def plot_primitive_probs(
    path: str | Path,
    probs: torch.Tensor,
    names: Sequence[str],
    *,
    free_probs: torch.Tensor | None = None,
    true_segments: TrueSegments | None = None,
    fps: float | None = None,
) -> Path:
    """Per arm, the share of particles in each primitive over time (the paper's Fig. 6).

    Args:
        path: the PNG to write.
        probs: :math:`(T, A, K)` in ``[0, 1]``.
        names: one name per primitive.
        free_probs: the free mode's share :math:`(T, A)`, drawn as one more row.
        true_segments: per arm the true ``(start, end, label)`` (end exclusive),
            drawn beneath, when known.
        fps: frame rate, for the axis label.

    Returns:
        the path written.
    """
    t_len, n_arms, k = probs.shape
    rows = [f"{i}: {n}" for i, n in enumerate(names)]
    data = probs.detach().float()
    if free_probs is not None:
        data = torch.cat([data, free_probs.detach().float().unsqueeze(-1)], dim=-1)
        rows.append(FREE_NAME)
    n_rows = len(rows)
    truth = list(true_segments) if true_segments else None
    ratios = [float(n_rows)] * n_arms + ([1.0] * n_arms if truth else [])
    fig = _figure(11.0, 0.9 + 0.19 * n_rows * n_arms + (0.5 * n_arms if truth else 0.0))
    axes = fig.subplots(len(ratios), 1, sharex=True, gridspec_kw={"height_ratios": ratios,
                                                                 "hspace": 0.12})
    axes = np.atleast_1d(axes)
    im = None
    for a in range(n_arms):
        ax = axes[a]
        im = ax.imshow(data[:, a].T.numpy(), aspect="auto", origin="lower", cmap="viridis",
                       vmin=0.0, vmax=1.0, interpolation="nearest",
                       extent=(-0.5, t_len - 0.5, -0.5, n_rows - 0.5))
        ax.set_yticks(range(n_rows))
        ax.set_yticklabels(rows, fontsize=6)
        ax.set_ylabel(ARM_NAMES[a], fontsize=8)
    if truth:
        colours = _truth_colours(truth)
        for a in range(n_arms):
            ax = axes[n_arms + a]
            _draw_truth(ax, truth[a], colours, t_len)
            ax.set_ylim(0, 1)
            ax.set_yticks([])
            ax.set_ylabel(f"true {ARM_NAMES[a].split()[0]}", fontsize=7, rotation=0,
                          ha="right", va="center")
    axes[-1].set_xlim(-0.5, t_len - 0.5)
    axes[-1].set_xlabel("frame" + (f" ({fps:g} frames/s)" if fps else ""), fontsize=8)
    axes[0].set_title("share of particles in each primitive (the paper's Fig. 6)", fontsize=9)
    assert im is not None
    fig.colorbar(im, ax=list(axes), fraction=0.02, pad=0.01).set_label("probability", fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    return path


def plot_confidence(
    path: str | Path,
    confidence: torch.Tensor | None,
    *,
    free_probs: torch.Tensor | None = None,
    ess: torch.Tensor | None = None,
    n_particles: int | None = None,
    degenerate: torch.Tensor | None = None,
) -> str:
    """Per-arm confidence over time, with the free mode's probability when there is one.

    Args:
        path: the PNG to write.
        confidence: :math:`(T, A)` in ``[0, 1]``, or ``None`` (then ``ess`` is drawn).
        free_probs: the free mode's share :math:`(T, A)`, dashed.
        ess: effective sample size :math:`(T,)`, drawn as ``ESS / P`` without
            confidence.
        n_particles: ``P`` (scales the ESS).
        degenerate: bool :math:`(T,)`, frames where every particle had likelihood 0,
            shaded.

    Returns:
        one sentence saying what the figure shows.
    """
    fig = _figure(11.0, 2.5)
    ax = fig.add_subplot(1, 1, 1)
    parts = []
    if confidence is not None:
        for a in range(confidence.shape[1]):
            ax.plot(confidence[:, a].float().numpy(), lw=1.2, color=_arm_rgb(a),
                    label=f"confidence, {ARM_NAMES[a]}")
        parts.append("per-arm confidence (the posterior's spread of elbow and wrist in the "
                     "image, relative to the arm's length: 1 = tight)")
    elif ess is not None:
        scale = float(n_particles) if n_particles else max(float(ess.max()), 1.0)
        ax.plot((ess.float() / scale).numpy(), lw=1.0, color="k", label="ESS / P")
        parts.append("the effective sample size over P, ESS / P (this result has no confidence)")
    if free_probs is not None:
        for a in range(free_probs.shape[1]):
            ax.plot(free_probs[:, a].float().numpy(), lw=1.0, ls="--", color=_arm_rgb(a),
                    label=f"free-mode probability, {ARM_NAMES[a]}")
        parts.append("dashed, the probability that the arm moves freely (no primitive)")
    if degenerate is not None and bool(degenerate.any()):
        for t in degenerate.nonzero().flatten().tolist():
            ax.axvspan(t - 0.5, t + 0.5, color="0.85", lw=0)
        parts.append("grey, frames where no particle fitted the image")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("frame", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3, lw=0.5)
    if ax.lines:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.savefig(Path(path), dpi=_DPI, bbox_inches="tight")
    text = "; ".join(parts) or "nothing to show"
    return text[0].upper() + text[1:] + "."


def plot_segments(
    path: str | Path,
    segments: Sequence[Sequence[tuple[int, int, int]]],
    names: Sequence[str],
    n_frames: int,
    *,
    true_segments: TrueSegments | None = None,
) -> Path:
    """The segmentation timeline: each arm's most probable primitive, above the truth.

    Args:
        path: the PNG to write.
        segments: per arm ``(start, end, k)`` runs (end exclusive), as
            :attr:`TrackResult.segments` of one video.
        names: one name per primitive.
        n_frames: ``T``.
        true_segments: per arm the true ``(start, end, label)`` when known.

    Returns:
        the path written.
    """
    cols = _colours(len(names))
    rows: list[tuple[str, Sequence[tuple[int, int, Any]], bool]] = [
        (ARM_NAMES[a], segments[a], True) for a in range(len(segments))]
    if true_segments:
        rows += [(f"true, {ARM_NAMES[a]}", true_segments[a], False)
                 for a in range(len(true_segments))]
    used = sorted({int(k) for _, segs, ours in rows if ours for _, _, k in segs})
    legend_rows = (len(used) + 2) // 3
    fig = _figure(11.0, 0.45 * len(rows) + 0.9 + 0.18 * legend_rows)
    ax = fig.add_subplot(1, 1, 1)
    tcol = _truth_colours(true_segments) if true_segments else {}
    for r, (_, segs, ours) in enumerate(rows):
        y = len(rows) - 1 - r
        if not ours:
            _draw_truth(ax, segs, tcol, n_frames, y=y, height=0.8)
            continue
        for s, e, k in segs:
            ax.barh(y, e - s, left=s - 0.5, height=0.8, color=cols[int(k)], lw=0)
            if e - s > 0.05 * n_frames:
                ax.text((s + e) / 2 - 0.5, y, str(int(k)), ha="center", va="center", fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([name for name, _, _ in reversed(rows)], fontsize=7)
    ax.set_xlim(-0.5, n_frames - 0.5)
    ax.set_xlabel("frame", fontsize=8)
    ax.tick_params(axis="x", labelsize=7)
    if used:
        from matplotlib.patches import Patch

        ax.legend(handles=[Patch(color=cols[k], label=f"{k}: {names[k]}") for k in used],
                  fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.18), ncol=3,
                  frameon=False)
    path = Path(path)
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    return path
