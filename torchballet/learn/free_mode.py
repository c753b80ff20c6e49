"""Estimates, from training motion, of the tracker's generic "free" mode.

The tracker's mixture gives every arm a discrete state over the ``K`` learned
primitives and one generic free mode driven by constant-velocity dynamics
(:class:`~torchballet.track.mixture.MixtureConfig`). How often real motion leaves the
learned structure, and how fast it accelerates, are measured here on training data,
never on test videos:

- **switching rates** by cross-validation over the training clips: a model is learned
  without clip ``c``; each frame of ``c`` is *off-model* when its distance to the
  nearest point of that model's mean trajectories exceeds the 95th percentile of the
  same distance on the model's own training frames; the per-frame rates of on -> off
  and off -> on runs are the switching probabilities;
- **noise of the constant-velocity model** ``v_t = v_{t-1} + s_v e_t``,
  ``x_t = x_{t-1} + v_t + s_p n_t`` from the second differences of the angles
  (:func:`cv_noise`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError

if TYPE_CHECKING:  # model.py stores FreeModeStats, so it cannot be imported here
    from torchballet.learn.model import MotionModel

__all__ = [
    "FreeModeStats",
    "estimate_free_mode",
    "fit_free_mode",
    "nearest_mean_distance",
    "cv_noise",
]


@dataclass(frozen=True)
class FreeModeStats:
    """Free-mode parameters estimated from training data.

    Attributes:
        enter: per-frame probability that on-model motion leaves the model.
        leave: per-frame probability that off-model motion returns to it.
        velocity_std: radians per frame of velocity noise (constant velocity).
        position_std: radians of position noise per frame.
        off_share: share of held-out frames found off-model.
    """

    enter: float
    leave: float
    velocity_std: float
    position_std: float
    off_share: float

    def __post_init__(self) -> None:
        for name in ("enter", "leave", "off_share"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"FreeModeStats.{name} must be in [0, 1], got {v}")
        for name in ("velocity_std", "position_std"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"FreeModeStats.{name} must be >= 0 and finite, got {v}")


def nearest_mean_distance(angles: torch.Tensor, model: MotionModel) -> torch.Tensor:
    """Distance of each pose to the nearest point of the model's mean trajectories.

    Args:
        angles: radians :math:`(N, J)`.
        model: the learned model.

    Returns:
        radians :math:`(N,)`.

    Example:
        >>> from torchballet.learn.model import MotionModel, Primitive
        >>> prim = Primitive("a", "dynamic", torch.zeros(3, 4), torch.eye(4),
        ...                  torch.zeros(4), torch.eye(4), 3.0, 0.0)
        >>> m = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=25.0)
        >>> nearest_mean_distance(torch.ones(2, 4), m).tolist()
        [2.0, 2.0]
    """
    points = torch.cat([p.mean for p in model.primitives], 0).to(angles.dtype)  # (sum L, J)
    return torch.cdist(angles, points).amin(-1)


def cv_noise(clips: Sequence[MotionClip]) -> tuple[float, float]:
    """``(velocity_std, position_std)`` of a constant-velocity fit, radians per frame.

    Every second difference ``d_t = x_t - 2 x_{t-1} + x_{t-2}`` is read as a velocity
    innovation (acceleration), so ``velocity_std`` is their root mean square over
    frames, joints and arms: a deliberately wide prior (measurement noise in the
    training data counts as motion). ``position_std`` is a tenth of it.

    Args:
        clips: motion at the tracking frame rate, angles :math:`(T, A, J)`.

    Returns:
        the two noise levels.
    """
    sq, n = 0.0, 0
    for c in clips:
        x = c.angles.double()
        if x.shape[0] < 3:
            continue
        d = x[2:] - 2 * x[1:-1] + x[:-2]  # (T-2, A, J)
        sq += float((d**2).sum())
        n += d.numel()
    if n == 0:
        raise ConfigError("cv_noise needs clips with at least 3 frames")
    vel = math.sqrt(sq / n)
    return vel, 0.1 * vel


def _rates(off: torch.Tensor) -> tuple[int, int, int, int]:
    """Counts ``(on frames, on->off, off frames, off->on)`` of a bool sequence ``(T,)``."""
    prev, nxt = off[:-1], off[1:]
    return (
        int((~prev).sum()),
        int((~prev & nxt).sum()),
        int(prev.sum()),
        int((prev & ~nxt).sum()),
    )


def estimate_free_mode(
    clips: Sequence[MotionClip],
    fit: Callable[[list[MotionClip]], MotionModel],
    quantile: float = 0.95,
    floor: float = 0.005,
    n_folds: int = 3,
) -> FreeModeStats:
    """Free-mode switching rates and noise by cross-validation over training clips.

    Args:
        clips: the training clips (one is split in halves so there are two folds).
        fit: learns a model from clips, e.g. ``lambda cs: fit_clips(cs, **options)``.
        quantile: in-sample distance quantile above which a held-out frame is off-model.
        floor: least switching probability (a fold with no switch still allows some).
        n_folds: clips are dealt round-robin into at most this many folds; each fold
            is held out once (so ``n_folds`` refits).

    Returns:
        the :class:`FreeModeStats`.

    Raises:
        ConfigError: no clips, or a bad ``quantile``.
    """
    clips = list(clips)
    if not clips:
        raise ConfigError("estimate_free_mode needs at least one training clip")
    if not 0.5 <= quantile < 1.0:
        raise ConfigError(f"quantile must be in [0.5, 1), got {quantile}")
    if len(clips) == 1:
        c = clips[0]
        half = c.n_frames // 2
        clips = [
            MotionClip(c.angles[:half], c.fps, f"{c.name}[:half]"),
            MotionClip(c.angles[half:], c.fps, f"{c.name}[half:]"),
        ]
    if n_folds < 2:
        raise ConfigError(f"n_folds must be >= 2, got {n_folds}")
    n = min(n_folds, len(clips))
    folds = [[c for i, c in enumerate(clips) if i % n == f] for f in range(n)]
    n_on = n_enter = n_off = n_leave = 0
    off_frames = total = 0
    for f, held_out in enumerate(folds):
        train = [c for g, fold in enumerate(folds) if g != f for c in fold]
        model = fit(train)
        own = torch.cat([c.angles.reshape(-1, c.angles.shape[-1]) for c in train])
        tau = float(torch.quantile(nearest_mean_distance(own.float(), model), quantile))
        for held, a in ((h, a) for h in held_out for a in range(h.angles.shape[1])):
            off = nearest_mean_distance(held.angles[:, a].float(), model) > tau
            on_c, enter_c, off_c, leave_c = _rates(off)
            n_on, n_enter, n_off, n_leave = (
                n_on + on_c,
                n_enter + enter_c,
                n_off + off_c,
                n_leave + leave_c,
            )
            off_frames += int(off.sum())
            total += int(off.numel())
    vel, pos = cv_noise(clips)
    enter = max(floor, n_enter / n_on) if n_on else 1.0
    leave = max(floor, n_leave / n_off) if n_off else 1.0
    return FreeModeStats(
        enter=min(enter, 1.0),
        leave=min(leave, 1.0),
        velocity_std=vel,
        position_std=pos,
        off_share=off_frames / max(total, 1),
    )


def fit_free_mode(
    model: MotionModel, clips: Sequence[MotionClip], **fit_options: object
) -> MotionModel:
    """``model`` with :attr:`~MotionModel.free_mode` estimated from its training clips.

    Args:
        model: the model learned from ``clips``.
        clips: its training clips.
        **fit_options: the options the model was fitted with (for the fold refits).

    Returns:
        a copy of the model carrying the :class:`FreeModeStats`.
    """
    import dataclasses

    from torchballet.learn.estimator import fit_clips

    # The fold refits need the primitives only, not the behaviour level.
    options = {**fit_options, "behaviours": False}
    stats = estimate_free_mode(clips, lambda cs: fit_clips(cs, **options))
    return dataclasses.replace(model, free_mode=stats)
