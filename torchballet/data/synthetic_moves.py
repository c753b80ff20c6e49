"""A second synthetic family: an arm-exercise class, for reporting only.

Written independently of :mod:`torchballet.data.synthetic` (own poses, grammar,
durations, path shapes, holds, noise and arm asymmetry), so that a learner tuned
on one family can be reported on the other. A clip is a session of *exercises*
(the behaviour level); each exercise repeats a short cycle of *moves* between
held *poses* (the primitive level):

* **Poses** (:data:`EXERCISE_POSES`, right-arm angles; the left arm uses the same
  mirrored values): ``down`` (arm hanging), ``forward`` and ``side`` (arm
  horizontal), ``up`` (overhead), ``flex`` (upper arm sideways, forearm up),
  ``chest`` (hand in front of the chest). Every visit of a pose draws its own
  offset (``pose_jitter``), and a hold drifts slowly.
* **Grammar** (:data:`EXERCISES`): every exercise starts from ``down``, goes to
  its first pose, repeats its cycle 2-4 times and returns to ``down``; the next
  exercise is drawn uniformly among the others (never the same twice running).
* **Arm asymmetry** per exercise: ``sync`` (both arms together, each with its own
  timing jitter), ``lag`` (the left arm follows 0.1-0.4 s late), ``alternate``
  (the left arm starts when the right arm has finished its first move and hold)
  and ``still`` (the left arm rests at ``down`` while the right arm works).
* **Paths and timing**: a move follows the straight line in angle space plus a
  sideways bulge ``sin(pi s) * offset`` (offset drawn per instance) on a raised-
  cosine time profile ``s = (1 - cos(pi u)) / 2``; moves last 0.55-1.25 s (waves
  0.35-0.7 s), holds 0.25-0.9 s, the rest at ``down`` 0.5-1.5 s.
* **Noise**: coloured sensor noise, an AR(1) process per angle (``rho = 0.9``)
  of standard deviation ``noise_std`` plus white noise of half that.

Labels: per arm ``hold:<pose>`` and ``move:<a>-><b>`` segments, per clip the
exercise segments (:attr:`ExerciseClip.behaviours`) and, per behaviour boundary,
the window in which a boundary counts as right: the transition from the old
exercise's last distinctive pose to the new one's first
(:attr:`ExerciseClip.behaviour_windows`), or, stricter, the rest at ``down``
between them (:attr:`ExerciseClip.rest_windows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import torch

from torchballet.data.clip import LabeledClip, Segment
from torchballet.data.synthetic import _check_common, _check_count

__all__ = [
    "EXERCISE_POSES",
    "EXERCISES",
    "Exercise",
    "ExerciseClip",
    "synthetic_exercises",
]

#: Right-arm joint angles (shoulder rx, ry, rz, elbow rx; radians) of each pose,
#: found by fitting the body model's forward kinematics to the intended upper-arm
#: and forearm directions (``tests/data/test_synthetic_moves.py`` checks them).
EXERCISE_POSES: dict[str, tuple[float, float, float, float]] = {
    "down": (-0.49, 0.36, -1.49, 0.11),
    "forward": (1.23, 0.42, -0.53, 0.11),
    "side": (0.07, 0.28, 0.03, 0.05),
    "up": (0.82, -0.76, 0.70, 0.11),
    "flex": (0.03, -0.94, -0.09, 1.61),
    "chest": (0.89, 0.78, -0.21, 1.94),
}


class Exercise(NamedTuple):
    """One exercise of the grammar.

    Attributes:
        first: the pose reached from ``down`` before the cycle starts.
        cycle: the poses visited in one repetition, ending back at ``first``.
        arms: arm asymmetry, ``"sync"``, ``"lag"``, ``"alternate"`` or ``"still"``.
        fast: moves of the cycle are quick (0.35-0.7 s) instead of 0.55-1.25 s.
    """

    first: str
    cycle: tuple[str, ...]
    arms: str
    fast: bool = False


#: The exercises (behaviours) and their grammar.
EXERCISES: dict[str, Exercise] = {
    "front_raise": Exercise("forward", ("down", "forward"), "sync"),
    "side_raise": Exercise("side", ("down", "side"), "alternate"),
    "press": Exercise("flex", ("up", "flex"), "lag"),
    "wave": Exercise("side", ("up", "side"), "still", fast=True),
    "hug": Exercise("side", ("chest", "side"), "sync"),
}


@dataclass
class ExerciseClip(LabeledClip):
    """A labelled clip of the exercise family.

    Attributes:
        behaviours: the exercises, ``(start, end, name)`` covering the clip in
            order, end exclusive; boundaries at the middle of the rest between two
            exercises.
        behaviour_windows: per behaviour boundary the inclusive frame window
            ``(lo, hi)`` of the transition: from the last frame an arm holds a pose
            of the old exercise other than ``down`` to the first frame an arm holds
            one of the new exercise (what tells the two apart; the role of the
            ``[a, c]`` windows of the HACA labels).
        rest_windows: per behaviour boundary the stricter window of the rest
            itself (both arms hold ``down``).
    """

    behaviours: list[Segment] = field(default_factory=list)
    behaviour_windows: list[tuple[int, int]] = field(default_factory=list)
    rest_windows: list[tuple[int, int]] = field(default_factory=list)


class _Item(NamedTuple):
    kind: str  # "hold" or "move"
    a: str  # pose held, or move start
    b: str  # pose held, or move end
    n: int  # frames


def _u(g: torch.Generator, lo: float, hi: float) -> float:
    return lo + (hi - lo) * float(torch.rand((), generator=g))


def _n(seconds: float, fps: float) -> int:
    return max(2, round(seconds * fps))


def _cycle_items(ex: Exercise, reps: int, g: torch.Generator, fps: float) -> list[_Item]:
    """One arm's moves and holds of an exercise, from ``down`` back to ``down``."""
    move_s = (0.35, 0.7) if ex.fast else (0.55, 1.25)
    path = [ex.first] + [p for _ in range(reps) for p in ex.cycle] + ["down"]
    items: list[_Item] = []
    prev = "down"
    for j, pose in enumerate(path):
        fast = ex.fast and 0 < j < len(path) - 1
        lo, hi = move_s if fast else (0.55, 1.25)
        items.append(_Item("move", prev, pose, _n(_u(g, lo, hi), fps)))
        if j < len(path) - 1:
            items.append(_Item("hold", pose, pose, _n(_u(g, 0.25, 0.9), fps)))
        prev = pose
    return items


def _exercise(name: str, g: torch.Generator, fps: float) -> tuple[list[_Item], list[_Item]]:
    """Right and left arm items of one exercise after its opening rest (same length)."""
    ex = EXERCISES[name]
    reps = int(torch.randint(2, 5, (), generator=g))
    right = _cycle_items(ex, reps, g, fps)
    if ex.arms == "still":
        left = [_Item("hold", "down", "down", sum(it.n for it in right))]
    else:
        left = _cycle_items(ex, reps, g, fps)
        if ex.arms == "lag":
            left.insert(0, _Item("hold", "down", "down", _n(_u(g, 0.1, 0.4), fps)))
        elif ex.arms == "alternate":
            left.insert(0, _Item("hold", "down", "down", right[0].n + right[1].n))
    # both arms end the exercise together: pad the earlier one's final rest
    nr, nl = sum(it.n for it in right), sum(it.n for it in left)
    pad = _Item("hold", "down", "down", abs(nr - nl))
    if nr < nl:
        right.append(pad)
    elif nl < nr:
        left.append(pad)
    return right, left


def _coalesce(items: list[_Item]) -> list[_Item]:
    out: list[_Item] = []
    for it in items:
        if it.n <= 0:
            continue
        if out and it.kind == "hold" and out[-1].kind == "hold" and out[-1].a == it.a:
            out[-1] = out[-1]._replace(n=out[-1].n + it.n)
        else:
            out.append(it)
    return out


def _render(
    items: list[_Item], g: torch.Generator, pose_jitter: float, drift: float
) -> torch.Tensor:
    """Angles ``(T, J)`` of one arm: jittered poses, drifting holds, bulging moves."""
    base = {k: torch.tensor(v, dtype=torch.float64) for k, v in EXERCISE_POSES.items()}
    visit = base["down"] + pose_jitter * torch.randn(4, generator=g, dtype=torch.float64)
    chunks: list[torch.Tensor] = []
    for it in items:
        if it.kind == "hold":
            walk = torch.cumsum(drift * torch.randn(it.n, 4, generator=g, dtype=torch.float64), 0)
            chunks.append(visit + walk - walk.mean(0))
            continue
        goal = base[it.b] + pose_jitter * torch.randn(4, generator=g, dtype=torch.float64)
        u = (torch.arange(1, it.n + 1, dtype=torch.float64) / it.n)[:, None]
        s = 0.5 * (1.0 - torch.cos(math.pi * u))  # raised-cosine time profile
        bulge = 0.25 * torch.randn(4, generator=g, dtype=torch.float64)
        chunks.append(visit + s * (goal - visit) + torch.sin(math.pi * s) * bulge)
        visit = goal
    return torch.cat(chunks)


def _segments(items: list[_Item]) -> list[Segment]:
    out: list[Segment] = []
    t = 0
    for it in items:
        lab = f"hold:{it.a}" if it.kind == "hold" else f"move:{it.a}->{it.b}"
        out.append((t, t + it.n, lab))
        t += it.n
    return out


def _coloured_noise(t: int, std: float, g: torch.Generator) -> torch.Tensor:
    """AR(1) noise ``(T, A, J)`` (rho 0.9, stationary std ``std``) plus white noise."""
    rho = 0.9
    eps = torch.randn(t, 2, 4, generator=g, dtype=torch.float64)
    out = torch.empty_like(eps)
    out[0] = std * eps[0]
    k = std * math.sqrt(1.0 - rho * rho)
    for i in range(1, t):  # a loop over frames
        out[i] = rho * out[i - 1] + k * eps[i]
    return out + 0.5 * std * torch.randn(t, 2, 4, generator=g, dtype=torch.float64)


def _clip(
    g: torch.Generator, n_exercises: int, fps: float, noise_std: float, name: str
) -> ExerciseClip:
    names = sorted(EXERCISES)
    plan: list[str] = []
    for _ in range(n_exercises):
        choices = [n for n in names if not plan or n != plan[-1]]
        plan.append(choices[int(torch.randint(len(choices), (), generator=g))])
    right: list[_Item] = []
    left: list[_Item] = []
    starts: list[int] = []
    rests: list[tuple[int, int]] = []
    t = 0
    for ex in plan:
        rest = _n(_u(g, 0.5, 1.5), fps)
        rests.append((t, t + rest))
        starts.append(t)
        r, le = _exercise(ex, g, fps)
        right += [_Item("hold", "down", "down", rest)] + r
        left += [_Item("hold", "down", "down", rest)] + le
        t += rest + sum(it.n for it in r)
    closing = _n(_u(g, 0.5, 1.5), fps)
    right.append(_Item("hold", "down", "down", closing))
    left.append(_Item("hold", "down", "down", closing))
    total = t + closing
    right, left = _coalesce(right), _coalesce(left)
    angles = torch.stack(
        [_render(right, g, 0.04, 0.002), _render(left, g, 0.04, 0.002)], dim=1
    )  # (T, A, J)
    angles = angles + _coloured_noise(total, noise_std, g)
    # window of the boundary before exercise i > 0: while both arms rest at down
    segs = [_segments(right), _segments(left)]
    windows: list[tuple[int, int]] = []
    wide: list[tuple[int, int]] = []
    for lo, _ in rests[1:]:
        spans = [next((s, e) for s, e, _ in arm if s <= lo < e) for arm in segs]
        still = (max(s for s, _ in spans), min(e for _, e in spans) - 1)
        windows.append(still)
        posed = [
            [(s, e) for s, e, lab in arm if lab.startswith("hold:") and lab != "hold:down"]
            for arm in segs
        ]
        before = [e for arm in posed for s, e in arm if e <= still[0]]
        after = [s for arm in posed for s, e in arm if s > still[1]]
        wide.append((max(before, default=still[0]), min(after, default=still[1] + 1) - 1))
    bounds = [(lo + hi + 1) // 2 for lo, hi in windows]
    edges = [0] + bounds + [total]
    behaviours = [(edges[i], edges[i + 1], plan[i]) for i in range(len(plan))]
    return ExerciseClip(
        angles=angles.to(torch.float32),
        fps=float(fps),
        name=name,
        segments=segs,
        behaviours=behaviours,
        behaviour_windows=wide,
        rest_windows=windows,
    )


def synthetic_exercises(
    n_sequences: int = 4,
    fps: float = 25.0,
    seed: int = 0,
    *,
    n_exercises: int = 6,
    noise_std: float = 0.01,
) -> list[ExerciseClip]:
    """Labelled clips of the exercise family (primitives and behaviours).

    Args:
        n_sequences: number of clips.
        fps: frames per second.
        seed: seeds the one ``torch.Generator`` that draws everything.
        n_exercises: exercises (behaviours) per clip.
        noise_std: standard deviation of the coloured sensor noise (radians).

    Returns:
        ``n_sequences`` clips with float32 angles :math:`(T, A=2, J=4)`, per-arm
        primitive segments and the exercise segments with their windows.

    Raises:
        ConfigError: a non-positive count, frame rate or a negative noise level.

    Example:
        >>> clips = synthetic_exercises(1, seed=0, n_exercises=2)
        >>> clips[0].angles.shape[1:], len(clips[0].behaviours)
        (torch.Size([2, 4]), 2)
    """
    _check_count("n_sequences", n_sequences)
    _check_count("n_exercises", n_exercises)
    _check_common(fps, seed, noise_std)
    g = torch.Generator().manual_seed(seed)
    return [
        _clip(g, n_exercises, float(fps), float(noise_std), f"exercises_s{seed}_{i:03d}")
        for i in range(n_sequences)
    ]
