from __future__ import annotations

import numpy as np
import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, TorchballetError, ValueRangeError
from torchballet.learn.quantize import (
    SYMBOLS,
    fcm_init,
    fcm_memberships,
    fuzzy_cmeans,
    labels_to_runs,
    merge_clusters,
    smooth_labels,
    symbolize,
)


def numpy_fcm(
    X: np.ndarray, centers: np.ndarray, m: float, max_iter: int, tol: float
) -> np.ndarray:
    """Independent Bezdek FCM in numpy: memberships from centres, then centres."""
    V = centers.copy()
    for _ in range(max_iter):
        d = np.sqrt(((X[:, None, :] - V[None, :, :]) ** 2).sum(-1))
        d = np.maximum(d, 1e-12)
        ratio = (d[:, :, None] / d[:, None, :]) ** (2.0 / (m - 1.0))
        U = 1.0 / ratio.sum(-1)
        W = U**m
        V_new = (W.T @ X) / W.sum(0)[:, None]
        shift = np.abs(V_new - V).max()
        V = V_new
        if shift <= tol:
            break
    return V


def blobs(
    gen: torch.Generator, n_per: int = 40, centers=((0, 0, 0, 0), (3, 0, 0, 0), (0, 3, 0, 0))
):
    c = torch.tensor(centers, dtype=torch.float64)
    x = c.repeat_interleave(n_per, 0)
    return x + 0.3 * torch.randn(x.shape, generator=gen, dtype=torch.float64)


# ---------------------------------------------------------------- fuzzy C-means


def test_fcm_smoke():
    X = blobs(torch.Generator().manual_seed(0)).float()
    res = fuzzy_cmeans(X, 3, generator=torch.Generator().manual_seed(0))
    assert res.centers.shape == (3, 4)
    assert res.memberships.shape == (120, 3)
    assert res.centers.dtype == torch.float32
    assert torch.allclose(res.memberships.sum(1), torch.ones(120), atol=1e-5)
    assert res.n_iter >= 1


def test_fcm_matches_numpy(seed):
    gen = torch.Generator().manual_seed(seed)
    X = blobs(gen)
    init = fcm_init(X, 4, generator=torch.Generator().manual_seed(seed))
    res = fuzzy_cmeans(X, 4, m=2.0, max_iter=300, tol=1e-9, init=init)
    ref = numpy_fcm(X.numpy(), init.numpy(), 2.0, 300, 1e-9)
    assert np.allclose(res.centers.numpy(), ref, atol=1e-4)


def test_fcm_matches_numpy_other_fuzzifier():
    X = blobs(torch.Generator().manual_seed(5))
    init = X[[0, 50, 100]].clone()
    res = fuzzy_cmeans(X, 3, m=1.6, max_iter=500, tol=1e-10, init=init)
    ref = numpy_fcm(X.numpy(), init.numpy(), 1.6, 500, 1e-10)
    assert np.allclose(res.centers.numpy(), ref, atol=1e-4)


def test_fcm_objective_decreases(seed):
    X = blobs(
        torch.Generator().manual_seed(seed), centers=((0, 0, 0, 0), (1, 1, 0, 0), (2, 0, 1, 0))
    )
    res = fuzzy_cmeans(X, 5, tol=0.0, max_iter=60, generator=torch.Generator().manual_seed(seed))
    h = np.array(res.objective_history)
    assert len(h) >= 2
    assert np.all(np.diff(h) <= 1e-9 * np.abs(h[:-1]) + 1e-12)
    assert res.objective == pytest.approx(h[-1])


def test_fcm_same_seed_same_result():
    X = blobs(torch.Generator().manual_seed(1))
    a = fuzzy_cmeans(X, 3, generator=torch.Generator().manual_seed(4))
    b = fuzzy_cmeans(X, 3, generator=torch.Generator().manual_seed(4))
    assert torch.equal(a.centers, b.centers)


def test_fcm_finds_blobs(seed):
    X = blobs(torch.Generator().manual_seed(seed))
    res = fuzzy_cmeans(X, 3, generator=torch.Generator().manual_seed(seed))
    truth = torch.tensor([[0.0, 0, 0, 0], [3, 0, 0, 0], [0, 3, 0, 0]], dtype=torch.float64)
    d = torch.cdist(truth, res.centers).min(1).values
    assert bool((d < 0.5).all())


def test_memberships_on_center():
    c = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    u = fcm_memberships(torch.tensor([[0.0, 0.0], [0.5, 0.0]]), c)
    assert torch.allclose(u, torch.tensor([[1.0, 0.0], [0.5, 0.5]]))


def test_fcm_exception():
    with pytest.raises(ShapeError):
        fuzzy_cmeans(torch.zeros(5), 2)
    with pytest.raises(ConfigError):
        fuzzy_cmeans(torch.zeros(5, 2), 6)
    with pytest.raises(ConfigError):
        fuzzy_cmeans(torch.randn(5, 2), 2, m=1.0)
    with pytest.raises(ValueRangeError, match="row 3"):
        x = torch.randn(5, 2)
        x[3, 1] = float("nan")
        fuzzy_cmeans(x, 2)
    with pytest.raises(ShapeError):
        fuzzy_cmeans(torch.randn(5, 2), 2, init=torch.zeros(3, 2))


# ---------------------------------------------------------------- merging


def test_merge_closest_pair_first():
    c = torch.tensor([[0.0], [0.1], [5.0], [10.0]])
    u = torch.full((8, 4), 0.25)
    mc, mu = merge_clusters(c, u, 3)
    assert mc.shape == (3, 1) and mu.shape == (8, 3)
    assert torch.allclose(mc[:, 0], torch.tensor([0.05, 5.0, 10.0]))
    assert torch.allclose(mu.sum(1), torch.ones(8))
    mc2, _ = merge_clusters(c, u, 1, merge_distance=1.0)
    assert mc2.shape[0] == 3  # stops once the closest pair is farther than 1


# ---------------------------------------------------------------- anti-chatter


def test_smooth_labels_held_pose_near_boundary(seed):
    gen = torch.Generator().manual_seed(seed)
    centers = torch.tensor([[0.0], [1.0], [3.0]], dtype=torch.float64)
    held = 0.5 + 0.03 * torch.randn(200, 1, generator=gen, dtype=torch.float64)
    u = fcm_memberships(held, centers)
    raw = torch.argmax(u, 1)
    assert len(labels_to_runs(raw)) > 5  # the raw labels chatter
    lab = smooth_labels(u, margin=0.1, min_dwell=3)
    assert len(labels_to_runs(lab)) == 1


def test_smooth_labels_min_dwell_absorbs_blip():
    u = torch.zeros(20, 3)
    u[:, 0] = 1.0
    u[10:12] = torch.tensor([0.0, 0.2, 0.8])  # a 2-frame blip to symbol 2
    u[10:12, 0] = 0.3
    u[10:12, 2] = 0.7
    u[10:12, 1] = 0.0
    lab = smooth_labels(u, margin=0.0, min_dwell=3)
    assert lab.tolist() == [0] * 20
    assert smooth_labels(u, margin=0.0, min_dwell=1).tolist()[10:12] == [2, 2]


def path_sequence(gen: torch.Generator, poses: torch.Tensor, noise: float) -> torch.Tensor:
    """Hold each pose ~8 frames, move ~10 frames to the next, with noise and jitter."""
    frames = []
    for k in range(len(poses)):
        hold = 6 + int(torch.randint(0, 5, (1,), generator=gen))
        frames.append(poses[k].expand(hold, -1))
        if k + 1 < len(poses):
            n = 8 + int(torch.randint(0, 5, (1,), generator=gen))
            a = torch.linspace(0, 1, n + 2, dtype=torch.float64)[1:-1, None]
            frames.append((1 - a) * poses[k] + a * poses[k + 1])
    x = torch.cat(frames)
    return x + noise * torch.randn(x.shape, generator=gen, dtype=torch.float64)


def test_noisy_repeats_give_identical_words(seed):
    gen = torch.Generator().manual_seed(seed)
    poses = torch.tensor(
        [[0, 0, 0, 0], [1.5, 0, 0, 0], [1.5, 1.5, 0, 0], [0, 1.5, 1.0, 0], [0, 0, 1.0, 1.2]],
        dtype=torch.float64,
    )
    seqs = [path_sequence(gen, poses, 0.04) for _ in range(5)]
    sym = symbolize(
        seqs, n_clusters=20, n_symbols=8, min_dwell=4, generator=torch.Generator().manual_seed(seed)
    )
    assert len(set(sym.sentences)) == 1, sym.sentences


# ---------------------------------------------------------------- symbolize


def test_symbolize_smoke_and_consistency():
    gen = torch.Generator().manual_seed(0)
    poses = torch.randn(6, 4, generator=gen, dtype=torch.float64) * 2
    seqs = [
        path_sequence(gen, poses[torch.randperm(6, generator=gen)], 0.05).float() for _ in range(3)
    ]
    sym = symbolize(seqs, n_clusters=12, n_symbols=5, min_dwell=3)
    assert sym.centers.shape == (5, 4)
    assert len(sym.labels) == len(sym.sentences) == len(sym.runs) == len(sym.memberships) == 3
    for seq, lab, sent, runs, u in zip(seqs, sym.labels, sym.sentences, sym.runs, sym.memberships):
        assert lab.shape == (seq.shape[0],) and lab.dtype == torch.long
        assert u.shape == (seq.shape[0], 5)
        assert len(runs) == len(sent)
        assert runs[0][0] == 0 and runs[-1][1] == seq.shape[0]
        for (s, e, k), letter in zip(runs, sent):
            assert SYMBOLS[k] == letter and e - s >= 3
            assert bool((lab[s:e] == k).all())
        assert all(a != b for a, b in zip(sent, sent[1:]))  # repeats collapsed
    assert sym.sentences[0][0] == "a"


def test_symbolize_same_seed_same_result():
    gen = torch.Generator().manual_seed(2)
    seqs = [torch.randn(60, 4, generator=gen) for _ in range(2)]
    a = symbolize(seqs, n_clusters=10, n_symbols=4, generator=torch.Generator().manual_seed(1))
    b = symbolize(seqs, n_clusters=10, n_symbols=4, generator=torch.Generator().manual_seed(1))
    assert a.sentences == b.sentences and torch.equal(a.centers, b.centers)


def test_symbolize_exception():
    good = torch.randn(30, 4)
    with pytest.raises(ConfigError):
        symbolize([])
    with pytest.raises(ShapeError, match="same J"):
        symbolize([good, torch.randn(30, 3)], n_clusters=5, n_symbols=3)
    bad = good.clone()
    bad[7, 2] = float("inf")
    with pytest.raises(ValueRangeError, match=r"sequences\[1\].*frame 7"):
        symbolize([good, bad], n_clusters=5, n_symbols=3)
    with pytest.raises(ValueRangeError, match="at least 3"):
        symbolize([good, torch.randn(2, 4)], n_clusters=5, n_symbols=3, min_dwell=3)
    with pytest.raises(ConfigError, match="n_symbols"):
        symbolize([good], n_symbols=1)
    with pytest.raises(ShapeError):
        symbolize([torch.randn(30)], n_clusters=5, n_symbols=3)
    with pytest.raises(TorchballetError):
        symbolize([good], n_clusters=2, n_symbols=3)


def test_smooth_labels_keeps_real_back_and_forth(seed):
    gen = torch.Generator().manual_seed(seed)
    centers = torch.tensor([[0.0], [1.0], [3.0]], dtype=torch.float64)
    a = torch.linspace(0, 1, 8, dtype=torch.float64)[:, None]
    hold0, hold1 = torch.zeros(10, 1, dtype=torch.float64), torch.ones(10, 1, dtype=torch.float64)
    x = torch.cat([hold0, a, hold1, 1 - a, hold0, a, hold1])
    x = x + 0.03 * torch.randn(x.shape, generator=gen, dtype=torch.float64)
    lab = smooth_labels(fcm_memberships(x, centers), margin=0.1, min_dwell=3)
    assert [r[2] for r in labels_to_runs(lab)] == [0, 1, 0, 1]


def test_smooth_labels_collapse_is_what_removes_boundary_chatter():
    gen = torch.Generator().manual_seed(0)
    centers = torch.tensor([[0.0], [1.0], [3.0]], dtype=torch.float64)
    held = 0.5 + 0.03 * torch.randn(200, 1, generator=gen, dtype=torch.float64)
    u = fcm_memberships(held, centers)
    assert len(labels_to_runs(smooth_labels(u, chatter_ratio=None))) > 1
    assert len(labels_to_runs(smooth_labels(u))) == 1
