from __future__ import annotations

import math

import pytest
import torch

from torchballet.track.resampling import (
    RESAMPLERS,
    effective_sample_size,
    get_resampler,
    normalize_log_weights,
    resample_if_needed,
)

SCHEMES = sorted(RESAMPLERS)


@pytest.mark.parametrize("name", SCHEMES)
def test_smoke(name: str) -> None:
    lw = torch.randn(3, 17)
    idx = get_resampler(name)(lw, torch.Generator().manual_seed(0))
    assert idx.shape == (3, 17)
    assert idx.dtype == torch.long
    assert int(idx.min()) >= 0 and int(idx.max()) < 17


@pytest.mark.parametrize("name", SCHEMES)
def test_unbiased_offspring_counts(name: str, seed: int) -> None:
    # Many independent draws as one batch: mean offspring count ~ P * w.
    g = torch.Generator().manual_seed(seed)
    p, n = 8, 6000
    w = torch.rand(p, generator=g, dtype=torch.float64) + 0.05
    w = w / w.sum()
    lw = w.log().expand(n, p)
    idx = get_resampler(name)(lw, g)
    counts = torch.zeros(n, p, dtype=torch.float64).scatter_add_(
        1, idx, torch.ones(n, p, dtype=torch.float64)
    )
    mean = counts.mean(0)
    # Multinomial has the largest variance: P w (1 - w) per draw.
    sigma = torch.sqrt(p * w * (1 - w) / n)
    assert torch.all((mean - p * w).abs() < 6 * sigma + 1e-9), (mean, p * w)
    assert torch.all(counts.sum(1) == p)


@pytest.mark.parametrize("name", SCHEMES)
def test_low_variance_schemes_keep_counts_close(name: str, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    p = 10
    w = torch.softmax(torch.randn(p, generator=g, dtype=torch.float64), 0)
    idx = get_resampler(name)(w.log().expand(500, p), g)
    counts = torch.zeros(500, p, dtype=torch.float64).scatter_add_(
        1, idx, torch.ones(500, p, dtype=torch.float64)
    )
    dev = (counts - p * w).abs()
    if name in ("systematic", "residual"):
        # systematic: |count - P w| < 1; residual: at least floor(P w) copies.
        if name == "systematic":
            assert bool((dev < 1 + 1e-9).all())
        else:
            assert bool((counts >= torch.floor(p * w) - 1e-9).all())


@pytest.mark.parametrize("name", SCHEMES)
def test_deterministic_by_seed(name: str) -> None:
    lw = torch.randn(4, 50, generator=torch.Generator().manual_seed(3))
    fn = get_resampler(name)
    a = fn(lw, torch.Generator().manual_seed(11))
    b = fn(lw, torch.Generator().manual_seed(11))
    c = fn(lw, torch.Generator().manual_seed(12))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


@pytest.mark.parametrize("name", SCHEMES)
def test_degenerate_weights(name: str) -> None:
    lw = torch.full((2, 20), -math.inf)
    lw[0, 7] = 0.0
    lw[1, 19] = -1000.0  # all the weight, even though tiny in absolute terms
    idx = get_resampler(name)(lw, torch.Generator().manual_seed(0))
    assert bool((idx[0] == 7).all())
    assert bool((idx[1] == 19).all())


@pytest.mark.parametrize("name", SCHEMES)
def test_all_minus_inf_or_nan_row_is_uniform(name: str) -> None:
    lw = torch.full((2, 30), -math.inf)
    lw[1] = float("nan")
    idx = get_resampler(name)(lw, torch.Generator().manual_seed(0))
    assert idx.shape == (2, 30)
    assert int(idx.min()) >= 0 and int(idx.max()) < 30
    assert len(set(idx[0].tolist())) > 5


def test_unknown_scheme_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="systematic.*"):
        get_resampler("bogus")
    with pytest.raises(ValueError, match="residual"):
        get_resampler("bogus")


def test_bad_shape() -> None:
    with pytest.raises(ValueError, match=r"\(B, P\)"):
        get_resampler("systematic")(torch.zeros(5), None)


def test_effective_sample_size() -> None:
    lw = torch.zeros(2, 16)
    lw[1] = -math.inf
    lw[1, 3] = 2.0
    ess = effective_sample_size(lw)
    assert torch.allclose(ess, torch.tensor([16.0, 1.0]))
    assert not torch.isnan(effective_sample_size(torch.full((1, 4), -math.inf))).any()


def test_normalize_log_weights_never_nan() -> None:
    lw = torch.tensor([[0.0, 1.0], [-math.inf, -math.inf], [float("nan"), 0.0]])
    out = normalize_log_weights(lw)
    assert not torch.isnan(out).any()
    assert torch.allclose(torch.logsumexp(out, -1), torch.zeros(3), atol=1e-6)


def test_resample_only_low_ess_rows(seed: int) -> None:
    p = 64
    lw = torch.zeros(3, p)  # row 0 uniform: ESS = P
    lw[1] = torch.randn(p, generator=torch.Generator().manual_seed(seed)) * 5  # low ESS
    lw[2] = -math.inf
    lw[2, 0] = 0.0  # ESS 1
    idx, new_lw, done = resample_if_needed(
        lw, 0.5, "systematic", torch.Generator().manual_seed(seed)
    )
    assert done.tolist() == [False, True, True]
    assert torch.equal(idx[0], torch.arange(p))
    assert bool((idx[2] == 0).all())
    assert torch.allclose(new_lw[1:], torch.full((2, p), -math.log(p)))
    assert torch.allclose(new_lw[0], torch.full((p,), -math.log(p)))


def test_resample_threshold_range() -> None:
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        resample_if_needed(torch.zeros(1, 4), 1.5)
