"""Numerics of the filter: log-weights with -inf, NaN, huge and tiny values never give
NaN, out-of-range indices or a raw exception; the checks name the bad frame."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchballet.errors import TorchballetError

INF = math.inf
NAN = math.nan
P = 6

PATTERNS: dict[str, list[float]] = {
    "uniform": [0.0] * P,
    "all_minus_inf": [-INF] * P,
    "one_finite": [-INF, -INF, 3.0, -INF, -INF, -INF],
    "one_nan_rest_minus_inf": [NAN, -INF, -INF, -INF, -INF, -INF],
    "nan_mixed": [0.0, NAN, 0.0, NAN, 0.0, 0.0],
    "plus_inf": [0.0, INF, 0.0, 0.0, 0.0, 0.0],
    "huge": [1e30, 0.0, -1e30, 5.0, 1e30, 0.0],
    "tiny": [-1e300, -1e300, -1e300, -1e300, -1e300, -1e300],
    "spread": [-800.0, -700.0, -600.0, -500.0, 0.0, -0.5],
    "float32_limits": [3.4e38, -3.4e38, 0.0, 1.0, 2.0, 3.0],
}

SCHEMES = ["systematic", "stratified", "multinomial", "residual"]


def _row(name: str, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.tensor([PATTERNS[name]], dtype=dtype)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("pattern", sorted(PATTERNS))
def test_resampler_valid_indices(scheme: str, pattern: str) -> None:
    from torchballet.track.resampling import get_resampler

    lw = torch.cat([_row(pattern), _row("uniform")])  # a batch with a healthy row
    idx = get_resampler(scheme)(lw, torch.Generator().manual_seed(0))
    assert idx.shape == (2, P) and idx.dtype == torch.long
    assert bool(((idx >= 0) & (idx < P)).all())
    if pattern == "one_finite":
        assert bool((idx[0] == 2).all())  # the one particle with weight is the only pick


# logsumexp of values ~1e30 (or ~-1e300 in float64) loses the log(count) term, so two
# equal top weights both normalise to log-weight 0: the weights sum to 2, not 1.
NORMALIZE_CASES = [
    pytest.param(
        name,
        dtype,
        id=f"{name}-{str(dtype).removeprefix('torch.')}",

    )
    for name in sorted(PATTERNS)
    for dtype in (torch.float32, torch.float64)
]


@pytest.mark.parametrize(("pattern", "dtype"), NORMALIZE_CASES)
def test_normalize_never_nan(pattern: str, dtype: torch.dtype) -> None:
    from torchballet.track.resampling import effective_sample_size, normalize_log_weights

    lw = normalize_log_weights(_row(pattern, dtype))
    assert not bool(torch.isnan(lw).any())
    assert torch.logsumexp(lw, -1).abs().item() < 1e-5  # rows without weight become uniform
    ess = effective_sample_size(_row(pattern, dtype))
    assert 1.0 - 1e-5 <= float(ess) <= P + 1e-4


def test_unknown_resampler_lists_names() -> None:
    from torchballet.track.resampling import get_resampler

    with pytest.raises(ValueError, match="systematic"):
        get_resampler("bogus")


@pytest.mark.parametrize("shape", [(P,), (1, 2, P), ()])
def test_resampler_bad_shape(shape: tuple[int, ...]) -> None:
    from torchballet.track.resampling import systematic

    with pytest.raises(TorchballetError):
        systematic(torch.zeros(shape))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_resampler_single_particle(scheme: str) -> None:
    from torchballet.track.resampling import get_resampler

    idx = get_resampler(scheme)(torch.tensor([[-INF], [2.0]]), torch.Generator().manual_seed(1))
    assert idx.tolist() == [[0], [0]]


@settings(max_examples=80, deadline=None)
@given(
    rows=st.lists(
        st.lists(
            st.one_of(
                st.floats(-1e6, 1e6, allow_nan=False),
                st.just(-INF),
                st.just(NAN),
            ),
            min_size=1,
            max_size=8,
        ),
        min_size=1,
        max_size=3,
    ),
    scheme=st.sampled_from(SCHEMES),
    seed=st.integers(0, 2**31),
)
def test_fuzz_resampling(rows: list[list[float]], scheme: str, seed: int) -> None:
    from torchballet.track.resampling import effective_sample_size, get_resampler

    p = max(len(r) for r in rows)
    lw = torch.tensor([r + [-INF] * (p - len(r)) for r in rows], dtype=torch.float64)
    idx = get_resampler(scheme)(lw, torch.Generator().manual_seed(seed))
    assert idx.shape == lw.shape and bool(((idx >= 0) & (idx < p)).all())
    w = torch.where(torch.isnan(lw), -INF, lw)
    for b in range(lw.shape[0]):
        if bool(torch.isfinite(w[b]).any()):  # never picks a particle without weight
            assert bool(torch.isfinite(w[b, idx[b]]).all())
    ess = effective_sample_size(lw)
    assert bool(torch.isfinite(ess).all()) and bool((ess >= 1 - 1e-6).all())


# ------------------------------------------------------------------ boundary checks


@pytest.mark.parametrize("frame", [0, 1, 4])
@pytest.mark.parametrize("value", [NAN, INF, -INF])
def test_check_finite_names_frame(frame: int, value: float) -> None:
    from torchballet._checks import check_finite

    x = torch.zeros(5, 3, 4, 4)
    x[frame, 2, 1, 3] = value
    with pytest.raises(TorchballetError, match=f"frame {frame}"):
        check_finite(x, "frames", frame_dim=0)


def test_check_finite_overflowing_sum_is_finite() -> None:
    from torchballet._checks import check_finite

    check_finite(torch.full((4, 4), 3e38), "x")  # the sum overflows; the values do not


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tracking_is_repeatable(seed: int) -> None:
    from tests.robustness.conftest import tiny_model
    from torchballet.likelihood.angles import AngleLikelihood
    from torchballet.track import Tracker

    obs = 0.1 * torch.randn(6, 2, 4, generator=torch.Generator().manual_seed(9))
    runs = [
        Tracker(tiny_model(), AngleLikelihood(0.1), n_particles=32, seed=seed)
        .track(obs, torch.zeros(2, 4))
        .angles
        for _ in range(2)
    ]
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=0)
    assert bool(torch.isfinite(runs[0]).all())
