"""Figures of the learning stage, after the paper's Fig. 2-4.

* :func:`plot_sentences`: the symbol sentences of the training sequences (Fig. 2).
* :func:`plot_vocabulary_graph`: primitives as nodes (held poses and moves) with
  their transition probabilities as arrows (Fig. 3); drawn with matplotlib only.
* :func:`plot_segmentation`: one sequence's joint-angle curves with its segments
  coloured by primitive (Fig. 4), optionally above the ground truth.
* :func:`plot_energy`: the segmental K-means energy per iteration.

Every function writes one image file and returns its path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from torchballet.learn.model import MotionModel

__all__ = ["plot_sentences", "plot_vocabulary_graph", "plot_segmentation", "plot_energy"]

_JOINTS = ("shoulder rx", "shoulder ry", "shoulder rz", "elbow rx")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colour(k: int, n: int) -> Any:
    plt = _plt()
    cmap = plt.get_cmap("tab20" if n > 10 else "tab10")
    return cmap(k % cmap.N)


def plot_sentences(
    sentences: Sequence[str], path: str | Path, *, max_rows: int = 20, width: int = 90
) -> Path:
    """Write the symbol sentences as text lines (one per sequence).

    Args:
        sentences: the symbol strings.
        path: the image file to write.
        max_rows: at most this many sentences are shown.
        width: sentences longer than this are cut with an ellipsis.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    plt = _plt()
    rows = list(sentences)[:max_rows]
    fig, ax = plt.subplots(figsize=(10, 0.35 * max(1, len(rows)) + 0.8))
    for i, s in enumerate(rows):
        text = s if len(s) <= width else s[: width - 1] + "..."
        ax.text(0.0, -i, f"{i:>3}  {text}", family="monospace", fontsize=9, va="center")
    ax.set_xlim(0, 1)
    ax.set_ylim(-len(rows), 1)
    ax.axis("off")
    ax.set_title(f"symbol sentences ({len(sentences)} sequences)")
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_vocabulary_graph(model: MotionModel, path: str | Path, *, min_prob: float = 0.05) -> Path:
    """Draw primitives as nodes and transitions above ``min_prob`` as arrows.

    Static primitives (held poses) sit on an outer circle as squares, moves on an
    inner circle as circles; arrow width grows with the transition probability.

    Args:
        model: the learned model.
        path: the image file to write.
        min_prob: transitions below this probability are not drawn.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    plt = _plt()
    k_n = model.n_primitives
    static = [k for k, p in enumerate(model.primitives) if p.kind == "static"]
    moves = [k for k, p in enumerate(model.primitives) if p.kind != "static"]
    xy: dict[int, tuple[float, float]] = {}
    for ring, radius in ((static, 1.0), (moves, 0.55)):
        for i, k in enumerate(ring):
            a = 2 * math.pi * i / max(1, len(ring)) + (0.3 if radius < 1 else 0.0)
            xy[k] = (radius * math.cos(a), radius * math.sin(a))
    fig, ax = plt.subplots(figsize=(7, 7))
    size = 700.0 if k_n <= 16 else max(120.0, 700.0 * 16 / k_n)
    font = 9 if k_n <= 16 else 6
    trans = model.transitions.detach().to(torch.float64)
    for i in range(k_n):  # K^2 arrows, K a handful
        for j in range(k_n):
            p = float(trans[i, j])
            if p < min_prob or i == j:
                continue
            ax.annotate(
                "",
                xy=xy[j],
                xytext=xy[i],
                arrowprops={
                    "arrowstyle": "-|>",
                    "lw": 0.5 + 3.0 * p,
                    "alpha": 0.35 + 0.6 * p,
                    "color": "0.3",
                    "shrinkA": 14,
                    "shrinkB": 14,
                    "connectionstyle": "arc3,rad=0.15",
                },
            )
    for k in range(k_n):
        prim = model.primitives[k]
        marker = "s" if prim.kind == "static" else "o"
        ax.scatter(*xy[k], s=size, marker=marker, color=_colour(k, k_n), edgecolor="k", zorder=3)
        ax.text(*xy[k], str(k), ha="center", va="center", fontsize=font, zorder=4)
        x, y = xy[k]
        r = 1.18 if prim.kind == "static" else 0.82  # moves labelled inside their ring
        ax.text(x * r, y * r, prim.name[:14], ha="center", va="center", fontsize=font - 1)
    ax.set_xlim(-1.45, 1.45)
    ax.set_ylim(-1.45, 1.45)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(
        f"vocabulary graph: {len(moves)} moves (circles), {len(static)} poses (squares); "
        f"arrows p >= {min_prob:g}",
        fontsize=10,
    )
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def _spans(ax: Any, segments: Sequence[tuple[int, int, Any]], colours: dict[Any, Any]) -> None:
    for s, e, k in segments:
        ax.axvspan(s, e, color=colours[k], alpha=0.25, lw=0)
        ax.axvline(s, color="k", lw=0.4, alpha=0.5)


def plot_segmentation(
    model: MotionModel | None,
    sequence: Any,
    path: str | Path,
    *,
    segments: Sequence[tuple[int, int, int]] | None = None,
    truth: Sequence[tuple[int, int, str]] | None = None,
    fps: float | None = None,
    title: str = "segmentation",
) -> Path:
    """Joint-angle curves of one sequence with its primitive segments.

    Args:
        model: the model (names the primitives; also segments ``sequence`` when
            ``segments`` is not given). May be ``None`` when ``segments`` is given.
        sequence: joint angles of shape :math:`(T, J)`.
        path: the image file to write.
        segments: ``(start, end, k)`` to draw; default ``model.segment(sequence)``.
        truth: optional ground-truth ``(start, end, label)`` drawn in a second panel.
        fps: seconds on the x axis when given (frames otherwise).
        title: the figure title.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    plt = _plt()
    x = torch.as_tensor(sequence).detach().to(torch.float64)
    if segments is None:
        if model is None:
            raise ValueError("plot_segmentation needs a model or segments")
        segments = model.segment(x)
    n_panels = 2 if truth is not None else 1
    fig, axes = plt.subplots(n_panels, 1, figsize=(12, 3.2 * n_panels), sharex=True, squeeze=False)
    t = torch.arange(x.shape[0], dtype=torch.float64)
    k_n = model.n_primitives if model is not None else max(k for _, _, k in segments) + 1
    ax = axes[0, 0]
    _spans(ax, segments, {k: _colour(k, k_n) for k in range(k_n)})
    for j in range(x.shape[1]):
        ax.plot(t.numpy(), x[:, j].numpy(), lw=1.0, label=_JOINTS[j] if j < 4 else f"angle {j}")
    for s, e, k in segments:
        name = model.primitives[k].name if model is not None else str(k)
        ax.text((s + e) / 2, ax.get_ylim()[1], name[:8], ha="center", va="bottom", fontsize=6)
    ax.set_ylabel("radians")
    ax.legend(loc="lower right", fontsize=7, ncol=4)
    ax.set_title(title, pad=14)
    if truth is not None:
        labels = sorted({lab for _, _, lab in truth})
        tc = {lab: _colour(i, len(labels)) for i, lab in enumerate(labels)}
        ax2 = axes[1, 0]
        _spans(ax2, truth, tc)
        for j in range(x.shape[1]):
            ax2.plot(t.numpy(), x[:, j].numpy(), lw=1.0)
        for s, e, lab in truth:
            ax2.text(
                (s + e) / 2, ax2.get_ylim()[1], str(lab)[:10], ha="center", va="bottom", fontsize=6
            )
        ax2.set_ylabel("ground truth")
    last = axes[-1, 0]
    if fps:
        ticks = last.get_xticks()
        last.set_xticks(ticks)
        last.set_xticklabels([f"{v / fps:.1f}" for v in ticks])
        last.set_xlabel("seconds")
    else:
        last.set_xlabel("frame")
    last.set_xlim(0, x.shape[0])
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_energy(energies: Sequence[float], path: str | Path) -> Path:
    """The segmental K-means energy ``E`` per accepted iteration.

    Args:
        energies: the trace (``model.energies``).
        path: the image file to write.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(range(len(energies)), list(energies), "o-")
    ax.set_xlabel("iteration")
    ax.set_ylabel("E (eq. 1)")
    ax.set_title("segmental K-means energy")
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
