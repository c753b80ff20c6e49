"""Tests of torchballet.learn.naming: readable primitive and behaviour names."""

from __future__ import annotations

import pytest
import torch

from torchballet.data.synthetic_moves import EXERCISE_POSES
from torchballet.errors import ShapeError
from torchballet.learn.naming import (
    ballet_positions,
    behaviour_namer,
    describe_pose,
    is_ballet,
    pose_name,
    primitive_names,
)


def _pose(name: str) -> torch.Tensor:
    return torch.tensor(EXERCISE_POSES[name], dtype=torch.float64)


@pytest.mark.parametrize(
    ("pose", "words"),
    [
        ("down", "arm down"),
        ("up", "arm up"),
        ("forward", "arm forward"),
        ("side", "arm sideways"),
        ("flex", "arm sideways, elbow bent"),
    ],
)
def test_describe_pose_directions(pose: str, words: str) -> None:
    assert describe_pose(_pose(pose)) == words


def test_describe_pose_bad_shape() -> None:
    with pytest.raises(ShapeError):
        describe_pose(torch.zeros(3))


def test_pose_name_takes_the_nearest_position_within_tolerance() -> None:
    ref = {"A": torch.zeros(4), "B": torch.ones(4)}
    assert pose_name(torch.full((4,), 0.1), ref) == "A"
    assert pose_name(torch.full((4,), 0.9), ref) == "B"
    # far from both: described instead
    assert pose_name(_pose("down"), ref) == "arm down"


def test_is_ballet() -> None:
    pos = list(ballet_positions().values())
    assert len(pos) == 4
    assert is_ballet([p + 0.05 for p in pos])
    assert not is_ballet([_pose(n) for n in ("forward", "up", "flex", "chest")])
    assert not is_ballet([])


def test_primitive_names_ballet() -> None:
    pos = ballet_positions()
    names = list(pos)
    means = [pos[names[0]].expand(6, 4), torch.stack([pos[names[0]], pos[names[2]]])]
    out = primitive_names([m.float() for m in means], ["static", "dynamic"])
    assert out == [f"hold {names[0]}", f"{names[0]} -> {names[2]}"]


def test_primitive_names_described_and_unique() -> None:
    down, side, fwd = _pose("down"), _pose("side"), _pose("forward")
    ramp = torch.linspace(0, 1, 10)[:, None]
    swing = torch.cat([down + ramp * (fwd - down) * 0.1, down + ramp.flip(0) * (fwd - down) * 0.1])
    means = [
        down.expand(5, 4),
        down.expand(5, 4) + 0.01,
        down + ramp * (side - down),
        swing,
    ]
    out = primitive_names(means, ["static", "static", "dynamic", "dynamic"], reference=None)
    assert out[0] == "hold arm down" and out[1] == "hold arm down #2"
    assert out[2] == "arm down -> arm sideways"
    assert out[3].startswith("arm down, swings forward")
    assert len(set(out)) == len(out)


def test_primitive_names_errors() -> None:
    with pytest.raises(ShapeError):
        primitive_names([torch.zeros(3, 4)], [])
    with pytest.raises(ShapeError):
        primitive_names([torch.zeros(3, 5)], ["static"])


def test_behaviour_namer() -> None:
    label = behaviour_namer(["hold arm down", "arm down -> arm up", "arm up -> arm down"])
    occ = torch.tensor([[0.3, 0.4, 0.3], [0.9, 0.05, 0.05]])
    assert label(occ) == "right: arm down -> arm up; left: hold arm down"
    # mostly held but under the share: the move names it
    assert label(torch.tensor([[0.5, 0.1, 0.4], [1.0, 0, 0]])).startswith("right: arm up -> arm")
