import math

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.learn.refine import (
    primitive_means,
    refine_segments,
    resample_segments,
    segment_energy,
    warped_residuals,
)


def _piecewise(seed: int, n_seq: int = 3, noise: float = 0.01):
    """Holds at poses 0/1 and moves between them; truth (start, end, k): k 0 move, 1 hold."""
    g = torch.Generator().manual_seed(seed)
    p = [torch.tensor([0.0, 0.0, 0.0, 0.0]), torch.tensor([1.0, 0.5, -0.5, 1.0])]
    seqs, truth = [], []
    for _ in range(n_seq):
        frames, segs, t, cur = [], [], 0, 0
        for _ in range(4):
            h = int(torch.randint(15, 25, (1,), generator=g))
            frames.append(p[cur].expand(h, 4))
            segs.append((t, t + h, 2 + cur))
            t += h
            d = 20
            u = (0.5 - 0.5 * torch.cos(math.pi * torch.linspace(0, 1, d))).unsqueeze(1)
            frames.append(p[cur] * (1 - u) + p[1 - cur] * u)
            segs.append((t, t + d, cur))
            t += d
            cur = 1 - cur
        x = torch.cat(frames) + noise * torch.randn(t, 4, generator=g)
        seqs.append(x)
        truth.append(segs)
    return seqs, truth


def _perturb(truth, seed, shift=3):
    g = torch.Generator().manual_seed(seed + 100)
    out = []
    for segs in truth:
        b = [s for s, _, _ in segs[1:]]
        b = [x + int(torch.randint(-shift, shift + 1, (1,), generator=g)) for x in b]
        bounds = [0] + b + [segs[-1][1]]
        out.append([(bounds[j], bounds[j + 1], segs[j][2]) for j in range(len(segs))])
    return out


def test_resample_cardinality():
    data = torch.arange(20.0).view(10, 2)
    out, mask = resample_segments(
        data, torch.tensor([0, 4]), torch.tensor([4, 6]), torch.tensor([3, 5])
    )
    assert out.shape == (2, 5, 2) and mask.sum().item() == 8
    assert torch.allclose(out[0, 0], data[0]) and torch.allclose(out[0, 2], data[3])
    assert torch.allclose(out[1, 4], data[9])


def test_warped_residuals_match_naive(seed):
    g = torch.Generator().manual_seed(seed)
    data = torch.randn(60, 4, generator=g, dtype=torch.float64)
    means = torch.randn(2, 7, 4, generator=g, dtype=torch.float64)
    ml = torch.tensor([7, 5])
    starts, lens, labs = (
        torch.tensor([0, 10, 30]),
        torch.tensor([10, 13, 1]),
        torch.tensor([0, 1, 1]),
    )
    got = warped_residuals(data, starts, lens, labs, means, ml)
    for i in range(3):
        s, d, k = int(starts[i]), int(lens[i]), int(labs[i])
        m = means[k, : int(ml[k])]
        L = m.shape[0]
        tot = 0.0
        for t in range(d):
            u = t * (L - 1) / (d - 1) if d > 1 else 0.0
            i0 = min(int(math.floor(u)), L - 1)
            i1 = min(i0 + 1, L - 1)
            w = u - i0
            tot += float(((data[s + t] - (m[i0] * (1 - w) + m[i1] * w)) ** 2).sum())
        assert got[i].item() == pytest.approx(tot, rel=1e-9, abs=1e-9)


def test_residual_zero_for_exact_mean():
    m = torch.linspace(0, 1, 11, dtype=torch.float64).view(11, 1).repeat(1, 4)
    data = torch.cat([m, m])
    means = primitive_means(
        data,
        torch.tensor([0, 11]),
        torch.tensor([11, 11]),
        torch.tensor([0, 0]),
        torch.tensor([11]),
    )
    assert torch.allclose(means[0], m)
    e = segment_energy(
        data,
        torch.tensor([0, 11]),
        torch.tensor([11, 11]),
        torch.tensor([0, 0]),
        means,
        torch.tensor([11]),
        alpha=0.0,
        beta=0.0,
    )
    assert e == pytest.approx(0.0, abs=1e-12)


def test_refine_energy_non_increasing_and_recovers(seed):
    seqs, truth = _piecewise(seed)
    init = _perturb(truth, seed, shift=4)
    res = refine_segments(seqs, init, 4, window=3, max_iter=15, static=[False, False, True, True])
    e = res.energies
    assert all(b <= a + 1e-9 for a, b in zip(e, e[1:]))
    assert e[-1] < e[0]
    err = [abs(a[0] - b[0]) for sp, st in zip(res.segments, truth) for a, b in zip(sp, st)]
    assert max(err) <= 4
    assert [k for segs in res.segments for *_, k in segs] == [k for segs in truth for *_, k in segs]
    assert all(m.shape[1] == 4 for m in res.means)


def test_refine_exact_truth_is_fixed_point():
    seqs, truth = _piecewise(0, noise=0.0)
    res = refine_segments(seqs, truth, 4, window=2, static=[False, False, True, True])
    assert res.segments == truth and res.converged


def test_refine_exceptions():
    seqs, truth = _piecewise(0, n_seq=1)
    with pytest.raises(ConfigError):
        refine_segments(seqs, truth, 4, window=-1)
    with pytest.raises(ConfigError, match="cover"):
        refine_segments(seqs, [truth[0][:-1]], 4)
    with pytest.raises(ConfigError):
        refine_segments(seqs, truth, 2)
    with pytest.raises(ConfigError):
        refine_segments(seqs, truth + truth, 4)
