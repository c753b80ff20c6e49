"""Tests of torchballet.learn.behaviours: features, kernel change points, behaviours."""

from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.behaviours import (
    BehaviourConfig,
    _primitive_tables,
    behaviour_features,
    cluster_segments,
    find_behaviours,
    kernel_changepoints,
    longrun_variance,
    rbf_gram,
    shuffle_penalty,
)


def _regimes(seed: int, plan: list[int], seconds: float = 8.0, fps: float = 25.0) -> tuple:
    """A clip whose arms switch between a few distinct activities; true boundaries."""
    g = torch.Generator().manual_seed(seed)
    n = round(seconds * fps)
    t = torch.arange(n, dtype=torch.float64) / fps
    chunks, bounds, segs = [], [], []
    for i, r in enumerate(plan):
        x = torch.zeros(n, 2, 4, dtype=torch.float64)
        phase = float(torch.rand((), generator=g)) * 6.0
        if r == 0:  # swing both shoulders at 1 Hz
            x[:, :, 0] = 0.6 * torch.sin(2 * math.pi * t + phase)[:, None]
        elif r == 1:  # bend the elbows slowly, arms raised sideways
            x[:, :, 2] = 1.2
            x[:, :, 3] = 1.0 + 0.5 * torch.sin(2 * math.pi * 0.5 * t + phase)[:, None]
        else:  # right arm punches forward, left arm still
            x[:, 0, 0] = 1.2 * (torch.sin(2 * math.pi * 1.5 * t + phase) > 0).double()
        chunks.append(x)
        if i:
            bounds.append(i * n)
        segs.append((i * n, (i + 1) * n, r))
    x = torch.cat(chunks) + 0.03 * torch.randn(
        n * len(plan), 2, 4, generator=g, dtype=torch.float64
    )
    arm = [(s, e, k) for s, e, k in segs]
    return x.float(), bounds, [arm, arm]


# ------------------------------------------------------------------ features
def test_features_shape_and_scaling() -> None:
    x, _, segs = _regimes(0, [0, 1])
    f = behaviour_features(x, segs, 3, 25.0, step=5, features=("pose", "primitives"))
    assert f.shape == (80, 16 + 6)
    pose, prims = f[:, :16], f[:, 16:]
    assert float(pose.var(0, unbiased=False).sum()) == pytest.approx(1.0)
    assert float(prims.var(0, unbiased=False).sum()) == pytest.approx(1.0)


def test_features_groups_and_bad_segments() -> None:
    x, _, segs = _regimes(0, [0])
    assert behaviour_features(x, [], 1, 25.0, features=("pose", "motion")).shape[1] == 32
    with pytest.raises(ShapeError, match="outside"):
        behaviour_features(x, [[(0, 10_000, 0)]], 1, 25.0)
    with pytest.raises(ShapeError):
        behaviour_features(torch.zeros(10, 8), segs, 1, 25.0)


def test_primitive_tables_occupancy_and_tempo() -> None:
    segs = [[(0, 25, 1), (25, 100, 0)], [(0, 100, 2)]]
    occ, log_dur = _primitive_tables(segs, 100, 3, 25.0)
    assert occ.shape == (100, 6) and log_dur.shape == (100, 2)
    assert torch.equal(occ.sum(1), torch.full((100,), 2.0, dtype=torch.float64))
    assert occ[:25, 1].eq(1).all() and occ[25:, 0].eq(1).all() and occ[:, 5].eq(1).all()
    assert log_dur[0, 0] == pytest.approx(math.log(1.0)) and log_dur[50, 0] == pytest.approx(
        math.log(3.0)
    )
    assert log_dur[:, 1].eq(log_dur[0, 1]).all() and log_dur[0, 1] == pytest.approx(math.log(4.0))
    with pytest.raises(ShapeError, match="arm 1"):
        _primitive_tables([[(0, 100, 0)], [(0, 100, 3)]], 100, 3, 25.0)


def test_features_symmetry_is_zero_for_arms_together() -> None:
    x, _, segs = _regimes(0, [0, 1])
    x[:, 1] = x[:, 0]  # the left arm mirrors the right one exactly
    f = behaviour_features(x, segs, 3, 25.0, step=5, features=("symmetry",))
    assert f.shape == (80, 8) and float(f.abs().max()) == 0.0
    y, _, _ = _regimes(0, [2])  # right arm punches, left arm still
    g = behaviour_features(y, segs, 3, 25.0, step=5, features=("symmetry",))
    assert float(g.abs().max()) > 0.0


# ----------------------------------------------------------- change points
def test_rbf_gram_is_a_kernel() -> None:
    g = rbf_gram(torch.randn(30, 4, generator=torch.Generator().manual_seed(1)))
    assert torch.allclose(g, g.T) and torch.allclose(g.diagonal(), torch.ones(30, dtype=g.dtype))
    assert float(torch.linalg.eigvalsh(g).min()) > -1e-8
    assert torch.equal(rbf_gram(torch.zeros(4, 2)), torch.ones(4, 4, dtype=torch.float64))


def _brute_force(gram: torch.Tensor, d: int, min_size: int) -> float:
    """Least scatter with d segments by enumerating all boundary sets."""
    import itertools

    n = gram.shape[0]

    def cost(s: int, e: int) -> float:
        b = gram[s:e, s:e]
        return float(b.diagonal().sum() - b.sum() / (e - s))

    best = math.inf
    for cut in itertools.combinations(range(1, n), d - 1):
        edges = [0, *cut, n]
        if min(b - a for a, b in zip(edges, edges[1:])) < min_size:
            continue
        best = min(best, sum(cost(a, b) for a, b in zip(edges, edges[1:])))
    return best


def test_kernel_changepoints_is_exact(seed: int) -> None:
    f = torch.randn(11, 2, generator=torch.Generator().manual_seed(seed))
    g = rbf_gram(f)
    scatter, bounds = kernel_changepoints(g, 4, min_size=2)
    for d in range(1, 5):
        assert float(scatter[d - 1]) == pytest.approx(_brute_force(g, d, 2), abs=1e-9)
        assert len(bounds[d - 1]) == d - 1
    assert bool((scatter[1:] <= scatter[:-1] + 1e-12).all())


def test_kernel_changepoints_finds_a_step() -> None:
    f = torch.cat([torch.zeros(20, 1), torch.ones(15, 1)])
    _, bounds = kernel_changepoints(rbf_gram(f), 3, 1)
    assert bounds[1] == [20]


def test_kernel_changepoints_errors() -> None:
    with pytest.raises(ShapeError):
        kernel_changepoints(torch.zeros(3, 4), 2)
    with pytest.raises(ConfigError):
        kernel_changepoints(torch.eye(3), 0)


def _select(gram: torch.Tensor, c: float, d_max: int, min_size: int) -> int:
    from torchballet.learn.behaviours import _select as select

    scatter, _ = kernel_changepoints(gram, d_max, min_size)
    return select(scatter, gram.shape[0], 2.0, 5.0, c)


def test_shuffle_penalty_keeps_a_step_and_drops_noise(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(120, 3, generator=g, dtype=torch.float64)
    gram = rbf_gram(noise)
    c = shuffle_penalty(gram, 6, 20, n_shuffles=19, seed=seed)
    assert c > 0
    assert _select(gram, c, 6, 20) <= 2  # stationary: no more than a chance split
    step = noise.clone()
    step[60:] += 3.0
    gs = rbf_gram(step)
    c_step = shuffle_penalty(gs, 6, 20, n_shuffles=19, seed=seed, edges=[0, 60, 120])
    assert _select(gs, c_step, 6, 20) in (2, 3)  # the step, and at most one chance split


def test_shuffle_penalty_short_input() -> None:
    assert shuffle_penalty(torch.eye(10, dtype=torch.float64), 4, 8) == 0.0


def test_longrun_variance_iid_and_robust_to_a_change(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(400, 3, generator=g, dtype=torch.float64)
    gram = rbf_gram(noise)
    variance = 1.0 - float(gram.mean())  # the kernel variance of i.i.d. steps
    assert 0.7 * variance < longrun_variance(gram, 20) < 1.4 * variance
    step = noise.clone()
    step[200:] += 3.0  # a change point: one neighbouring difference, the median ignores it
    gs = rbf_gram(step)
    inside = 1.0 - float(gs[:200, :200].mean())  # the variance inside the first half
    assert 0.7 * inside < longrun_variance(gs, 20) < 1.4 * inside
    assert longrun_variance(gs, 20) < 0.7 * (1.0 - float(gs.mean()))  # not the total


def test_longrun_variance_grows_with_correlation(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    e = torch.randn(600, 2, generator=g, dtype=torch.float64)
    ar = torch.zeros_like(e)
    for t in range(1, 600):  # AR(1), correlation time about 10 steps
        ar[t] = 0.9 * ar[t - 1] + math.sqrt(1 - 0.81) * e[t]
    iid = longrun_variance(rbf_gram(e), 30)
    assert longrun_variance(rbf_gram(ar), 30) > 3.0 * iid


def test_longrun_variance_too_few_blocks() -> None:
    assert longrun_variance(torch.eye(10, dtype=torch.float64), 6) == 0.0


def test_cluster_segments_recurring() -> None:
    f = torch.cat([torch.zeros(10, 1), 2 * torch.ones(10, 1), torch.zeros(10, 1) + 0.05])
    gram = torch.exp(-torch.cdist(f, f).square()).double()
    assert cluster_segments(gram, [0, 10, 20, 30], 1.0) == [0, 1, 0]
    assert cluster_segments(gram, [0, 10, 20, 30], 0.0) == [0, 1, 2]
    assert cluster_segments(gram, [0, 10, 20, 30], 100.0) == [0, 0, 0]


# ---------------------------------------------------------------- behaviours
def test_find_behaviours_smoke() -> None:
    x, _, segs = _regimes(0, [0, 1])
    res = find_behaviours(x, segs, 3, 25.0)
    assert res.segments[0][0] == 0 and res.segments[-1][1] == x.shape[0]
    assert all(e0 == s1 for (_, e0, _), (s1, _, _) in zip(res.segments, res.segments[1:]))
    assert len(res.clusters) == len(res.segments)


def test_find_behaviours_recovers_regimes(seed: int) -> None:
    plan = [0, 1, 2, 0, 1]
    x, bounds, segs = _regimes(seed, plan)
    res = find_behaviours(x, segs, 3, 25.0)
    found = [s for s, _, _ in res.segments[1:]]
    assert len(found) == len(bounds)
    assert all(abs(a - b) <= 12 for a, b in zip(found, bounds))  # +-0.5 s
    # recurring activities share a label, different ones do not
    labels = [lab for _, _, lab in res.segments]
    assert labels[0] == labels[3] and labels[1] == labels[4]
    assert len(set(labels[:3])) == 3


def test_find_behaviours_stationary_clip_is_one_behaviour(seed: int) -> None:
    x, _, segs = _regimes(seed, [0, 0, 0])
    res = find_behaviours(x, segs, 3, 25.0)
    assert len(res.segments) == 1


def test_find_behaviours_shuffle_calibration_recovers_regimes(seed: int) -> None:
    x, bounds, segs = _regimes(seed, [0, 1, 2, 0, 1])
    cfg = BehaviourConfig(
        calibration="shuffle", features=("pose", "primitives"), context_s=0.1, block_s=1.0
    )
    res = find_behaviours(x, segs, 3, 25.0, config=cfg)
    found = [s for s, _, _ in res.segments[1:]]
    assert len(found) == len(bounds) and all(abs(a - b) <= 12 for a, b in zip(found, bounds))


def test_find_behaviours_short_clip_is_one_behaviour() -> None:
    x, _, segs = _regimes(0, [0, 2], seconds=2.0)  # 4 s: under two 2.5-s blocks
    res = find_behaviours(x, [[(0, 100, 0)]] * 2, 1, 25.0)
    assert [(s, e) for s, e, _ in res.segments] == [(0, 100)]


def test_find_behaviours_ballet_styles(seed: int) -> None:
    """The tuning data: styles of synthetic ballet, with the true primitives."""
    from torchballet.evaluate.learning import ballet_behaviour_clips
    from torchballet.evaluate.segmentation import boundaries_of, boundary_scores

    # stretches of 5-8 moves: shorter ones, where many 2.5-s blocks straddle a
    # change, are the level's known weak spot (docs/results/learning.md)
    bc = ballet_behaviour_clips(1, seed=seed, n_behaviours=(3, 3), n_moves=(5, 8))[0]
    names: dict[str, int] = {}
    segs = [
        [(s, e, names.setdefault(lab, len(names))) for s, e, lab in arm] for arm in bc.clip.segments
    ]
    res = find_behaviours(bc.clip.angles, segs, len(names), bc.clip.fps)
    assert abs(len(res.segments) - 3) <= 1
    true = boundaries_of(bc.behaviours)
    assert boundary_scores(boundaries_of(res.segments), true, windows=bc.windows)["f1"] >= 0.6


def test_find_behaviours_same_seed_same_result() -> None:
    x, _, segs = _regimes(4, [0, 2, 1])
    a = find_behaviours(x, segs, 3, 25.0)
    b = find_behaviours(x, segs, 3, 25.0)
    assert a == b


def test_find_behaviours_namer_labels_are_unique() -> None:
    x, _, segs = _regimes(2, [0, 1, 2])
    res = find_behaviours(x, segs, 3, 25.0, namer=lambda occ: "same")
    labels = {lab for _, _, lab in res.segments}
    assert len(labels) == len({c for c in res.clusters})


def test_find_behaviours_long_clip_bounds_points() -> None:
    x, _, segs = _regimes(0, [0, 1], seconds=40.0)
    res = find_behaviours(x, segs, 3, 25.0, config=BehaviourConfig(max_points=200))
    assert math.ceil(x.shape[0] / res.step) <= 200


def test_find_behaviours_bad_input() -> None:
    x, _, segs = _regimes(0, [0])
    bad = x.clone()
    bad[7, 1, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="7"):
        find_behaviours(bad, segs, 3, 25.0)
    with pytest.raises(ValueRangeError):
        find_behaviours(x, segs, 3, 0.0)
    with pytest.raises(ShapeError):
        find_behaviours(x[:, 0], segs, 3, 25.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"context_s": 0.0},
        {"min_s": -1.0},
        {"max_behaviours": 0},
        {"features": ("pose", "colour")},
        {"features": ()},
        {"block_s": 0.0},
        {"n_shuffles": 0},
        {"recalibrate": -1},
        {"start_quantile": 1.5},
        {"max_points": 3},
        {"calibration": "slope"},
        {"penalty_scale": 0.0},
    ],
)
def test_config_errors(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        BehaviourConfig(**kwargs)


# ------------------------------------------------------------ in fit_clips
@pytest.fixture(scope="module")
def exercise_model():  # type: ignore[no-untyped-def]
    from torchballet.data.synthetic_moves import synthetic_exercises
    from torchballet.learn import fit_clips

    clips = synthetic_exercises(2, seed=11, n_exercises=3)
    clips[1] = clips[1].resample(30.0)  # another frame rate: resampled for fitting
    return clips, fit_clips(clips, n_clusters=16, n_symbols=10)


def test_fit_clips_gives_behaviour_segments(exercise_model) -> None:  # type: ignore[no-untyped-def]
    clips, model = exercise_model
    assert len(model.behaviour_segments) == len(clips)
    for c, segs in zip(clips, model.behaviour_segments):
        # covering each clip at its own frame rate, end exclusive, readable labels
        assert segs[0][0] == 0 and segs[-1][1] == c.n_frames
        assert all(e0 == s1 for (_, e0, _), (s1, _, _) in zip(segs, segs[1:]))
        assert all(lab.startswith("right: ") and "; left: " in lab for _, _, lab in segs)
    assert all(not p.name.startswith(("move:", "static:")) for p in model.primitives)


def test_fit_clips_single_clip_and_options() -> None:
    from torchballet.data.synthetic_moves import synthetic_exercises
    from torchballet.learn import fit_clips

    clip = synthetic_exercises(1, seed=12, n_exercises=2)[0]
    model = fit_clips([clip], n_clusters=12, n_symbols=8)
    assert len(model.behaviour_segments) == 1
    off = fit_clips([clip], n_clusters=12, n_symbols=8, behaviours=False, readable_names=False)
    assert off.behaviour_segments == []
    assert any(p.name.startswith(("move:", "static:")) for p in off.primitives)


def test_behaviour_segments_survive_save_load(exercise_model, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from torchballet.learn import MotionModel

    _, model = exercise_model
    model.save(tmp_path / "m.pt")
    back = MotionModel.load(tmp_path / "m.pt")
    assert back.behaviour_segments == model.behaviour_segments


# ------------------------------------------------------------ tuning data
def test_ballet_behaviour_clips_are_labelled() -> None:
    from torchballet.evaluate.learning import BALLET_STYLES, ballet_behaviour_clips

    clips = ballet_behaviour_clips(2, seed=5, fps=30.0)
    again = ballet_behaviour_clips(2, seed=5, fps=30.0)
    for bc, bc2 in zip(clips, again):
        assert torch.equal(bc.clip.angles, bc2.clip.angles)  # same seed, same clip
        t_n = bc.clip.n_frames
        behs = bc.behaviours
        assert behs[0][0] == 0 and behs[-1][1] == t_n
        assert all(e0 == s1 for (_, e0, _), (s1, _, _) in zip(behs, behs[1:]))
        assert all(a[2] != b[2] and a[2] in BALLET_STYLES for a, b in zip(behs, behs[1:]))
        assert len(bc.windows) == len(behs) - 1
        assert all(lo <= s <= hi for (lo, hi), (s, _, _) in zip(bc.windows, behs[1:]))
        for arm in bc.clip.segments:  # the true primitives still cover the clip
            assert arm[0][0] == 0 and arm[-1][1] == t_n
            assert all(e0 == s1 for (_, e0, _), (s1, _, _) in zip(arm, arm[1:]))
        # no jump at a join: the blend starts from the previous last frame
        for s, _, _ in behs[1:]:
            assert float((bc.clip.angles[s] - bc.clip.angles[s - 1]).abs().max()) < 0.1
