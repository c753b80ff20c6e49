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


def _columns(obs: torch.Tensor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(frame times (T,), seen (T,) bool, values (T, A * J) float64)``."""
    t = np.arange(obs.shape[0], dtype=np.float64)
    y = obs.reshape(obs.shape[0], -1).double().numpy()
    seen = ~np.isnan(y).any(-1)
    if seen.sum() < 2:
        raise ConfigError("interpolation needs at least two seen frames")
    return t, seen, y


def _back(values: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    return torch.from_numpy(values).to(torch.float32).reshape(like.shape)


def hold_last(obs: torch.Tensor) -> torch.Tensor:
    """The causal baseline: a missing frame repeats the last seen one.

    Args:
        obs: :math:`(T, A, J)`, NaN rows missing (frames before the first seen one
            take it).

    Returns:
        :math:`(T, A, J)`.

    Example:
        >>> x = torch.tensor([1.0, float("nan"), 3.0]).view(3, 1, 1).expand(3, 2, 4)
        >>> hold_last(x)[:, 0, 0].tolist()
        [1.0, 1.0, 3.0]
    """
    t, seen, y = _columns(obs)
    idx = np.where(seen, np.arange(len(t)), 0)
    idx = np.maximum.accumulate(idx)
    idx = np.where(np.arange(len(t)) < np.argmax(seen), np.argmax(seen), idx)
    return _back(y[idx], obs)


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
