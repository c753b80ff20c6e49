import math

import pytest
import torch

from torchballet.data.synthetic import synthetic_ballet
from torchballet.errors import ConfigError
from torchballet.learn import fit_clips
from torchballet.learn.merge import (
    _median_lengths,
    mdl_alpha,
    merge_deltas,
    merge_primitives,
)
from torchballet.learn.refine import (
    _flatten,
    _mean_lengths,
    primitive_means,
    warped_residuals,
)

P0 = torch.tensor([0.0, 0.0, 0.0, 0.0])
P1 = torch.tensor([1.0, 0.5, -0.5, 1.0])


def _ballet(seed: int, n_seq: int = 3, noise: float = 0.02):
    """Holds at P0 / P1 and moves between them, with duplicated labels.

    True primitives: 0 move P0->P1, 1 move P1->P0, 2 hold P0, 3 hold P1. Every other
    instance of move 0 is labelled 4 (a duplicate move) and every other hold at P0 is
    labelled 5 (a duplicate pose). Returns (sequences, segments, static flags, truth
    map label -> true primitive).
    """
    g = torch.Generator().manual_seed(seed)
    seqs, segments = [], []
    n_move0 = n_hold0 = 0
    for _ in range(n_seq):
        frames, segs, t, cur = [], [], 0, 0
        for _ in range(4):
            h = int(torch.randint(12, 20, (1,), generator=g))
            frames.append((P0 if cur == 0 else P1).expand(h, 4))
            k = 2 + cur
            if cur == 0:
                k = 5 if n_hold0 % 2 else 2
                n_hold0 += 1
            segs.append((t, t + h, k))
            t += h
            d = int(torch.randint(16, 24, (1,), generator=g))
            u = (0.5 - 0.5 * torch.cos(math.pi * torch.linspace(0, 1, d))).unsqueeze(1)
            a, b = (P0, P1) if cur == 0 else (P1, P0)
            frames.append(a * (1 - u) + b * u)
            k = 1
            if cur == 0:
                k = 4 if n_move0 % 2 else 0
                n_move0 += 1
            segs.append((t, t + d, k))
            t += d
            cur = 1 - cur
        seqs.append(torch.cat(frames) + noise * torch.randn(t, 4, generator=g))
        segments.append(segs)
    static = [False, False, True, True, False, True]
    truth = {0: 0, 4: 0, 1: 1, 2: 2, 5: 2, 3: 3}
    return seqs, segments, static, truth


def _energy_eq1(seqs, segments, static, alpha, beta, min_length):
    """E recomputed with refine's functions; a hold stores one pose (L = 1)."""
    data = torch.cat([x.double() for x in seqs])
    offsets = [0]
    for x in seqs[:-1]:
        offsets.append(offsets[-1] + x.shape[0])
    s, ln, lab = _flatten(segments, offsets)
    k = len(static)
    ml = _mean_lengths(ln, lab, k, min_length)
    st = torch.tensor(static)
    means = primitive_means(data, s, ln, lab, ml, st)
    res = warped_residuals(data, s, ln, lab, means, ml)
    used = torch.bincount(lab, minlength=k) > 0
    stored = torch.where(st, torch.ones_like(ml), ml)
    return float(res.sum()) + alpha * float(stored[used].sum()) + beta * s.numel()


def _check_result(seqs, r, k_old):
    k_new = len(r.groups)
    assert sorted(o for g in r.groups for o in g) == sorted(
        o for o in range(k_old) if r.mapping[o] >= 0
    )
    for g, members in enumerate(r.groups):
        assert all(r.mapping[o] == g for o in members)
    for segs, x in zip(r.segments, seqs):
        assert segs[0][0] == 0 and segs[-1][1] == x.shape[0]
        assert all(a[1] == b[0] for a, b in zip(segs, segs[1:]))
        assert all(0 <= k < k_new and e > s for s, e, k in segs)
    used = {k for segs in r.segments for _, _, k in segs}
    assert used == set(range(k_new))


def test_merge_smoke_doc_example():
    x = torch.zeros(40, 4)
    x[20:] = 1.0
    segs = [[(0, 10, 0), (10, 20, 1), (20, 40, 2)]]
    r = merge_primitives([x], segs, 3, static=[True] * 3, alpha=0.1, beta=0.1)
    assert r.groups == [[0, 1], [2]]
    assert r.segments == [[(0, 20, 0), (20, 40, 1)]]
    assert r.mapping == [0, 0, 1] and r.n_merges == 1
    assert r.energies[1] < r.energies[0]


def test_merge_feature_recovers_duplicates_keeps_distinct(seed):
    seqs, segments, static, truth = _ballet(seed)
    alpha = mdl_alpha(seqs, segments, 6, static=static, min_length=3)
    r = merge_primitives(seqs, segments, 6, static=static, alpha=alpha, beta=0.1, min_length=3)
    _check_result(seqs, r, 6)
    # exactly the true four primitives: duplicates joined, distinct ones apart
    assert len(r.groups) == 4
    for members in r.groups:
        assert len({truth[o] for o in members}) == 1
    assert {frozenset(g) for g in r.groups} == {
        frozenset({0, 4}),
        frozenset({1}),
        frozenset({2, 5}),
        frozenset({3}),
    }


def test_merge_energy_decreases_and_matches_eq1(seed):
    seqs, segments, static, _ = _ballet(seed)
    alpha, beta = mdl_alpha(seqs, segments, 6, static=static, min_length=3), 0.1
    r = merge_primitives(seqs, segments, 6, static=static, alpha=alpha, beta=beta, min_length=3)
    assert all(b < a for a, b in zip(r.energies, r.energies[1:]))
    e0 = _energy_eq1(seqs, segments, static, alpha, beta, 3)
    static_new = [static[g[0]] for g in r.groups]
    e1 = _energy_eq1(seqs, r.segments, static_new, alpha, beta, 3)
    assert r.energies[0] == pytest.approx(e0, rel=1e-9)
    assert r.energies[-1] == pytest.approx(e1, rel=1e-9)


def test_merge_deltas_exact_and_symmetric(seed):
    seqs, segments, static, _ = _ballet(seed)
    alpha = 0.5
    d = merge_deltas(seqs, segments, 6, static=static, alpha=alpha, min_length=3)
    assert d.shape == (6, 6) and torch.equal(d, d.T)
    assert bool(torch.isinf(d.diagonal()).all())
    st = torch.tensor(static)
    assert bool(torch.isinf(d[st][:, ~st]).all())  # never across kinds
    # duplicates are cheaper together; distinct moves / poses are not
    assert d[0, 4] < 0 and d[2, 5] < 0 and d[0, 1] > 0 and d[2, 3] > 0
    # dE of the best pair is the exact change of E after merging it alone
    e0 = _energy_eq1(seqs, segments, static, alpha, 0.0, 3)
    r = merge_primitives(seqs, segments, 6, static=static, alpha=alpha, min_length=3, max_merges=1)
    static_new = [static[g[0]] for g in r.groups]
    e1 = _energy_eq1(seqs, r.segments, static_new, alpha, 0.0, 3)
    assert e1 - e0 == pytest.approx(float(d.min()), rel=1e-6, abs=1e-6)


def test_merge_incremental_equals_one_at_a_time(seed):
    seqs, segments, static, _ = _ballet(seed)
    full = merge_primitives(seqs, segments, 6, static=static, alpha=0.5, min_length=3)
    segs, st, names = segments, list(static), [[k] for k in range(6)]
    for _ in range(6):
        r = merge_primitives(seqs, segs, len(st), static=st, alpha=0.5, min_length=3, max_merges=1)
        if r.n_merges == 0:
            break
        names = [sorted(o for m in g for o in names[m]) for g in r.groups]
        segs, st = r.segments, [st[g[0]] for g in r.groups]
    assert sorted(names) == sorted(sorted(g) for g in full.groups)
    assert segs == full.segments


def test_merge_keeps_all_apart_when_alpha_zero(seed):
    # a free stored frame: pooling noisy instances only adds residual, nothing merges
    seqs, segments, static, _ = _ballet(seed)
    r = merge_primitives(seqs, segments, 6, static=static, alpha=0.0, beta=0.1, min_length=3)
    assert r.n_merges == 0 and r.groups == [[k] for k in range(6)]
    assert r.segments == [list(s) for s in segments]


def test_median_lengths_match_refine(seed):
    g = torch.Generator().manual_seed(seed)
    lengths = torch.randint(1, 60, (50,), generator=g)
    labels = torch.randint(0, 7, (50,), generator=g)
    labels[labels == 6] = 5  # group 6 left empty
    want = _mean_lengths(lengths, labels, 8, 3)
    assert torch.equal(_median_lengths(lengths, labels, 8, 3), want)


def test_mdl_alpha_is_j_sigma2_log_n(seed):
    g = torch.Generator().manual_seed(seed)
    x = 0.1 * torch.randn(200, 4, generator=g, dtype=torch.float64)
    a = mdl_alpha([x], [[(0, 200, 0)]], 1, static=[True])
    sigma2 = float((x - x.mean(0)).square().sum()) / (200 * 4 - 4)  # a hold stores 4 numbers
    assert a == pytest.approx(4 * sigma2 * math.log(200), rel=1e-9)
    # a move seen once is fitted exactly by its own mean: no residual, no degrees of freedom
    y = torch.cat([x, torch.linspace(0, 3, 30, dtype=torch.float64).unsqueeze(1).expand(30, 4)])
    b = mdl_alpha([y], [[(0, 200, 0), (200, 230, 1)]], 2, static=[True, False], min_length=3)
    assert b == pytest.approx(4 * sigma2 * math.log(230), rel=1e-9)


def test_merge_exception():
    x = torch.zeros(20, 4)
    segs = [[(0, 10, 0), (10, 20, 1)]]
    with pytest.raises(ConfigError, match="static needs 2 flags"):
        merge_primitives([x], segs, 2, static=[True], alpha=1.0)
    with pytest.raises(ConfigError, match="cover"):
        merge_primitives([x], [[(0, 10, 0), (10, 19, 1)]], 2, static=[True] * 2, alpha=1.0)
    with pytest.raises(ConfigError, match="contiguous"):
        merge_deltas([x], [[(0, 9, 0), (10, 20, 1)]], 2, static=[True] * 2, alpha=1.0)
    with pytest.raises(ConfigError, match="alpha >= 0"):
        merge_primitives([x], segs, 2, static=[True] * 2, alpha=-1.0)
    with pytest.raises(ConfigError, match="invalid segment"):
        merge_primitives([x], [[(0, 10, 0), (10, 20, 2)]], 2, static=[True] * 2, alpha=1.0)


def test_fit_merge_keeps_synthetic_primitives():
    clips = synthetic_ballet(1, seed=11, n_moves=8)
    small = {"n_clusters": 16, "n_symbols": 12}
    base = fit_clips(clips, **small)
    merged = fit_clips(clips, merge=True, **small)
    assert merged.n_primitives == base.n_primitives
    assert [p.name for p in merged.primitives] == [p.name for p in base.primitives]
    assert merged.segments == base.segments


def test_fit_merge_and_refine_relabels_consistently(seed):
    from torchballet.learn.estimator import FitConfig, _merge_and_refine
    from torchballet.learn.refine import refine_segments

    seqs, segments, static, truth = _ballet(seed)
    names = ["m01", "m10", "h0", "h1", "m01dup", "h0dup"]
    kinds = ["static" if s else "dynamic" for s in static]
    ref = refine_segments(seqs, segments, 6, min_length=3, static=static)
    cfg = FitConfig(merge=True, min_length=3)
    ref2, names2, kinds2 = _merge_and_refine(seqs, ref, names, kinds, cfg)
    # one name per true primitive, each the name of one of its members
    assert sorted(truth[names.index(n)] for n in names2) == [0, 1, 2, 3]
    assert len(kinds2) == len(names2) == len(ref2.means) == 4
    assert all((k == "static") == n.startswith("h") for n, k in zip(names2, kinds2))
    for segs, x in zip(ref2.segments, seqs):
        assert segs[0][0] == 0 and segs[-1][1] == x.shape[0]
        assert all(0 <= k < 4 for _, _, k in segs)
