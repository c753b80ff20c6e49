"""A figure per primitive: its mean trajectory as a row of stick figures.

Each row is one primitive (or ``columns`` of them side by side): ``n_poses`` stick
figures at evenly spaced points of its length-normalised mean trajectory (both arms
at the primitive's angles, the left arm mirrored as the angle convention stores it),
titled with its readable name (:func:`torchballet.learn.naming.primitive_names`).
Drawn with matplotlib's object API on the Agg canvas (no pyplot state, no display).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel
from torchballet.learn.naming import primitive_names
from torchballet.report.poses import _draw_figure

__all__ = ["plot_primitives"]


def plot_primitives(
    model: MotionModel,
    path: str | Path,
    *,
    names: Sequence[str] | None = None,
    n_poses: int = 5,
    primitives: Sequence[int] | None = None,
    body: ArmBody | None = None,
    columns: int = 1,
) -> Path:
    """Save one row of stick figures per primitive along its mean trajectory.

    Args:
        model: the fitted model (``model.primitives[k].mean`` is :math:`(L, J)`).
        path: the PNG to write (folders are created).
        names: a title per primitive; ``None`` uses the readable names.
        n_poses: figures per row (``>= 1``; a static primitive gets one).
        primitives: indices to draw (default all ``K``).
        body: the body model; adult defaults when ``None``.
        columns: primitives side by side per row (``>= 1``).

    Returns:
        The path written.

    Raises:
        ConfigError: ``n_poses < 1``, ``columns < 1``, or names / indices that do not
            fit ``K``.
    """
    if n_poses < 1:
        raise ConfigError(f"n_poses must be >= 1, got {n_poses}")
    if columns < 1:
        raise ConfigError(f"columns must be >= 1, got {columns}")
    prims = list(model.primitives)
    if names is None:
        names = primitive_names([p.mean for p in prims], [p.kind for p in prims])
    if len(names) != len(prims):
        raise ConfigError(f"{len(names)} names for K={len(prims)} primitives")
    rows = list(range(len(prims))) if primitives is None else list(primitives)
    bad = [k for k in rows if not 0 <= k < len(prims)]
    if bad or not rows:
        raise ConfigError(f"primitive indices must be in [0, {len(prims)}), got {rows}")
    body = body or ArmBody()
    cam = Camera(scale=1.0, center=(0.0, 0.0), yaw=0.0)
    reach = body.shoulder_half_width + body.arm_length + body.hand_length
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n_cols = min(columns, len(rows))
    n_rows = -(-len(rows) // n_cols)
    fig = Figure(figsize=(1.7 * n_poses * n_cols + 0.5, 1.9 * n_rows + 0.3))
    FigureCanvasAgg(fig)
    for i, k in enumerate(rows):
        r, col = divmod(i, n_cols)
        mean = prims[k].mean.detach().to(torch.float32)
        count = 1 if prims[k].kind == "static" else n_poses
        at = torch.linspace(0, mean.shape[0] - 1, count).round().long()
        for c, t in enumerate(at.tolist()):
            ax = fig.add_subplot(n_rows, n_poses * n_cols, r * n_poses * n_cols
                                 + col * n_poses + c + 1)
            _draw_figure(ax, mean[t].expand(2, -1), body, cam)
            ax.set_xlim(-reach, reach)
            ax.set_ylim(body.torso_height + 0.1, -(body.arm_length + body.hand_length + 0.05))
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_frame_on(False)
            if c == 0:
                ax.set_title(
                    f"{k}: {names[k]}", fontsize=8, loc="left", x=0.0, ha="left", wrap=True
                )
    fig.suptitle("Primitives: mean trajectories, start to end (red: right arm)", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.35 / fig.get_figheight()))
    fig.savefig(path, dpi=80)
    return path
