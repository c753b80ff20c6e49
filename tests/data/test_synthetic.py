from __future__ import annotations

import math

import pytest
import torch

import torchballet
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.data import (
    BALLET_GRAMMAR,
    POSE_NAMES,
    STANDARD_POSES,
    LabeledClip,
    SyntheticBalletConfig,
    synthetic_ballet,
    synthetic_ballet_clip,
)
from torchballet.data.synthetic import ELBOW_RANGE
from torchballet.errors import ConfigError

BODY = ArmBody()
# Top of the drawn head (torchballet.report.poses): neck 0.08 m plus the head's diameter.
HEAD_TOP = 0.08 + 2 * BODY.head_radius


def _fk(name: str) -> torch.Tensor:
    """(A, 3, 3) shoulder, elbow, wrist of both arms in pose ``name``."""
    return forward_kinematics(STANDARD_POSES[name].expand(2, 4).unsqueeze(0))[0]


def _pose_of(x: torch.Tensor) -> str:
    """The standard pose nearest to angles ``x`` of shape (J,)."""
    d = {n: float((x - p).norm()) for n, p in STANDARD_POSES.items()}
    return min(d, key=d.__getitem__)


# --- standard poses ---------------------------------------------------------------


def test_standard_poses_cardinality():
    assert tuple(STANDARD_POSES) == POSE_NAMES == ("prep", "1st", "2nd", "3rd")
    for p in STANDARD_POSES.values():
        assert p.shape == (4,) and p.dtype == torch.float32
        assert ELBOW_RANGE[0] <= float(p[3]) <= ELBOW_RANGE[1]


def test_standard_poses_mirror_symmetric():
    for name in POSE_NAMES:
        fk = _fk(name)
        mirrored = fk[1] * torch.tensor([-1.0, 1.0, 1.0])
        torch.testing.assert_close(fk[0], mirrored, atol=1e-5, rtol=0)


def test_prep_wrists_low_in_front_near_hips():
    _, elbow, wrist = _fk("prep")[0]
    assert wrist[1] < -0.4  # well below the shoulder, near the hips (torso 0.55 m)
    assert wrist[2] > 0.05  # in front of the body
    assert abs(float(wrist[0])) < BODY.shoulder_half_width  # inside the shoulder line
    assert elbow[1] < -0.2 and abs(float(elbow[0])) > BODY.shoulder_half_width  # rounded


def test_first_wrists_in_front_at_chest_height_near_midline():
    _, elbow, wrist = _fk("1st")[0]
    assert -0.35 < wrist[1] < -0.1  # chest / stomach height
    assert wrist[2] > 0.25  # in front
    assert abs(float(wrist[0])) < 0.1  # hands near each other
    assert elbow[2] > 0.1 and abs(float(elbow[0])) > BODY.shoulder_half_width


def test_second_wrists_lateral_at_shoulder_height():
    shoulder, elbow, wrist = _fk("2nd")[0]
    assert wrist[0] < shoulder[0] - 0.45  # stretched out beyond the shoulder
    assert -0.2 < wrist[1] < 0.0  # slightly below shoulder height
    assert 0.0 < wrist[2] < 0.3  # slightly forward
    assert 0.05 < float(STANDARD_POSES["2nd"][3]) < 0.5  # elbow soft, not locked


def test_third_wrists_above_head_slightly_forward():
    _, elbow, wrist = _fk("3rd")[0]
    assert wrist[1] > HEAD_TOP + 0.05
    assert elbow[1] > 0.1
    assert abs(float(wrist[0])) < 0.15  # hands above the head
    assert 0.0 < wrist[2] < 0.3  # slightly forward


def test_grammar_rows_are_distributions():
    for a, row in BALLET_GRAMMAR.items():
        assert a in POSE_NAMES and a not in row
        assert set(row) <= set(POSE_NAMES)
        assert math.isclose(sum(row.values()), 1.0)


# --- synthetic_ballet ---------------------------------------------------------------


def test_smoke_shapes_dtype_fps():
    clips = synthetic_ballet(3, fps=30.0, seed=0, n_moves=5)
    assert len(clips) == 3
    for c in clips:
        assert isinstance(c, LabeledClip)
        assert c.angles.dtype == torch.float32 and c.angles.shape[1:] == (2, 4)
        assert c.fps == 30.0
        assert torch.isfinite(c.angles).all()
        assert sum(lab.startswith("move:") for *_, lab in c.segments[0]) == 5
    assert len({c.name for c in clips}) == 3


def test_top_level_export():
    assert torchballet.synthetic_ballet is synthetic_ballet
    assert torchballet.synthetic_ballet_clip is synthetic_ballet_clip


def test_deterministic_per_seed(seed):
    a = synthetic_ballet(4, seed=seed, n_moves=6)
    b = synthetic_ballet(4, seed=seed, n_moves=6)
    for x, y in zip(a, b):
        assert torch.equal(x.angles, y.angles)
        assert x.segments == y.segments


def test_different_seeds_differ(seed):
    a = synthetic_ballet(2, seed=seed, n_moves=6)
    b = synthetic_ballet(2, seed=seed + 10, n_moves=6)
    assert any(
        x.angles.shape != y.angles.shape or not torch.equal(x.angles, y.angles)
        for x, y in zip(a, b)
    )


def test_does_not_touch_global_rng():
    torch.manual_seed(123)
    before = torch.rand(3)
    torch.manual_seed(123)
    synthetic_ballet(2, seed=5, n_moves=4)
    assert torch.equal(torch.rand(3), before)


def _check_coverage(clip: LabeledClip) -> None:
    for arm in range(2):
        segs = clip.segments[arm]
        assert segs[0][0] == 0 and segs[-1][1] == clip.n_frames
        for (_, e0, _), (s1, _, _) in zip(segs, segs[1:]):
            assert e0 == s1
        for s, e, lab in segs:
            assert e > s
            assert lab.startswith(("hold:", "move:"))
        # Holds and moves alternate, starting and ending with a hold.
        kinds = [lab.split(":")[0] for *_, lab in segs]
        assert kinds[::2] == ["hold"] * len(kinds[::2])
        assert kinds[1::2] == ["move"] * len(kinds[1::2])
        assert "" not in clip.labels(arm)


def test_segments_cover_every_frame_once(seed):
    for clip in synthetic_ballet(5, seed=seed):
        _check_coverage(clip)


def test_segment_labels_chain_and_follow_grammar(seed):
    for clip in synthetic_ballet(5, seed=seed):
        for arm in range(2):
            segs = clip.segments[arm]
            for i in range(1, len(segs), 2):
                a, b = segs[i][2][5:].split("->")
                assert segs[i - 1][2] == f"hold:{a}"
                assert segs[i + 1][2] == f"hold:{b}"
                assert b in BALLET_GRAMMAR[a]


def test_labels_match_motion(seed):
    clips = synthetic_ballet(4, seed=seed, noise_std=0.01)
    for clip in clips:
        x = clip.angles.double()
        for arm in range(2):
            for s, e, lab in clip.segments[arm]:
                if lab.startswith("hold:"):
                    pose = lab[5:]
                    mean = x[s:e, arm].mean(dim=0)
                    assert _pose_of(mean) == pose
                    assert float((mean - STANDARD_POSES[pose].double()).norm()) < 0.35
                else:
                    a, b = lab[5:].split("->")
                    assert _pose_of(x[s, arm]) == a
                    assert _pose_of(x[e - 1, arm]) == b


def test_holds_still_moves_fast(seed):
    clips = synthetic_ballet(4, seed=seed, noise_std=0.0)
    hold_speed, move_speed = [], []
    for clip in clips:
        v = clip.angles.diff(dim=0).norm(dim=-1)  # (T-1, A)
        for arm in range(2):
            for s, e, lab in clip.segments[arm]:
                # Velocity between frames strictly inside the segment.
                inner = v[s : e - 1, arm]
                (hold_speed if lab.startswith("hold:") else move_speed).append(inner)
    # Without noise a hold is exactly constant.
    assert float(torch.cat(hold_speed).max()) == 0.0
    assert float(torch.cat(move_speed).mean()) > 0.02


def test_noisy_holds_slower_than_moves(seed):
    clips = synthetic_ballet(4, seed=seed, noise_std=0.01)
    hold, move = [], []
    for clip in clips:
        v = clip.angles.diff(dim=0).norm(dim=-1)
        for arm in range(2):
            for s, e, lab in clip.segments[arm]:
                (hold if lab.startswith("hold:") else move).append(v[s : e - 1, arm])
    assert float(torch.cat(move).mean()) > 2 * float(torch.cat(hold).mean())


def test_moves_are_curved():
    """The mid-move frame is off the straight chord between the move's end frames."""
    clip = synthetic_ballet(1, seed=0, noise_std=0.0)[0]
    for s, e, lab in clip.segments[0]:
        if lab.startswith("move:"):
            a, b = clip.angles[s - 1, 0].double(), clip.angles[e, 0].double()
            m = clip.angles[(s + e) // 2, 0].double()
            chord = (b - a) / (b - a).norm()
            off = (m - a) - ((m - a) @ chord) * chord
            assert float(off.norm()) > 0.15


def test_hold_durations_vary(seed):
    clips = synthetic_ballet(5, fps=25.0, seed=seed)
    holds = [e - s for c in clips for s, e, lab in c.segments[0] if lab.startswith("hold:")]
    assert sum(h > 0.5 * 25 for h in holds) >= 5
    assert sum(h < 0.5 * 25 for h in holds) >= 5


def test_move_durations_vary_about_nominal(seed):
    cfg = SyntheticBalletConfig()
    clips = synthetic_ballet(5, fps=25.0, seed=seed, config=cfg)
    moves = torch.tensor(
        [e - s for c in clips for s, e, lab in c.segments[0] if lab.startswith("move:")],
        dtype=torch.float64,
    )
    nominal = cfg.move_duration * 25.0
    lo, hi = nominal * (1 - cfg.speed_variation), nominal * (1 + cfg.speed_variation)
    assert float(moves.min()) >= math.floor(lo) and float(moves.max()) <= math.ceil(hi)
    assert float(moves.std()) > 1.0


def test_elbow_in_human_range(seed):
    for clip in synthetic_ballet(4, seed=seed):
        elbow = clip.angles[..., 3]
        assert float(elbow.min()) >= ELBOW_RANGE[0] and float(elbow.max()) <= ELBOW_RANGE[1]


def test_arms_copy_or_differ(seed):
    clips = synthetic_ballet(30, seed=seed, n_moves=4)
    same = [[lab for *_, lab in c.segments[0]] == [lab for *_, lab in c.segments[1]] for c in clips]
    assert any(same) and not all(same)


def test_copying_left_arm_lags_a_little(seed):
    cfg = SyntheticBalletConfig(copy_prob=1.0, max_lag=0.12)
    for clip in synthetic_ballet(6, fps=25.0, seed=seed, config=cfg):
        r, l = clip.segments
        assert [x[2] for x in r] == [x[2] for x in l]
        lags = {sl - sr for (sr, _, _), (sl, _, _) in zip(r[1:], l[1:])}
        assert len(lags) == 1 and 0 <= lags.pop() <= 3


def test_independent_left_arm_differs(seed):
    cfg = SyntheticBalletConfig(copy_prob=0.0)
    clips = synthetic_ballet(6, seed=seed, config=cfg)
    assert all(c.segments[0] != c.segments[1] for c in clips)
    for c in clips:
        _check_coverage(c)


def test_noise_level(seed):
    clean = synthetic_ballet(2, seed=seed, noise_std=0.0)
    noisy = synthetic_ballet(2, seed=seed, noise_std=0.02)
    for c, n in zip(clean, noisy):
        assert c.segments == n.segments  # the noise is drawn after the plan
    # Clean holds are constant, so the within-hold spread is the sensor noise.
    spread = []
    for n in noisy:
        for s, e, lab in n.segments[0]:
            if lab.startswith("hold:") and e - s >= 10:
                spread.append(n.angles[s:e, 0].std(dim=0))
    est = float(torch.stack(spread).mean())
    assert 0.012 < est < 0.028


# --- synthetic_ballet_clip -----------------------------------------------------------


@pytest.mark.parametrize("n_frames", [1, 7, 60, 300])
def test_clip_exact_length(n_frames, seed):
    clip = synthetic_ballet_clip(n_frames, seed=seed)
    assert clip.angles.shape == (n_frames, 2, 4)
    _check_coverage(clip)


def test_clip_deterministic_and_has_moves(seed):
    a, b = synthetic_ballet_clip(300, seed=seed), synthetic_ballet_clip(300, seed=seed)
    assert torch.equal(a.angles, b.angles) and a.segments == b.segments
    assert sum(lab.startswith("move:") for *_, lab in a.segments[0]) >= 3
    c = synthetic_ballet_clip(300, seed=seed + 1)
    assert not torch.equal(a.angles, c.angles)


# --- bad input -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_sequences": 0},
        {"n_sequences": 2.5},
        {"fps": 0.0},
        {"fps": -25.0},
        {"fps": float("nan")},
        {"seed": 1.5},
        {"n_moves": 0},
        {"noise_std": -0.1},
        {"noise_std": float("inf")},
    ],
)
def test_exception_bad_arguments(kwargs):
    with pytest.raises(ConfigError):
        synthetic_ballet(**kwargs)


@pytest.mark.parametrize("kwargs", [{"n_frames": 0}, {"fps": 0}, {"noise_std": -1.0}])
def test_exception_bad_clip_arguments(kwargs):
    with pytest.raises(ConfigError):
        synthetic_ballet_clip(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"move_duration": 0.0},
        {"speed_variation": 1.0},
        {"hold_short": (0.5, 0.2)},
        {"hold_long": (0.0, 1.0)},
        {"long_hold_prob": 1.5},
        {"pose_jitter": -0.1},
        {"copy_prob": -0.1},
        {"max_lag": float("nan")},
        {"start_pose": "4th"},
    ],
)
def test_exception_bad_config(kwargs):
    with pytest.raises(ConfigError, match="SyntheticBalletConfig"):
        SyntheticBalletConfig(**kwargs)
