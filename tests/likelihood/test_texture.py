import pytest
import torch

from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.texture import (
    block_histograms,
    colour_features,
    kl_divergence,
    soft_bin_weights,
    texture_log_likelihood,
)


def test_smoke():
    feats = colour_features(torch.rand(2, 3, 20, 30))
    assert feats.shape == (2, 3, 20, 30)
    assert float(feats.min()) >= 0 and float(feats.max()) <= 1
    h = block_histograms(feats, torch.rand(2, 5, 4, 6, 4, 2) * 19, bins=3)
    assert h.shape == (2, 5, 4, 6, 27)
    torch.testing.assert_close(h.sum(-1), torch.ones(2, 5, 4, 6))
    ref = torch.full((4, 6, 27), 1 / 27)
    pts = torch.rand(2, 5, 4, 6, 4, 2) * 19
    assert texture_log_likelihood(feats, pts, ref, bins=3).shape == (2, 5, 4)


def test_exception():
    feats = torch.rand(1, 3, 8, 8)
    with pytest.raises(ShapeError):
        block_histograms(feats, torch.rand(2, 4, 2), bins=3)
    with pytest.raises(ConfigError):
        block_histograms(feats, torch.rand(1, 4, 2), bins=0)
    with pytest.raises(ShapeError):
        texture_log_likelihood(feats, torch.rand(1, 2, 4, 6, 4, 2), torch.rand(4, 5, 27), bins=3)
    with pytest.raises(ConfigError):
        kl_divergence(torch.rand(4), torch.rand(4), eps=0.0)


def test_soft_bins_match_triangular_kernel(seed):
    g = torch.Generator().manual_seed(seed)
    feats = torch.rand(1, 3, 6, 7, generator=g, dtype=torch.float64)
    # samples on pixel centres: the colours are the pixels themselves
    ys, xs = torch.meshgrid(torch.arange(6.0), torch.arange(7.0), indexing="ij")
    pts = torch.stack([xs, ys], -1).reshape(1, 1, -1, 2).double()
    for bins in (1, 2, 4):
        h = block_histograms(feats, pts, bins=bins)[0, 0]
        w = [soft_bin_weights(feats[0, c].reshape(-1), bins) for c in range(3)]
        dense = torch.einsum("si,sj,sk->ijk", *w).reshape(-1) / pts.shape[2]
        torch.testing.assert_close(h, dense)


def test_identical_histograms_zero_kl(seed):
    g = torch.Generator().manual_seed(seed)
    h = torch.rand(5, 27, generator=g)
    h = h / h.sum(-1, keepdim=True)
    torch.testing.assert_close(kl_divergence(h, h), torch.zeros(5))
    other = torch.rand(5, 27, generator=g)
    assert bool((kl_divergence(h, other / other.sum(-1, keepdim=True)) > 0).all())
    # empty bins stay finite
    one_hot = torch.zeros(27)
    one_hot[3] = 1.0
    assert torch.isfinite(kl_divergence(one_hot, torch.roll(one_hot, 1)))


def test_loglik_zero_at_reference_and_lower_elsewhere(seed):
    g = torch.Generator().manual_seed(seed)
    img = torch.zeros(1, 3, 40, 40)
    img[:, 0, :, :20] = 0.9  # red left half
    img[:, 2, :, 20:] = 0.9  # blue right half
    feats = colour_features(img)
    left = torch.rand(1, 1, 4, 6, 4, 2, generator=g) * torch.tensor([15.0, 39.0])
    right = left + torch.tensor([22.0, 0.0])
    ref = block_histograms(feats, left, bins=3)[0, 0]
    ll = texture_log_likelihood(feats, torch.cat([left, right], 1), ref, bins=3)
    torch.testing.assert_close(ll[0, 0], torch.zeros(4), atol=1e-6, rtol=0)
    assert bool((ll[0, 1] < -1.0).all())
    # the fast KL equals the reference implementation
    obs = block_histograms(feats, right, bins=3)
    torch.testing.assert_close(ll[0, 1], -kl_divergence(ref, obs[0, 0]).sum(-1))


def test_gradcheck():
    img = torch.rand(1, 3, 12, 12, dtype=torch.float64)
    feats = colour_features(img)
    ref = torch.rand(4, 1, 8, dtype=torch.float64)
    ref = ref / ref.sum(-1, keepdim=True)
    pts = (torch.rand(1, 1, 4, 1, 3, 2, dtype=torch.float64) * 9 + 1).requires_grad_()
    assert torch.autograd.gradcheck(lambda p: texture_log_likelihood(feats, p, ref, bins=2), (pts,))


def test_gradcheck_block_histograms_three_bins():
    g = torch.Generator().manual_seed(1)
    feats = colour_features(torch.rand(1, 3, 10, 14, dtype=torch.float64, generator=g))
    pts = torch.rand(1, 2, 3, 4, 2, dtype=torch.float64, generator=g) * 8 + 1
    pts.requires_grad_()
    assert torch.autograd.gradcheck(lambda p: block_histograms(feats, p, bins=3), (pts,))


def test_colour_histogram_and_density(seed):
    from torchballet.likelihood.texture import colour_bin_index, colour_histogram, histogram_density

    g = torch.Generator().manual_seed(seed)
    feats = torch.rand(2, 3, 16, 16, generator=g)
    weights = torch.zeros(2, 2, 16, 16)
    weights[:, 0] = 1.0  # map 1 stays empty: the uniform histogram
    hist = colour_histogram(feats, weights, 4)
    assert hist.shape == (2, 2, 64)
    torch.testing.assert_close(hist.sum(-1), torch.ones(2, 2))
    torch.testing.assert_close(hist[:, 1], torch.full((2, 64), 1 / 64))
    # without smoothing, the histogram counts the pixels' hard bins
    raw = colour_histogram(feats, weights, 4, smooth=False)
    idx = colour_bin_index(feats, 4)
    counts = torch.stack([torch.bincount(i.flatten(), minlength=64) for i in idx]).float()
    torch.testing.assert_close(raw[:, 0], counts / 256)
    # a density per unit colour volume: its mean over uniform colours is about 1
    probe = torch.rand(2, 3, 64, 64, generator=g)
    dens = histogram_density(hist, probe, 4)
    assert dens.shape == (2, 2, 64, 64)
    assert abs(float(dens[:, 0].mean()) - 1.0) < 0.15
    with pytest.raises(ConfigError):
        colour_bin_index(feats, 0)
    with pytest.raises(ShapeError):
        colour_histogram(feats, torch.ones(1, 2, 16, 16), 4)
    with pytest.raises(ShapeError):
        histogram_density(torch.ones(2, 2, 27), feats, 4)
