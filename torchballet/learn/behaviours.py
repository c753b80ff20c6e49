"""The behaviour level: segments of a clip above the primitives (walk, punch, an exercise).

A *behaviour* is a stretch of a clip in which the motion is stationary at the scale
of a few primitives: the same moves keep coming back (a walk's arm swing, a set of
punches, repetitions of an exercise). Behaviours are found per clip, unsupervised,
from that clip alone:

1. **Features** (:func:`behaviour_features`): every ``step_s`` seconds, over a
   window of ``context_s`` (1 s) around it, what the primitive sentences of both
   arms and their motion say: the share of the window each arm spends in each
   primitive (occupancy), the log duration of the primitive instances (tempo),
   how far the mirrored arms are apart (symmetry: 0 while they move together)
   and the root-mean-square speed of the sin and cos of the angles (motion); the
   mean pose is available and off by default. Each group is scaled to unit total
   variance, so none dominates by its number of columns.
2. **Kernel change points** (:func:`kernel_changepoints`): with a Gaussian kernel
   (bandwidth by the median heuristic, :func:`rbf_gram`) the exact dynamic
   programme of kernel change-point detection (Harchaoui and Cappe 2007; Arlot,
   Celisse and Harchaoui, JMLR 2019) gives for every number of segments ``D`` the
   segmentation with the least within-segment kernel scatter
   ``sum_seg [sum_t k(t, t) - (1 / n) sum_{s,t} k(s, t)]``.
3. **How many**: ``D`` minimises the scatter plus ``C s(D)``, the penalty shape
   of Arlot et al. ``s(D) = c1 log binom(N - 1, D - 1) + c2 D`` with their
   constants ``c1 = 2``, ``c2 = 5``. For independent steps their constant ``C``
   is the variance of the kernel features; neighbouring steps of motion are
   correlated, and a chance split gains in proportion to the *long-run* variance
   instead (the variance of a block mean times the block length). ``C`` is
   ``penalty_scale`` times that long-run variance, estimated on the clip itself
   from the differences of neighbouring 2.5-s blocks with a median
   (:func:`~torchballet.learn.changepoints.longrun_variance`): a change between
   behaviours touches one difference and the median ignores it, so the estimate
   is of the variation *inside* behaviours, whatever the contrasts between them.
4. **Which** (:func:`cluster_segments`): segments are clustered by Ward's rule in
   the kernel's feature space; two clusters merge while the increase of the
   scatter stays below the price of one more segment model, ``c2 C``, so a
   behaviour that recurs (a walk before and after a jump) gets one label, and a
   boundary between two segments of the same cluster is dropped.

Choice and why: the paper's second MDL level (words over primitive sentences)
needs primitive sentences that repeat letter for letter; on real motion a
behaviour's primitives vary in order and count (CMU 86_01: one sentence per
arm, no repeated word). Kernel change points compare the *distribution* of
the primitives, their tempo and the arms' motion in two stretches (a
maximum-mean-discrepancy test), which is exactly "the same moves keep coming
back". Rejected on the tuning data (synthetic ballet danced in changing styles,
:func:`torchballet.evaluate.learning.ballet_behaviour_clips`; figures in
docs/results/learning.md): the slope heuristic (split stationary ballet clips in
8-12); block-shuffled copies as the null (``calibration="shuffle"``, the earlier
default: the whole clip's shuffles carry the contrasts between its behaviours,
so their largest constant finds no boundary in clearly different activities,
while a lower quantile, or shuffles inside the behaviours found, over-segment);
a permutation test of each pair of neighbouring segments and a top-down
(E-divisive-like) split test (too little power on stretches of a few blocks);
an MDL code of the primitive events per segment (found almost no boundary); the
mean pose as a feature (slightly worse); a block length from the clip's primitive
durations (no better than seconds, and meaningless where the primitives are whole
activities); re-estimating the long-run variance inside the behaviours found (no
gain; the toy clips over-segmented). Known weak spot: behaviours shorter than
about four blocks (10 s), where many block pairs straddle a change and the
estimate comes out too large, so boundaries are missed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.changepoints import (
    _select,
    cluster_segments,
    kernel_changepoints,
    longrun_variance,
    rbf_gram,
    shuffle_penalty,
)

__all__ = [
    "BehaviourConfig",
    "BehaviourResult",
    "FEATURE_GROUPS",
    "CALIBRATIONS",
    "behaviour_features",
    "rbf_gram",
    "kernel_changepoints",
    "longrun_variance",
    "shuffle_penalty",
    "cluster_segments",
    "find_behaviours",
]

#: The feature groups :func:`behaviour_features` can build.
FEATURE_GROUPS = ("pose", "motion", "primitives", "symmetry", "tempo")

#: How :func:`find_behaviours` sets the penalty constant (``BehaviourConfig.calibration``).
CALIBRATIONS = ("longrun", "shuffle")


@dataclass(frozen=True)
class BehaviourConfig:
    """Options of :func:`find_behaviours`.

    Attributes:
        context_s: window of the features in seconds (about one cycle of a
            repeated movement).
        step_s: time step of the behaviour level in seconds (boundary resolution).
        min_s: shortest behaviour in seconds; longer than ``context_s``, so that the
            stretch where the windows straddle a boundary is no segment of its own.
        max_behaviours: largest number of segments the dynamic programme considers.
        max_points: at most this many time steps (``step_s`` grows on long clips,
            bounding the quadratic memory of the kernel).
        penalty_c1: weight of the ``log binom(N - 1, D - 1)`` term (Arlot et al.: 2).
        penalty_c2: weight of the ``D`` term (Arlot et al.: 5).
        features: feature groups, a subset of :data:`FEATURE_GROUPS`.
        cluster: merge recurring segments into shared labels (step 4).
        calibration: how the penalty constant ``C`` is set, one of
            :data:`CALIBRATIONS`: ``"longrun"`` (default) ``penalty_scale`` times
            the long-run variance of the kernel features
            (:func:`~torchballet.learn.changepoints.longrun_variance`, blocks of
            ``block_s``); ``"shuffle"`` the block-shuffled copies of
            :func:`shuffle_penalty` (the earlier default; ``n_shuffles``,
            ``seed``, ``recalibrate``, ``null_segments`` and ``start_quantile``
            apply to it only).
        penalty_scale: ``C`` over the long-run variance (``"longrun"``); set on the
            tuning data (synthetic ballet behaviours, docs/results/learning.md).
        block_s: block length in seconds: of the long-run variance (at least one
            move and its hold, so that neighbouring blocks are nearly
            independent inside a behaviour), or of the shuffled blocks.
        n_shuffles: block-shuffled copies that calibrate the penalty
            (:func:`shuffle_penalty`; 19: a chance boundary survives in about 1 of
            20 stationary stretches).
        seed: seed of the shuffles.
        recalibrate: rounds of recalibration on the behaviours found (the null
            then excludes the contrasts between them).
        null_segments: largest ``D`` tried on the shuffled copies (their
            criterion is decided by the first few splits; bounds the cost).
        start_quantile: quantile of the whole-clip shuffles' constants used
            before the recalibration.
    """

    context_s: float = 1.0
    step_s: float = 0.1
    min_s: float = 3.0
    max_behaviours: int = 40
    max_points: int = 600
    penalty_c1: float = 2.0
    penalty_c2: float = 5.0
    features: tuple[str, ...] = ("motion", "primitives", "symmetry", "tempo")
    cluster: bool = True
    calibration: str = "longrun"
    penalty_scale: float = 0.2
    block_s: float = 2.5
    n_shuffles: int = 19
    seed: int = 0
    recalibrate: int = 1
    null_segments: int = 4
    start_quantile: float = 0.75

    def __post_init__(self) -> None:
        if self.calibration not in CALIBRATIONS:
            raise ConfigError(
                f"BehaviourConfig.calibration must be one of {list(CALIBRATIONS)}, "
                f"got {self.calibration!r}"
            )
        for name in ("context_s", "step_s", "min_s", "penalty_c2", "penalty_scale"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"BehaviourConfig.{name} must be a positive number, got {v!r}")
        if not self.penalty_c1 >= 0:
            raise ConfigError(f"BehaviourConfig.penalty_c1 must be >= 0, got {self.penalty_c1!r}")
        if not (isinstance(self.max_behaviours, int) and self.max_behaviours >= 1):
            raise ConfigError(
                f"BehaviourConfig.max_behaviours must be an int >= 1, got {self.max_behaviours!r}"
            )
        if not (isinstance(self.max_points, int) and self.max_points >= 10):
            raise ConfigError(
                f"BehaviourConfig.max_points must be an int >= 10, got {self.max_points!r}"
            )
        if not 0.0 <= self.start_quantile <= 1.0:
            raise ConfigError(
                f"BehaviourConfig.start_quantile must be in [0, 1], got {self.start_quantile!r}"
            )
        if not (isinstance(self.block_s, (int, float)) and self.block_s > 0):
            raise ConfigError(f"BehaviourConfig.block_s must be positive, got {self.block_s!r}")
        for name in ("n_shuffles", "recalibrate", "null_segments"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= (0 if name == "recalibrate" else 1)):
                raise ConfigError(f"BehaviourConfig.{name} must be a non-negative int, got {v!r}")
        bad = [f for f in self.features if f not in FEATURE_GROUPS]
        if bad or not self.features:
            raise ConfigError(
                f"BehaviourConfig.features must be a non-empty subset of {list(FEATURE_GROUPS)}, "
                f"got {list(self.features)!r}"
            )


@dataclass(frozen=True)
class BehaviourResult:
    """Behaviours of one clip.

    Attributes:
        segments: ``(start, end, label)`` covering ``[0, T)`` in frames, end
            exclusive; recurring behaviours share their label.
        clusters: per segment its cluster index (labels are per cluster).
        step: frames per time step of the behaviour level.
        scatter: the least within-segment scatter for ``D = 1, 2, ...`` segments.
        n_selected: ``D`` chosen by the penalised criterion (before clustering).
        penalty: the constant ``C`` of the penalty (:func:`shuffle_penalty`).
    """

    segments: list[tuple[int, int, str]]
    clusters: list[int]
    step: int
    scatter: list[float]
    n_selected: int
    penalty: float


def _window_mean(z: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    c = torch.cat([torch.zeros(1, z.shape[1], dtype=z.dtype), z.cumsum(0)])
    return (c[hi] - c[lo]) / (hi - lo).to(z.dtype)[:, None]


def _primitive_tables(
    arm_segments: Sequence[Sequence[tuple[int, int, int]]],
    t_n: int,
    n_primitives: int,
    fps: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per frame the primitive each arm is in (one-hot) and the log duration of that instance.

    Returns:
        ``(occupancy (T, A K), log_duration (T, A))``, float64; built from +-1 steps
        at the segment edges and a cumulative sum (no loop over segments).

    Raises:
        ShapeError: a segment outside ``[0, T)`` or a primitive outside ``[0, K)``.
    """
    n_a = max(1, len(arm_segments))
    d_occ = torch.zeros(t_n + 1, n_a * n_primitives, dtype=torch.float64)
    d_dur = torch.zeros(t_n + 1, n_a, dtype=torch.float64)
    for a, segs in enumerate(arm_segments):  # a handful of arms
        if not segs:
            continue
        sek = torch.as_tensor([list(seg) for seg in segs], dtype=torch.long).reshape(-1, 3)
        s, e, k = sek.unbind(1)
        bad = ~((s >= 0) & (s < e) & (e <= t_n) & (k >= 0) & (k < n_primitives))
        if bool(bad.any()):
            i = int(bad.nonzero()[0])
            raise ShapeError(
                f"arm {a}: segment {tuple(sek[i].tolist())} is outside T={t_n} frames or "
                f"K={n_primitives} primitives"
            )
        col = a * n_primitives + k
        ones = torch.ones(len(s), dtype=torch.float64)
        d_occ.index_put_((s, col), ones, accumulate=True)
        d_occ.index_put_((e, col), -ones, accumulate=True)
        log_d = ((e - s).to(torch.float64) / fps).log()
        a_col = torch.full_like(s, a)
        d_dur.index_put_((s, a_col), log_d, accumulate=True)
        d_dur.index_put_((e, a_col), -log_d, accumulate=True)
    return d_occ.cumsum(0)[:t_n], d_dur.cumsum(0)[:t_n]


def behaviour_features(
    angles: torch.Tensor,
    arm_segments: Sequence[Sequence[tuple[int, int, int]]],
    n_primitives: int,
    fps: float,
    *,
    context_s: float = 1.0,
    step: int = 3,
    features: Sequence[str] = FEATURE_GROUPS,
) -> torch.Tensor:
    """Windowed features of the behaviour level, one row per time step.

    Args:
        angles: joint angles of the clip, shape :math:`(T, A, J)` (radians).
        arm_segments: per arm its primitive segments ``(start, end, k)`` covering
            ``[0, T)``; may be empty when ``"primitives"`` is not among ``features``.
        n_primitives: ``K``.
        fps: frame rate.
        context_s: window length in seconds (centred on each step).
        step: frames per time step; row ``n`` describes the frames around
            ``n * step + step // 2``.
        features: groups from :data:`FEATURE_GROUPS`.

    Returns:
        float64 features of shape :math:`(N, F)`, ``N = ceil(T / step)``; every
        group scaled to unit total variance (a constant group stays 0).

    Raises:
        ShapeError: ``angles`` is not ``(T, A, J)`` or a segment leaves the clip.

    Example:
        >>> x = torch.zeros(100, 2, 4)
        >>> segs = [[(0, 100, 0)], [(0, 50, 0), (50, 100, 1)]]
        >>> behaviour_features(x, segs, 2, 25.0, step=5).shape  # all groups
        torch.Size([20, 46])
    """
    check_shape(angles, ("T", "A", "J"), "angles")
    t_n = int(angles.shape[0])
    x = angles.detach().to(torch.float64).reshape(t_n, -1)
    f = torch.cat([x.sin(), x.cos()], dim=1)
    centre = torch.arange(step // 2, t_n, step) if t_n > step // 2 else torch.zeros(1).long()
    half = max(1, round(context_s * fps / 2))
    lo = (centre - half).clamp(min=0)
    hi = (centre + half + 1).clamp(max=t_n)
    groups: list[torch.Tensor] = []
    if "pose" in features:
        groups.append(_window_mean(f, lo, hi))
    if "motion" in features:
        v = torch.zeros_like(f)
        v[1:] = (f[1:] - f[:-1]) * fps
        groups.append(_window_mean(v * v, lo, hi).sqrt())
    if "symmetry" in features and angles.shape[1] > 1:
        # how far the (mirrored) arms are apart: 0 while they move together
        y = f.reshape(t_n, 2, angles.shape[1], -1)  # (T, sin|cos, A, J)
        diff = (y[:, :, :1] - y[:, :, 1:]).reshape(t_n, -1)
        groups.append(_window_mean(diff * diff, lo, hi).sqrt())
    if "primitives" in features or "tempo" in features:
        occ, log_dur = _primitive_tables(arm_segments, t_n, n_primitives, fps)
        if "primitives" in features:
            groups.append(_window_mean(occ, lo, hi))
        if "tempo" in features:
            groups.append(_window_mean(log_dur, lo, hi))
    scaled = [g / g.var(0, unbiased=False).sum().clamp(min=1e-12).sqrt() for g in groups]
    return torch.cat(scaled, dim=1)


def find_behaviours(
    angles: torch.Tensor,
    arm_segments: Sequence[Sequence[tuple[int, int, int]]],
    n_primitives: int,
    fps: float,
    *,
    config: BehaviourConfig | None = None,
    namer: Callable[[torch.Tensor], str] | None = None,
) -> BehaviourResult:
    """Behaviours of one clip (module docstring): features, change points, clusters.

    Args:
        angles: joint angles of the clip, shape :math:`(T, A, J)`.
        arm_segments: per arm its primitive segments ``(start, end, k)`` covering
            ``[0, T)`` (e.g. ``model.segments[2 c]`` and ``[2 c + 1]``).
        n_primitives: ``K``.
        fps: frame rate of the clip.
        config: options; defaults when ``None``.
        namer: optional callable ``(occupancy (A, K)) -> str`` giving a cluster's
            label from the share of its frames each arm spends in each primitive;
            ``None`` labels ``"behaviour 1"``, ``"behaviour 2"``, ...

    Returns:
        :class:`BehaviourResult`.

    Raises:
        ShapeError: bad ``angles`` or segments.
        ValueRangeError: NaN/inf angles (names the frame) or a non-positive ``fps``.

    Example:
        >>> t = torch.arange(300.0)
        >>> x = torch.zeros(300, 2, 4)
        >>> x[:150, :, 0] = 0.5 * torch.sin(t[:150] / 2)[:, None]  # a fast swing, then
        >>> x[150:, :, 3] = 1.0 + 0.3 * torch.sin(t[150:] / 5)[:, None]  # a slow bend
        >>> res = find_behaviours(x, [[(0, 300, 0)]] * 2, 1, 25.0)
        >>> len(res.segments), abs(res.segments[1][0] - 150) <= 10  # within 0.4 s
        (2, True)
    """
    cfg = config or BehaviourConfig()
    check_shape(angles, ("T", "A", "J"), "angles")
    check_finite(angles, "angles", frame_dim=0)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueRangeError(f"fps must be a positive number, got {fps!r}")
    t_n = int(angles.shape[0])
    step = max(1, round(cfg.step_s * fps), math.ceil(t_n / cfg.max_points))
    feats = behaviour_features(
        angles,
        arm_segments,
        n_primitives,
        fps,
        context_s=cfg.context_s,
        step=step,
        features=cfg.features,
    )
    n = int(feats.shape[0])
    gram = rbf_gram(feats)
    min_size = max(1, math.ceil(cfg.min_s * fps / step))
    # A clip shorter than one behaviour is one behaviour (and min_size at most n).
    min_size = min(min_size, max(1, n))
    d_max = max(1, min(cfg.max_behaviours, n // min_size))
    block = max(1, round(cfg.block_s * fps / step))
    scatter, bounds = kernel_changepoints(gram, d_max, min_size)
    if cfg.calibration == "longrun":
        c = cfg.penalty_scale * longrun_variance(gram, block)
    else:
        c = _shuffle_calibration(gram, bounds, scatter, d_max, min_size, block, cfg)
    # no calibration possible (a clip of under two blocks): one behaviour
    d_sel = _select(scatter, n, cfg.penalty_c1, cfg.penalty_c2, c) if c > 0 else 1
    edges = [0, *bounds[d_sel - 1], n]
    clusters = (
        cluster_segments(gram, edges, cfg.penalty_c2 * c)
        if cfg.cluster and len(edges) > 2
        else list(range(len(edges) - 1))
    )
    # adjacent segments of one cluster are one behaviour
    keep = [0] + [i for i in range(1, len(edges) - 1) if clusters[i] != clusters[i - 1]]
    starts = [min(edges[i] * step, t_n) for i in keep]
    seg_cl = [clusters[i] for i in keep]
    ends = starts[1:] + [t_n]
    labels = _labels(seg_cl, starts, ends, arm_segments, n_primitives, namer)
    return BehaviourResult(
        segments=[(s, e, labels[k]) for s, e, k in zip(starts, ends, seg_cl)],
        clusters=seg_cl,
        step=step,
        scatter=scatter.tolist(),
        n_selected=d_sel,
        penalty=c,
    )


def _shuffle_calibration(
    gram: torch.Tensor,
    bounds: list[list[int]],
    scatter: torch.Tensor,
    d_max: int,
    min_size: int,
    block: int,
    cfg: BehaviourConfig,
) -> float:
    """``C`` from block-shuffled copies: the whole clip's, then inside the behaviours found."""
    n = int(gram.shape[0])
    c1, c2 = cfg.penalty_c1, cfg.penalty_c2
    null_d = min(d_max, cfg.null_segments)

    def null(edges: list[int] | None, quantile: float) -> float:
        return shuffle_penalty(
            gram,
            null_d,
            min_size,
            c1=c1,
            c2=c2,
            n_shuffles=cfg.n_shuffles,
            seed=cfg.seed,
            edges=edges,
            block=block,
            quantile=quantile,
        )

    c = null(None, cfg.start_quantile)
    d_sel = _select(scatter, n, c1, c2, c)
    for _ in range(cfg.recalibrate):  # the null inside the behaviours found so far
        c = null([0, *bounds[d_sel - 1], n], 1.0)
        d_new = _select(scatter, n, c1, c2, c)
        if d_new == d_sel:
            break
        d_sel = d_new
    return c


def _labels(
    clusters: list[int],
    starts: list[int],
    ends: list[int],
    arm_segments: Sequence[Sequence[tuple[int, int, int]]],
    n_primitives: int,
    namer: Callable[[torch.Tensor], str] | None,
) -> dict[int, str]:
    """A readable label per cluster, unique (numbered where two would read the same)."""
    n_cl = max(clusters) + 1
    if namer is None:
        return {k: f"behaviour {k + 1}" for k in range(n_cl)}
    occ = torch.zeros(n_cl, max(1, len(arm_segments)), n_primitives, dtype=torch.float64)
    for k, s, e in zip(clusters, starts, ends):
        for a, segs in enumerate(arm_segments):
            for s0, e0, p in segs:
                overlap = min(e, e0) - max(s, s0)
                if overlap > 0:
                    occ[k, a, p] += overlap
    occ = occ / occ.sum(-1, keepdim=True).clamp(min=1.0)
    names = [str(namer(occ[k])) for k in range(n_cl)]
    out: dict[int, str] = {}
    for k, nm in enumerate(names):
        out[k] = nm if names.count(nm) == 1 else f"{nm} ({names[: k + 1].count(nm)})"
    return out
