"""Linear time-warping of trajectories: the one implementation used everywhere.

A trajectory is a tensor whose first dimension is time (rows); warping reads it
at fractional row positions by linear interpolation between the two nearest
rows, clamped to the valid rows.  The learned mean trajectories are stretched to
a segment's duration with :func:`time_warp`; segments of concatenated data and
padded tables of trajectories are read with :func:`interp_rows`.
"""

from __future__ import annotations

import torch

__all__ = ["interp_rows", "time_warp"]


def interp_rows(
    table: torch.Tensor, pos: torch.Tensor, upper: torch.Tensor | int | None = None
) -> torch.Tensor:
    """Rows of ``table`` at fractional positions ``pos`` by linear interpolation.

    Args:
        table: the rows, shape :math:`(N, ...)`.
        pos: fractional row positions ``>= 0``, any shape :math:`(S...)`, floating.
        upper: the last valid row for each position (broadcastable to ``pos``),
            ``N - 1`` when ``None``; positions past it read that row.

    Returns:
        Interpolated rows, shape :math:`(S..., ...)`.

    Example:
        >>> t = torch.tensor([[0.0], [2.0], [4.0]])
        >>> interp_rows(t, torch.tensor([0.5, 1.75, 9.0])).squeeze(-1).tolist()
        [1.0, 3.5, 4.0]
    """
    last = torch.as_tensor(table.shape[0] - 1 if upper is None else upper)
    i0 = torch.minimum(pos.floor().long().clamp(min=0), last)
    i1 = torch.minimum(i0 + 1, last)
    w = (pos - i0.to(pos.dtype)).clamp(0.0, 1.0)
    w = w.reshape(w.shape + (1,) * (table.dim() - 1))
    return table[i0] * (1 - w) + table[i1] * w


def time_warp(trajectory: torch.Tensor, n_out: int) -> torch.Tensor:
    """A trajectory linearly stretched (or squeezed) to ``n_out`` rows.

    Row ``t`` of the result is the trajectory at position ``t (L - 1) / (n_out - 1)``:
    the first and last rows are kept, the rest interpolated.

    Args:
        trajectory: shape :math:`(L, ...)`, for a mean trajectory :math:`(L, J)`.
        n_out: number of output rows ``>= 1``.

    Returns:
        Shape :math:`(n_{out}, ...)`.

    Example:
        >>> time_warp(torch.tensor([[0.0], [1.0]]), 5).squeeze(-1).tolist()
        [0.0, 0.25, 0.5, 0.75, 1.0]
    """
    length = int(trajectory.shape[0])
    scale = (length - 1) / (n_out - 1) if n_out > 1 else 0.0
    pos = torch.arange(n_out, dtype=trajectory.dtype) * scale
    return interp_rows(trajectory, pos)
