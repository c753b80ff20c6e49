"""Readable names for primitives and behaviours, from the poses they connect.

A learned primitive is known by symbol letters (``"move:f->g"``); this module gives
it a name a person can read:

* a held pose is named after the nearest **ballet position** (``"2nd position"``)
  when the model's held poses are ballet positions (:func:`is_ballet`), otherwise
  by the direction of the upper arm, from the body model's forward kinematics:
  ``"arm down"``, ``"arm forward"``, ``"arm high sideways, elbow bent"``,
  ``"arm up"`` (:func:`describe_pose`);
* a move by the poses at the ends of its mean trajectory, ``"arm down -> arm
  sideways"``, with the farthest pose on the way when both ends read the same
  (``"arm down -> arm forward -> arm down"``), or, when that too reads the same,
  the way the wrist goes (``"arm down, swings forward and back"``: a walk);
* a behaviour by what each arm does most of the time (:func:`behaviour_namer`):
  ``"right: arm down -> arm forward; left: holds arm down"``.

Directions are those of the right arm (arm 0); the left arm's angles are stored
mirrored, so the same words describe it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import torch

from torchballet._checks import check_shape
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ShapeError

__all__ = [
    "ballet_positions",
    "describe_pose",
    "is_ballet",
    "pose_name",
    "primitive_names",
    "behaviour_namer",
]

#: A pose within this distance (radians, Euclidean over the 4 angles) of a
#: reference position takes its name.
POSITION_TOLERANCE = 0.35
#: Elbow flexion above this (radians) reads "elbow bent".
BENT_ELBOW = 1.0


def ballet_positions() -> dict[str, torch.Tensor]:
    """The ballet arm positions of the synthetic dancer, per arm angles ``(J,)``.

    Returns:
        ``{"preparatory position": ..., "1st position": ..., ...}``.
    """
    from torchballet.data.synthetic import POSE_NAMES, STANDARD_POSES

    return {
        ("preparatory position" if n == "prep" else f"{n} position"): STANDARD_POSES[n]
        .detach()
        .to(torch.float64)
        for n in POSE_NAMES
    }


def _directions(pose: torch.Tensor, body: ArmBody | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit upper-arm and forearm directions ``(3,)`` of a right arm at ``pose``."""
    x = pose.detach().to(torch.float64).reshape(1, 1, 4).expand(1, 2, 4)
    fk = forward_kinematics(x, body)[0, 0]  # (3 joints, 3)
    upper = fk[1] - fk[0]
    fore = fk[2] - fk[1]
    return upper / upper.norm(), fore / fore.norm()


def describe_pose(pose: torch.Tensor, body: ArmBody | None = None) -> str:
    """A short description of an arm pose from the direction of its upper arm.

    Body frame: ``x`` to the dancer's left, ``y`` up, ``z`` forward; for the right
    arm "sideways" is ``-x`` and "across" is ``+x``.

    Args:
        pose: one arm's angles, shape :math:`(J=4,)` (radians).
        body: the body model; adult defaults when ``None``.

    Returns:
        e.g. ``"arm down"``, ``"arm low forward"``, ``"arm sideways, elbow bent"``,
        ``"arm up"``.

    Raises:
        ShapeError: ``pose`` is not ``(4,)``.

    Example:
        >>> describe_pose(torch.zeros(4))  # the CMU rest pose: a T-pose arm
        'arm sideways'
    """
    if not isinstance(pose, torch.Tensor):
        pose = torch.as_tensor(pose, dtype=torch.float64)
    check_shape(pose, (4,), "pose")
    upper, _ = _directions(pose, body)
    elev = math.degrees(math.asin(max(-1.0, min(1.0, float(upper[1])))))
    if elev < -60.0:
        where = "down"
    elif elev > 60.0:
        where = "up"
    else:
        side, fwd = -float(upper[0]), float(upper[2])
        az = math.degrees(math.atan2(side, fwd))  # 0 forward, 90 sideways
        if az < -25.0:
            way = "across" if fwd > -0.3 else "back"
        elif az < 25.0:
            way = "forward"
        elif az < 65.0:
            way = "diagonal"
        elif az < 115.0:
            way = "sideways"
        else:
            way = "back"
        height = "low " if elev < -25.0 else "high " if elev > 25.0 else ""
        where = height + way
    bent = ", elbow bent" if float(pose[3]) > BENT_ELBOW else ""
    return f"arm {where}{bent}"


def pose_name(
    pose: torch.Tensor,
    reference: Mapping[str, torch.Tensor] | None = None,
    *,
    tolerance: float = POSITION_TOLERANCE,
    body: ArmBody | None = None,
) -> str:
    """The name of the nearest reference position within ``tolerance``, else a description.

    Args:
        pose: one arm's angles, shape :math:`(J=4,)`.
        reference: named positions, each :math:`(J,)`; ``None``: describe only.
        tolerance: largest distance (radians) to take a position's name.
        body: the body model for :func:`describe_pose`.

    Returns:
        The name.

    Example:
        >>> pose_name(torch.zeros(4), {"T": torch.full((4,), 0.05)})
        'T'
    """
    p = pose.detach().to(torch.float64).reshape(-1)
    if reference:
        names = list(reference)
        dist = torch.stack([(p - reference[n].to(torch.float64)).norm() for n in names])
        k = int(torch.argmin(dist))
        if float(dist[k]) <= tolerance:
            return names[k]
    return describe_pose(p, body)


def _wrist_way(a: torch.Tensor, b: torch.Tensor, body: ArmBody | None) -> str:
    """Main direction of the right wrist's displacement from pose ``a`` to ``b``."""
    x = torch.stack([a, b]).to(torch.float64)[:, None, :].expand(2, 2, 4)
    wrist = forward_kinematics(x, body)[:, 0, 2]  # (2, 3)
    d = wrist[1] - wrist[0]
    axis = int(d.abs().argmax())
    sign = float(d[axis]) > 0
    return {
        (0, True): "in",
        (0, False): "out",
        (1, True): "up",
        (1, False): "down",
        (2, True): "forward",
        (2, False): "back",
    }[(axis, sign)]


def is_ballet(
    held_poses: Sequence[torch.Tensor],
    *,
    tolerance: float = POSITION_TOLERANCE,
    share: float = 0.75,
) -> bool:
    """Whether held poses are ballet positions: at least ``share`` of them near one.

    Args:
        held_poses: the mean poses of the static primitives, each :math:`(J,)`.
        tolerance: distance (radians) that counts as near.
        share: fraction of the poses that must be near a position.

    Returns:
        ``False`` when there is no held pose.
    """
    if not held_poses:
        return False
    ref = torch.stack(list(ballet_positions().values()))
    poses = torch.stack([p.detach().to(torch.float64).reshape(-1) for p in held_poses])
    near = torch.cdist(poses, ref).min(dim=1).values <= tolerance
    return float(near.double().mean()) >= share


def primitive_names(
    means: Sequence[torch.Tensor],
    kinds: Sequence[str],
    *,
    reference: Mapping[str, torch.Tensor] | None | str = "auto",
    tolerance: float = POSITION_TOLERANCE,
    body: ArmBody | None = None,
) -> list[str]:
    """Readable, unique names of primitives from their mean trajectories.

    Args:
        means: per primitive its mean trajectory, shape :math:`(L, J=4)`.
        kinds: per primitive ``"static"`` or ``"dynamic"``.
        reference: named positions to use for held poses; ``"auto"`` uses the
            ballet positions when :func:`is_ballet` says the held poses are
            ballet, ``None`` describes every pose.
        tolerance: distance (radians) to take a position's name.
        body: the body model for the descriptions.

    Returns:
        One name per primitive: ``"hold <pose>"`` for a static one, ``"<pose> ->
        <pose>"`` for a move; a repeated name gets `` #2``, `` #3``.

    Raises:
        ShapeError: ``means`` and ``kinds`` differ in length or a mean is not
            :math:`(L, 4)`.

    Example:
        >>> names = primitive_names([torch.zeros(1, 4)], ["static"], reference=None)
        >>> names
        ['hold arm sideways']
    """
    if len(means) != len(kinds):
        raise ShapeError(f"{len(means)} mean trajectories but {len(kinds)} kinds")
    for k, m in enumerate(means):
        check_shape(m, ("L", 4), f"means[{k}]")
    ref: Mapping[str, torch.Tensor] | None
    if isinstance(reference, str):
        held = [m.to(torch.float64).mean(0) for m, kind in zip(means, kinds) if kind == "static"]
        ref = ballet_positions() if is_ballet(held, tolerance=tolerance) else None
    else:
        ref = reference

    def name(p: torch.Tensor) -> str:
        return pose_name(p, ref, tolerance=tolerance, body=body)

    out: list[str] = []
    for m, kind in zip(means, kinds):
        m = m.detach().to(torch.float64)
        if kind == "static":
            out.append(f"hold {name(m.mean(0))}")
            continue
        a, b = name(m[0]), name(m[-1])
        if a == b:
            far = int((m - m[0]).norm(dim=1).argmax())
            via = name(m[far])
            if via != a:
                out.append(f"{a} -> {via} -> {b}")
            else:
                back = (m[-1] - m[0]).norm() < 0.5 * (m[far] - m[0]).norm()
                way = _wrist_way(m[0], m[far], body)
                out.append(
                    f"{a}, {'swings' if back else 'moves'} {way}{' and back' if back else ''}"
                )
        else:
            out.append(f"{a} -> {b}")
    seen: dict[str, int] = {}
    unique: list[str] = []
    for n in out:
        seen[n] = seen.get(n, 0) + 1
        unique.append(n if seen[n] == 1 else f"{n} #{seen[n]}")
    return unique


def behaviour_namer(
    names: Sequence[str], arms: Sequence[str] = ("right", "left"), *, hold_share: float = 0.6
) -> Callable[[torch.Tensor], str]:
    """A labeller of behaviours from how much each arm spends in each primitive.

    Args:
        names: readable primitive names (:func:`primitive_names`).
        arms: the arm names, in the order of the occupancy rows.
        hold_share: an arm holding one pose for at least this share of the
            behaviour "holds" it; otherwise its most used move names it.

    Returns:
        A function ``occupancy (A, K) -> str``; ``occupancy[a, k]`` is the share of
        the behaviour's frames arm ``a`` spends in primitive ``k``.

    Example:
        >>> label = behaviour_namer(["hold arm down", "arm down -> arm up"])
        >>> label(torch.tensor([[0.2, 0.8], [1.0, 0.0]]))
        'right: arm down -> arm up; left: hold arm down'
    """
    names = list(names)

    def label(occupancy: torch.Tensor) -> str:
        occ = occupancy.detach().to(torch.float64).reshape(len(arms), len(names))
        parts = []
        for a, arm in enumerate(arms):
            row = occ[a]
            holds = torch.tensor([n.startswith("hold ") for n in names])
            best = int(torch.argmax(row))
            if holds[best] and float(row[best]) >= hold_share:
                parts.append(f"{arm}: {names[best]}")
                continue
            moves = torch.where(holds, torch.zeros_like(row), row)
            k = int(torch.argmax(moves)) if float(moves.max()) > 0 else best
            parts.append(f"{arm}: {names[k]}")
        return "; ".join(parts)

    return label
