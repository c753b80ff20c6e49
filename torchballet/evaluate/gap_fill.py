"""Interpolation baselines that fill the gaps of noisy joint-angle observations.

The simple methods every smoother of the study is compared with, in the same run:
``hold_last`` (causal), ``linear``, ``cubic_spline`` (SciPy's not-a-knot cubic spline
through the seen frames) and ``smoothing_spline`` (SciPy's cubic smoothing spline, its
smoothing chosen per joint by generalised cross-validation). Each takes observations
:math:`(T, A, J)` with NaN rows for missing frames and returns every frame.
"""

from __future__ import annotations

import numpy as np
import torch

from torchballet.errors import ConfigError

__all__ = ["hold_last", "linear_fill", "cubic_spline_fill", "smoothing_spline_fill"]


def _columns(
    obs: torch.Tensor, what: str = "interpolation", min_seen: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(frame times (T,), seen (T,) bool, values (T, A * J) float64)``."""
    t = np.arange(obs.shape[0], dtype=np.float64)
    y = obs.reshape(obs.shape[0], -1).double().numpy()
    seen = ~np.isnan(y).any(-1)
    if seen.sum() < min_seen:
        raise ConfigError(f"{what} needs at least {min_seen} seen frame(s), got {int(seen.sum())}")
    return t, seen, y


def _back(values: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    return torch.from_numpy(values).to(torch.float32).reshape(like.shape)


def hold_last(obs: torch.Tensor, init: torch.Tensor | None = None) -> torch.Tensor:
    """The causal baseline: a missing frame repeats the last seen one.

    Args:
        obs: :math:`(T, A, J)`, NaN rows missing.
        init: the pose before the first frame, :math:`(A, J)` (e.g. the one a tracker
            starts from): frames before the first seen one take it. ``None``: they
            take the first seen frame.

    Returns:
        :math:`(T, A, J)`.

    Raises:
        ConfigError: no frame is seen and there is no ``init``.

    Example:
        >>> x = torch.tensor([1.0, float("nan"), 3.0]).view(3, 1, 1).expand(3, 2, 4)
        >>> hold_last(x)[:, 0, 0].tolist()
        [1.0, 1.0, 3.0]
        >>> late = x[[1, 0, 1, 2]]  # frame 0 missing
        >>> hold_last(late)[:, 0, 0].tolist(), hold_last(late, torch.zeros(2, 4))[:, 0, 0].tolist()
        ([1.0, 1.0, 1.0, 3.0], [0.0, 1.0, 1.0, 3.0])
    """
    _, seen, y = _columns(obs, "hold_last", min_seen=1 if init is None else 0)
    start = y[np.argmax(seen)] if init is None else init.reshape(-1).double().numpy()
    # the start pose is row 0, seen: frames before the first seen one hold it
    y = np.concatenate([start[None], y])
    seen = np.concatenate([[True], seen])
    idx = np.maximum.accumulate(np.where(seen, np.arange(len(seen)), 0))
    return _back(y[idx[1:]], obs)


def linear_fill(obs: torch.Tensor) -> torch.Tensor:
    """Linear interpolation across each gap of the seen frames (constant at the ends)."""
    t, seen, y = _columns(obs)
    out = np.stack([np.interp(t, t[seen], y[seen, c]) for c in range(y.shape[1])], -1)
    return _back(out, obs)


def cubic_spline_fill(obs: torch.Tensor) -> torch.Tensor:
    """SciPy's not-a-knot cubic spline through every seen frame."""
    from scipy.interpolate import CubicSpline

    t, seen, y = _columns(obs)
    return _back(CubicSpline(t[seen], y[seen], axis=0)(t), obs)


def smoothing_spline_fill(obs: torch.Tensor) -> torch.Tensor:
    """SciPy's cubic smoothing spline per joint, smoothing chosen by GCV."""
    from scipy.interpolate import make_smoothing_spline

    t, seen, y = _columns(obs)
    cols = [make_smoothing_spline(t[seen], y[seen, c])(t) for c in range(y.shape[1])]
    return _back(np.stack(cols, -1), obs)
