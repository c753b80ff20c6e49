"""Synthetic ballet: the project's built-in, labelled default data.

Both arms move between the four standard ballet arm positions (:data:`STANDARD_POSES`)
following a small ballet grammar (:data:`BALLET_GRAMMAR`), with holds at the poses.
Every instance varies a little: its pose (a few degrees), its speed (about +-20 %),
the bulge of its curved path and the length of the holds. The left arm usually
copies the right arm's plan with a tiny lag and sometimes dances its own. Gaussian
sensor noise is added last. The ground truth is kept per arm as segments
``(start, end, label)`` with labels ``"hold:<pose>"`` and ``"move:<a>-><b>"``.

A move from pose ``a`` to ``b`` over ``d`` frames follows, in angle space,

``theta(tau) = a + s(tau) (b - a) + 4 s(tau) (1 - s(tau)) v``,

with ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` the minimum-jerk profile,
``tau = (k + 1) / (d + 1)`` for frame ``k`` of the move, and ``v`` the move's via
offset: the path passes through the via-point ``(a + b) / 2 + v`` half way, starts
and ends with zero velocity, and is curved rather than straight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torchballet.data.clip import LabeledClip, Segment
from torchballet.errors import ConfigError

__all__ = [
    "POSE_NAMES",
    "STANDARD_POSES",
    "BALLET_GRAMMAR",
    "ELBOW_RANGE",
    "SyntheticBalletConfig",
    "synthetic_ballet",
    "synthetic_ballet_clip",
]

#: The four standard arm positions, in the order used for indices.
POSE_NAMES: tuple[str, ...] = ("prep", "1st", "2nd", "3rd")

#: Human range of the elbow angle (the radius ``rx`` degree of freedom), radians.
ELBOW_RANGE: tuple[float, float] = (0.0, 2.6)

# Per-arm angles (J=4: shoulder rx, ry, rz, elbow rx; radians) in the convention of
# torchballet.body.kinematics (left arm mirrored, so one value serves both arms).
# Made by numerical inverse kinematics with forward_kinematics and the default
# ArmBody: Adam on the 4 angles from 128 random starts, minimising the squared
# distance of the right elbow and wrist to targets in the body frame (metres, x left,
# y up, z forward, right shoulder at (-0.19, 0, 0)), elbow kept in ELBOW_RANGE; of
# the two Euler aliases of each solution the set closest together in angle space
# was kept (so interpolated paths stay short), then rounded to 3 decimals.
# Targets (elbow; wrist) and the reached positions (error below 3 cm):
#   prep (bras bas)   (-0.26, -0.28, 0.06); (-0.125, -0.49, 0.16)
#   1st               (-0.30, -0.17, 0.20); (-0.06, -0.24, 0.33)
#   2nd               (-0.47, -0.05, 0.07); (-0.72, -0.13, 0.17)
#   3rd (5th en haut) (-0.34,  0.24, 0.09); (-0.10,  0.42, 0.15)
_POSE_VALUES: dict[str, tuple[float, float, float, float]] = {
    "prep": (2.159, 1.936, 0.863, 0.797),
    "1st": (0.960, 1.172, -0.266, 1.443),
    "2nd": (0.457, 1.285, 0.161, 0.165),
    "3rd": (1.134, -0.700, -0.026, 1.352),
}

#: Standard ballet arm positions as per-arm angles of shape :math:`(J=4,)`, float32.
STANDARD_POSES: dict[str, torch.Tensor] = {
    name: torch.tensor(v, dtype=torch.float32) for name, v in _POSE_VALUES.items()
}

#: Ballet grammar: ``BALLET_GRAMMAR[a][b]`` is the probability that a move from pose
#: ``a`` goes to pose ``b`` (rows sum to 1, no self moves). A port de bras opens
#: through 1st, goes up to 3rd or out to 2nd, and comes down to prep from 2nd.
BALLET_GRAMMAR: dict[str, dict[str, float]] = {
    "prep": {"1st": 0.85, "2nd": 0.15},
    "1st": {"2nd": 0.45, "3rd": 0.40, "prep": 0.15},
    "2nd": {"prep": 0.50, "1st": 0.25, "3rd": 0.25},
    "3rd": {"2nd": 0.55, "1st": 0.45},
}

# Direction of the via offset of every move (orthogonalised against the move's
# chord): the elbow softens and the upper arm turns a little half way, so that the
# arm travels rounded, as in a port de bras. Of a few candidates checked with
# forward_kinematics this one bends the wrist path most (about 0.14 m away from the
# path without bulge, on average over the grammar's moves) while the hands stay in
# front of the body (z >= 0.14 m) and on their own side (right wrist at x <= -0.03 m).
_VIA_DIRECTION = (0.0, -0.3, 0.0, 1.0)


@dataclass(frozen=True)
class SyntheticBalletConfig:
    """How the synthetic dancer moves (times in seconds, angles in radians).

    Attributes:
        move_duration: nominal duration of a move.
        speed_variation: relative spread of a move's duration, drawn uniformly in
            ``move_duration * [1 - v, 1 + v]``; in ``[0, 1)``.
        hold_short: range ``(low, high)`` of a short hold.
        hold_long: range ``(low, high)`` of a long hold.
        long_hold_prob: probability that a hold is long.
        pose_jitter: standard deviation of the per-instance pose variation, per joint.
        via_bulge: size (angle-space norm) of a move's via offset ``v``.
        via_variation: relative spread of the bulge size per instance, in ``[0, 1)``.
        copy_prob: probability that the left arm copies the right arm's plan.
        max_lag: the largest lag of a copying left arm behind the right one.
        start_pose: the pose both arms start in.
    """

    move_duration: float = 1.2
    speed_variation: float = 0.2
    hold_short: tuple[float, float] = (0.12, 0.45)
    hold_long: tuple[float, float] = (0.6, 1.6)
    long_hold_prob: float = 0.5
    pose_jitter: float = math.radians(3.0)
    via_bulge: float = 0.35
    via_variation: float = 0.3
    copy_prob: float = 0.7
    max_lag: float = 0.12
    start_pose: str = "prep"

    def __post_init__(self) -> None:
        def positive(name: str, v: float) -> None:
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"SyntheticBalletConfig.{name} must be > 0, got {v}")

        def unit(name: str, v: float, closed: bool) -> None:
            ok = math.isfinite(v) and 0.0 <= v and (v <= 1.0 if closed else v < 1.0)
            if not ok:
                interval = "[0, 1]" if closed else "[0, 1)"
                raise ConfigError(f"SyntheticBalletConfig.{name} must be in {interval}, got {v}")

        positive("move_duration", self.move_duration)
        for name in ("hold_short", "hold_long"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ConfigError(
                    f"SyntheticBalletConfig.{name} must be (low, high) seconds with "
                    f"0 < low <= high, got {(lo, hi)}"
                )
        unit("speed_variation", self.speed_variation, closed=False)
        unit("via_variation", self.via_variation, closed=False)
        unit("long_hold_prob", self.long_hold_prob, closed=True)
        unit("copy_prob", self.copy_prob, closed=True)
        for name in ("pose_jitter", "via_bulge", "max_lag"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"SyntheticBalletConfig.{name} must be >= 0, got {v}")
        if self.start_pose not in POSE_NAMES:
            raise ConfigError(
                f"SyntheticBalletConfig.start_pose must be one of {POSE_NAMES}, "
                f"got {self.start_pose!r}"
            )


@dataclass(frozen=True)
class _Item:
    """One planned hold or move of one arm."""

    kind: str  # "hold" or "move"
    frm: str
    to: str
    frames: int
    bulge: float = 0.0  # relative size of the via offset (moves)

    @property
    def label(self) -> str:
        return f"hold:{self.to}" if self.kind == "hold" else f"move:{self.frm}->{self.to}"


def _uniform(g: torch.Generator, lo: float, hi: float) -> float:
    return lo + (hi - lo) * float(torch.rand((), generator=g, dtype=torch.float64))


def _frames(seconds: float, fps: float) -> int:
    return max(1, int(round(seconds * fps)))


def _hold_frames(g: torch.Generator, cfg: SyntheticBalletConfig, fps: float) -> int:
    long = float(torch.rand((), generator=g, dtype=torch.float64)) < cfg.long_hold_prob
    lo, hi = cfg.hold_long if long else cfg.hold_short
    return max(2, _frames(_uniform(g, lo, hi), fps))


def _next_pose(g: torch.Generator, pose: str) -> str:
    row = BALLET_GRAMMAR[pose]
    names = list(row)
    probs = torch.tensor([row[n] for n in names], dtype=torch.float64)
    return names[int(torch.multinomial(probs, 1, generator=g))]


def _plan(
    g: torch.Generator,
    cfg: SyntheticBalletConfig,
    fps: float,
    *,
    n_moves: int | None = None,
    n_frames: int | None = None,
    reserve: int = 0,
) -> list[_Item]:
    """Holds and moves alternating, starting and ending with a hold.

    Either ``n_moves`` moves, or as many as fit into exactly ``n_frames`` frames
    (the final hold absorbs the rest and keeps at least ``reserve + 2`` frames).
    """
    pose = cfg.start_pose
    first = _hold_frames(g, cfg, fps)
    if n_frames is not None:
        first = min(first, n_frames)
    items = [_Item("hold", pose, pose, first)]
    used = first
    while n_moves is None or len(items) // 2 < n_moves:
        nxt = _next_pose(g, pose)
        lo, hi = 1 - cfg.speed_variation, 1 + cfg.speed_variation
        d = max(2, _frames(cfg.move_duration * _uniform(g, lo, hi), fps))
        bulge = _uniform(g, 1 - cfg.via_variation, 1 + cfg.via_variation)
        h = _hold_frames(g, cfg, fps)
        if n_frames is not None and used + d + max(h, reserve + 2) > n_frames:
            break
        items += [_Item("move", pose, nxt, d, bulge), _Item("hold", nxt, nxt, h)]
        used += d + h
        pose = nxt
    if n_frames is not None:
        last = items[-1]
        items[-1] = _Item("hold", last.frm, last.to, last.frames + n_frames - used)
    return items


def _via_offsets() -> dict[tuple[str, str], torch.Tensor]:
    """Unit via offset ``(J,)`` per move type: the fixed direction minus its chord part."""
    f = torch.tensor(_VIA_DIRECTION, dtype=torch.float64)
    out = {}
    for a in POSE_NAMES:
        for b in POSE_NAMES:
            if a == b:
                continue
            chord = (STANDARD_POSES[b] - STANDARD_POSES[a]).double()
            chord = chord / chord.norm()
            v = f - (f @ chord) * chord
            out[(a, b)] = v / v.norm()
    return out


_VIA = _via_offsets()


def _min_jerk(tau: torch.Tensor) -> torch.Tensor:
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _render(items: list[_Item], g: torch.Generator, cfg: SyntheticBalletConfig) -> torch.Tensor:
    """Noise-free angles ``(T, J)`` of one arm following ``items``."""
    # One pose instance per hold; a move joins the instances of its two holds.
    instances = [
        STANDARD_POSES[it.to].double()
        + cfg.pose_jitter * torch.randn(4, generator=g, dtype=torch.float64)
        for it in items[::2]
    ]
    parts = []
    for i, it in enumerate(items):
        if it.kind == "hold":
            parts.append(instances[i // 2].expand(it.frames, 4))
            continue
        a, b = instances[(i - 1) // 2], instances[(i + 1) // 2]
        tau = torch.arange(1, it.frames + 1, dtype=torch.float64) / (it.frames + 1)
        s = _min_jerk(tau).unsqueeze(-1)
        v = cfg.via_bulge * it.bulge * _VIA[(it.frm, it.to)]
        parts.append(a + s * (b - a) + 4 * s * (1 - s) * v)
    return torch.cat(parts, dim=0)


def _segments(items: list[_Item]) -> list[Segment]:
    out: list[Segment] = []
    t = 0
    for it in items:
        out.append((t, t + it.frames, it.label))
        t += it.frames
    return out


def _lagged(items: list[_Item], lag: int) -> list[_Item]:
    """The same plan started ``lag`` frames later (first hold longer, last shorter)."""
    if lag == 0 or len(items) == 1:
        return list(items)
    first, last = items[0], items[-1]
    lag = min(lag, last.frames - 1)
    return [
        _Item(first.kind, first.frm, first.to, first.frames + lag),
        *items[1:-1],
        _Item(last.kind, last.frm, last.to, last.frames - lag),
    ]


def _check_common(fps: float, seed: int, noise_std: float) -> None:
    if (
        isinstance(fps, bool)
        or not isinstance(fps, (int, float))
        or not (math.isfinite(fps) and fps > 0)
    ):
        raise ConfigError(f"fps must be a positive finite number, got {fps!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"seed must be an int, got {seed!r}")
    if (
        isinstance(noise_std, bool)
        or not isinstance(noise_std, (int, float))
        or not (math.isfinite(noise_std) and noise_std >= 0)
    ):
        raise ConfigError(f"noise_std must be a finite number >= 0 (radians), got {noise_std!r}")


def _check_count(name: str, v: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"{name} must be an int >= 1, got {v!r}")


def _clip(
    g: torch.Generator,
    cfg: SyntheticBalletConfig,
    fps: float,
    noise_std: float,
    name: str,
    *,
    n_moves: int | None = None,
    n_frames: int | None = None,
) -> LabeledClip:
    max_lag = int(round(cfg.max_lag * fps))
    right = _plan(g, cfg, fps, n_moves=n_moves, n_frames=n_frames, reserve=max_lag)
    t = sum(it.frames for it in right)
    copy = float(torch.rand((), generator=g, dtype=torch.float64)) < cfg.copy_prob
    if copy:
        lag = int(torch.randint(0, max_lag + 1, (), generator=g))
        left = _lagged(right, lag)
    else:
        left = _plan(g, cfg, fps, n_frames=t)
    clean = torch.stack([_render(right, g, cfg), _render(left, g, cfg)], dim=1)  # (T, A, J)
    noisy = clean + noise_std * torch.randn(clean.shape, generator=g, dtype=torch.float64)
    noisy[..., 3] = noisy[..., 3].clamp(*ELBOW_RANGE)
    return LabeledClip(
        angles=noisy.to(torch.float32),
        fps=float(fps),
        name=name,
        segments=[_segments(right), _segments(left)],
    )


def synthetic_ballet(
    n_sequences: int = 10,
    fps: float = 25.0,
    seed: int = 0,
    *,
    n_moves: int = 12,
    noise_std: float = 0.01,
    config: SyntheticBalletConfig | None = None,
) -> list[LabeledClip]:
    """Labelled synthetic ballet arm motion, the project's default training data.

    Args:
        n_sequences: number of clips.
        fps: frames per second.
        seed: seeds the ``torch.Generator`` that draws everything; the same seed
            gives identical clips.
        n_moves: moves per clip (of the right arm; a left arm dancing its own plan
            makes as many as fit into the same frames).
        noise_std: standard deviation of the Gaussian sensor noise, radians.
        config: how the dancer moves; defaults of :class:`SyntheticBalletConfig`
            when ``None``.

    Returns:
        ``n_sequences`` clips, each with float32 angles of shape :math:`(T, A=2, J=4)`
        (``T`` varies per clip) and per-arm ground-truth segments.

    Raises:
        ConfigError: on a bad argument.

    Example:
        >>> clips = synthetic_ballet(2, seed=0)
        >>> clips[0].angles.shape[1:], clips[0].segments[0][0][2]
        (torch.Size([2, 4]), 'hold:prep')
    """
    _check_count("n_sequences", n_sequences)
    _check_count("n_moves", n_moves)
    _check_common(fps, seed, noise_std)
    cfg = config or SyntheticBalletConfig()
    g = torch.Generator().manual_seed(seed)
    return [
        _clip(g, cfg, fps, noise_std, f"synthetic_ballet_s{seed}_{i:03d}", n_moves=n_moves)
        for i in range(n_sequences)
    ]


def synthetic_ballet_clip(
    n_frames: int = 300,
    fps: float = 25.0,
    seed: int = 0,
    *,
    noise_std: float = 0.01,
    config: SyntheticBalletConfig | None = None,
) -> LabeledClip:
    """One labelled synthetic ballet clip of exactly ``n_frames`` frames.

    As many moves as fit are planned; the last hold fills the remaining frames.

    Args:
        n_frames: the clip length ``T``.
        fps: frames per second.
        seed: seeds the ``torch.Generator``; the same seed gives the identical clip.
        noise_std: standard deviation of the Gaussian sensor noise, radians.
        config: how the dancer moves; defaults when ``None``.

    Returns:
        a clip with float32 angles of shape :math:`(T, A=2, J=4)` and segments.

    Raises:
        ConfigError: on a bad argument.

    Example:
        >>> synthetic_ballet_clip(100, seed=1).angles.shape
        torch.Size([100, 2, 4])
    """
    _check_count("n_frames", n_frames)
    _check_common(fps, seed, noise_std)
    cfg = config or SyntheticBalletConfig()
    g = torch.Generator().manual_seed(seed)
    return _clip(g, cfg, fps, noise_std, f"synthetic_ballet_clip_s{seed}", n_frames=n_frames)
