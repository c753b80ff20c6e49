"""Tests of torchballet.data.synthetic_moves, the exercise family."""

from __future__ import annotations

import pytest
import torch

from torchballet.body.kinematics import forward_kinematics
from torchballet.data.synthetic_moves import (
    EXERCISE_POSES,
    EXERCISES,
    ExerciseClip,
    synthetic_exercises,
)
from torchballet.errors import ConfigError


def test_smoke() -> None:
    clips = synthetic_exercises(2, seed=0, n_exercises=3)
    assert len(clips) == 2
    for c in clips:
        assert isinstance(c, ExerciseClip)
        assert c.angles.dtype == torch.float32 and c.angles.shape[1:] == (2, 4)
        assert torch.isfinite(c.angles).all()


def test_same_seed_same_clips_other_seed_differs() -> None:
    a = synthetic_exercises(1, seed=3)[0]
    b = synthetic_exercises(1, seed=3)[0]
    c = synthetic_exercises(1, seed=4)[0]
    assert torch.equal(a.angles, b.angles) and a.segments == b.segments
    assert a.angles.shape != c.angles.shape or not torch.equal(a.angles, c.angles)


def test_segments_cover_every_frame(seed: int) -> None:
    for c in synthetic_exercises(2, seed=seed):
        for segs in [*c.segments, c.behaviours]:
            assert segs[0][0] == 0 and segs[-1][1] == c.n_frames
            assert all(e0 == s1 for (_, e0, _), (s1, _, _) in zip(segs, segs[1:]))
            assert all(e > s for s, e, _ in segs)


def test_labels_follow_the_grammar(seed: int) -> None:
    for c in synthetic_exercises(2, seed=seed):
        for segs in c.segments:
            for (_, _, a), (_, _, b) in zip(segs, segs[1:]):
                # holds and moves alternate, and a move starts where the hold was
                assert a.split(":")[0] != b.split(":")[0]
                if a.startswith("hold:"):
                    assert b.startswith(f"move:{a[5:]}->")
                else:
                    assert b == f"hold:{a.split('->')[1]}"
        names = [lab for _, _, lab in c.behaviours]
        assert all(n in EXERCISES for n in names)
        assert all(x != y for x, y in zip(names, names[1:]))


def test_behaviour_windows_are_rests_of_both_arms(seed: int) -> None:
    for c in synthetic_exercises(2, seed=seed):
        assert len(c.rest_windows) == len(c.behaviour_windows) == len(c.behaviours) - 1
        for (lo, hi), (wlo, whi), (start, _, _) in zip(
            c.rest_windows, c.behaviour_windows, c.behaviours[1:]
        ):
            assert wlo <= lo <= start <= hi <= whi
            for arm in range(2):
                assert set(c.labels(arm)[lo : hi + 1]) == {"hold:down"}
                # the transition window holds no pose but down
                assert not any(
                    lab.startswith("hold:") and lab != "hold:down"
                    for lab in c.labels(arm)[wlo : whi + 1]
                )


def test_held_poses_are_held_and_moves_move(seed: int) -> None:
    c = synthetic_exercises(1, seed=seed, noise_std=0.0)[0]
    x = c.angles.double()
    for arm in range(2):
        for s, e, lab in c.segments[arm]:
            seg = x[s:e, arm]
            spread = (seg - seg.mean(0)).norm(dim=1).max()
            if lab.startswith("hold:"):
                assert spread < 0.2, (lab, float(spread))
            else:
                a, b = lab[5:].split("->")
                gap = torch.tensor(EXERCISE_POSES[a]) - torch.tensor(EXERCISE_POSES[b])
                travel = (seg[-1] - x[max(s - 1, 0), arm]).norm()
                assert travel > 0.4 * gap.double().norm(), (lab, float(travel))


def test_noise_is_coloured() -> None:
    c0 = synthetic_exercises(1, seed=5, noise_std=0.0)[0]
    c1 = synthetic_exercises(1, seed=5, noise_std=0.02)[0]
    n = (c1.angles - c0.angles).double().reshape(c0.n_frames, -1)
    assert 0.015 < float(n.std()) < 0.03
    lag1 = float((n[1:] * n[:-1]).mean() / (n * n).mean())
    assert lag1 > 0.5  # AR(1), not white


def test_arm_asymmetry_modes() -> None:
    clips = synthetic_exercises(6, seed=1, n_exercises=6)
    seen = set()
    for c in clips:
        for s, e, name in c.behaviours:
            right = [lab for lab in c.labels(0)[s:e] if lab]
            left = set(c.labels(1)[s:e])
            if EXERCISES[name].arms == "still":
                assert left == {"hold:down"} and len(set(right)) > 1
                seen.add("still")
            elif EXERCISES[name].arms == "sync":
                seen.add("sync")
                assert len(left) > 1
    assert seen == {"still", "sync"}


def test_poses_point_where_named() -> None:
    a = torch.tensor([EXERCISE_POSES[k] for k in EXERCISE_POSES])
    fk = forward_kinematics(torch.stack([a, a], dim=1))  # (6, A, 3, 3)
    names = list(EXERCISE_POSES)
    upper = fk[:, 0, 1] - fk[:, 0, 0]
    fore = fk[:, 0, 2] - fk[:, 0, 1]
    up, fwd = torch.tensor([0.0, 1.0, 0.0]), torch.tensor([0.0, 0.0, 1.0])
    right = torch.tensor([-1.0, 0.0, 0.0])  # body x points to the dancer's left

    def cos(v: torch.Tensor, d: torch.Tensor) -> float:
        return float((v @ d) / v.norm())

    i = names.index
    assert cos(upper[i("down")], -up) > 0.9
    assert cos(upper[i("up")], up) > 0.9
    assert cos(upper[i("forward")], fwd) > 0.9
    assert cos(upper[i("side")], right) > 0.9
    assert cos(upper[i("flex")], right) > 0.9 and cos(fore[i("flex")], up) > 0.9
    assert cos(fore[i("chest")], -right) > 0.9
    # the left arm's mirrored angles give the mirrored pose
    assert torch.allclose(fk[:, 1, 2, 0], -fk[:, 0, 2, 0], atol=1e-5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_sequences": 0},
        {"n_exercises": 0},
        {"fps": 0.0},
        {"fps": float("nan")},
        {"noise_std": -1.0},
        {"seed": 1.5},
    ],
)
def test_bad_arguments(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        synthetic_exercises(**kwargs)
