import math

import pytest
import torch

from torchballet.errors import ShapeError
from torchballet.likelihood.distortion import apply_distortion, distortion_factor


def test_smoke():
    out = apply_distortion(torch.randn(2, 5, 4), torch.rand(2, 5, 4))
    assert out.shape == (2, 5, 4)


def test_exception():
    with pytest.raises(ShapeError):
        apply_distortion(torch.randn(5, 4), torch.rand(5, 4))
    with pytest.raises(ShapeError):
        apply_distortion(torch.randn(2, 5, 4), torch.rand(2, 5, 3))


def test_formula(seed):
    g = torch.Generator().manual_seed(seed)
    log_p = torch.randn(3, 6, 4, generator=g, dtype=torch.float64) * 3
    ratio = torch.rand(3, 6, 4, generator=g, dtype=torch.float64)
    v = 1 - ratio
    p = log_p.exp()
    p_bar = p.mean(dim=1, keepdim=True)
    expected = torch.log((1 - v) * p + v * p_bar)
    torch.testing.assert_close(apply_distortion(log_p, ratio), expected)
    torch.testing.assert_close(distortion_factor(ratio), v)


def test_limits():
    log_p = torch.log(torch.tensor([[[0.1], [0.3], [0.8]]]))
    # full length: unchanged; end-on: every particle gets the mean
    torch.testing.assert_close(apply_distortion(log_p, torch.ones_like(log_p)), log_p)
    flat = apply_distortion(log_p, torch.zeros_like(log_p))
    torch.testing.assert_close(flat, torch.full_like(log_p, math.log(0.4)))
    # ratio > 1 from rounding clamps to v = 0
    torch.testing.assert_close(apply_distortion(log_p, torch.full_like(log_p, 1.0001)), log_p)


def test_neg_inf_rows_stay_finite_or_neg_inf():
    log_p = torch.full((1, 3, 2), -math.inf)
    log_p[0, 0, 1] = -1.0
    out = apply_distortion(log_p, torch.full((1, 3, 2), 0.5))
    assert not bool(torch.isnan(out).any())
    assert bool(torch.isneginf(out[0, :, 0]).all())
    assert bool(torch.isfinite(out[0, :, 1]).all())


def test_extreme_values_no_overflow():
    log_p = torch.tensor([[[-1000.0], [-1001.0]]], dtype=torch.float64)
    out = apply_distortion(log_p, torch.full_like(log_p, 0.5))
    assert bool(torch.isfinite(out).all())


def test_gradcheck():
    log_p = torch.randn(2, 4, 3, dtype=torch.float64, requires_grad=True)
    ratio = (torch.rand(2, 4, 3, dtype=torch.float64) * 0.8 + 0.1).requires_grad_()
    assert torch.autograd.gradcheck(apply_distortion, (log_p, ratio))
