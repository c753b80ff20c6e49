"""Block colour histograms of the limbs and their KL divergence (seed paper, section 3.2).

Each limb is split into small blocks (:func:`torchballet.body.projection.project_limbs`
gives their sample points). The frame is converted once to colour features
(normalised ``r, g`` chromaticity and intensity, each in ``[0, 1]``); every block's
samples are read with ``grid_sample`` (bilinear, so differentiable in the pose) and
binned softly (a triangular kernel per channel, joint over channels) into a colour
histogram. A reference histogram per block is learned once, from the first frame at
the initial pose; the texture log-likelihood of a particle is
``-lambda * sum_blocks KL(reference || observed)``, the blocks being independent.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from torchballet._checks import check_shape
from torchballet.errors import ConfigError, ShapeError

__all__ = [
    "colour_features",
    "soft_bin_weights",
    "block_histograms",
    "kl_divergence",
    "texture_log_likelihood",
    "colour_bin_index",
    "colour_histogram",
    "histogram_density",
    "histogram_log_density",
]

#: number of colour feature channels made by :func:`colour_features`.
N_CHANNELS = 3


def colour_features(frames: torch.Tensor, floor: float = 0.05) -> torch.Tensor:
    """RGB frames to normalised ``(r, g)`` chromaticity plus intensity.

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        floor: added to ``R + G + B`` so dark pixels get grey-ish chromaticity
            instead of noise.

    Returns:
        features in ``[0, 1]`` with shape :math:`(B, 3, H, W)`: ``r``, ``g``, intensity.

    Example:
        >>> colour_features(torch.rand(2, 3, 8, 8)).shape
        torch.Size([2, 3, 8, 8])
    """
    check_shape(frames, (None, 3, None, None), "frames")
    grey = floor / 3.0
    if frames.requires_grad or not frames.is_floating_point():
        total = frames.sum(1, keepdim=True)
        chroma = (frames[:, :2] + grey) / (total + floor)
        return torch.cat([chroma, total / 3.0], dim=1).clamp(0.0, 1.0)
    # The same arithmetic written into one buffer: a per-frame pass over every pixel,
    # so fewer passes and no concatenation (the channel sum adds R, G, B in the order
    # of ``sum(1)``: the same bits).
    out = torch.empty(frames.shape, dtype=frames.dtype, device=frames.device)
    total = out[:, 2:]
    torch.add(frames[:, 0:1], frames[:, 1:2], out=total).add_(frames[:, 2:3])
    denominator = total + floor
    torch.add(frames[:, :2], grey, out=out[:, :2]).div_(denominator)
    total.div_(3.0)
    return out.clamp_(0.0, 1.0)


def soft_bin_weights(values: torch.Tensor, bins: int) -> torch.Tensor:
    """Triangular soft assignment of values in ``[0, 1]`` to ``bins`` bins.

    Args:
        values: shape :math:`(...)`.
        bins: number of bins.

    Returns:
        weights with shape :math:`(..., bins)` summing to 1.
    """
    u = (values * bins - 0.5).clamp(0.0, bins - 1.0)
    centres = torch.arange(bins, dtype=values.dtype, device=values.device)
    return (1.0 - (u.unsqueeze(-1) - centres).abs()).clamp(min=0.0)


def block_histograms(features: torch.Tensor, samples: torch.Tensor, bins: int = 4) -> torch.Tensor:
    """Soft joint colour histograms of sample blocks.

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        samples: pixel positions ``(u, v)`` with shape :math:`(B, ..., n_samples, 2)`;
            the histogram is over the ``n_samples`` axis.
        bins: bins per channel; the joint histogram has ``bins ** C`` bins.

    Returns:
        histograms summing to 1 with shape :math:`(B, ..., bins ** C)`.

    Example:
        >>> feats = torch.rand(1, 3, 20, 30)
        >>> block_histograms(feats, torch.rand(1, 5, 4, 6, 9, 2) * 19).shape
        torch.Size([1, 5, 4, 6, 64])
    """
    check_shape(features, (None, None, None, None), "features")
    check_shape(samples, ("...", None, 2), "samples")
    if samples.dim() < 3 or samples.shape[0] != features.shape[0]:
        raise ShapeError(
            f"samples must have shape (B={features.shape[0]}, ..., n_samples, 2), "
            f"got {tuple(samples.shape)}"
        )
    if bins < 1:
        raise ConfigError(f"bins must be >= 1, got {bins}")
    lead, ns = samples.shape[1:-2], samples.shape[-2]
    hist = _histogram_planes(features, samples.reshape(samples.shape[0], -1, ns, 2), bins)
    return hist.transpose(1, 2).reshape(features.shape[0], *lead, hist.shape[1])



def pixel_grid(points: torch.Tensor, height: int, width: int, stride: int = 1) -> torch.Tensor:
    """Pixel points as ``grid_sample`` coordinates (``align_corners=True``).

    Args:
        points: ``(u, v)`` in full-resolution pixels, shape :math:`(..., 2)`.
        height: ``H`` of the map that will be read.
        width: ``W`` of that map.
        stride: the map is of frames reduced ``stride`` times (pixel centres at
            ``stride * i + (stride - 1) / 2``).

    Returns:
        coordinates in ``[-1, 1]`` inside the map, the shape of ``points`` (a fresh
        tensor, differentiable in ``points``).

    Example:
        >>> pixel_grid(torch.tensor([[0.0, 0.0], [9.0, 4.0]]), 5, 10)
        tensor([[-1., -1.],
                [ 1.,  1.]])
    """
    scale = torch.tensor([2.0 / max(width - 1, 1), 2.0 / max(height - 1, 1)],
                         dtype=points.dtype, device=points.device)
    # in place on the fresh buffer the first arithmetic makes; no backward needs it
    if stride != 1:
        return (points - 0.5 * (stride - 1)).div_(stride).mul_(scale).sub_(1.0)
    return (points * scale).sub_(1.0)

def _histogram_planes(features: torch.Tensor, samples: torch.Tensor, bins: int) -> torch.Tensor:
    """Block histograms in bin-major layout: samples ``(B, M, ns, 2)`` -> ``(B, bins^C, M)``.

    Every intermediate keeps the ``M`` blocks innermost (contiguous, vectorised) and
    the ``ns`` samples of a block in separate planes, so the mean over samples adds
    whole planes instead of reducing a short inner axis.
    """
    nb, nc, h, w = features.shape
    m, ns = samples.shape[1], samples.shape[2]
    n_bins = bins**nc
    if bins == 1:
        return torch.ones(nb, 1, m, dtype=samples.dtype, device=samples.device)
    # Pixels to grid_sample's [-1, 1] (align_corners=True), sample-major order.
    grid = pixel_grid(samples.transpose(1, 2), h, w).reshape(nb, 1, ns * m, 2)
    vals = F.grid_sample(
        features.to(grid.dtype), grid, mode="bilinear", padding_mode="border", align_corners=True
    ).reshape(nb, nc, 1, ns * m)
    # Triangular kernel per channel, (B, C, bins, N); a sample's joint weight is the
    # product over channels (linear interpolation between the nearest bin centres).
    centres = torch.arange(bins, dtype=vals.dtype, device=vals.device).reshape(bins, 1)
    # In place where no backward needs the overwritten value: large fresh buffers are
    # expensive to allocate (page faults), the arithmetic itself is cheap.
    u = (vals * bins).sub_(0.5).clamp_(0.0, bins - 1.0)
    weight = u - centres
    weight = weight.abs() if weight.requires_grad else weight.abs_()  # abs' backward reads x
    weight = weight.neg_().add_(1.0).clamp_(min=0.0)
    weight = weight.reshape(nb, nc, bins, ns, m)
    # Joint weight over all channels but the last, (B, bins^(C-1), ns, m).
    joint = weight[:, 0]
    for c in range(1, nc - 1):  # channel 0 is the most significant digit of the joint bin
        joint = (joint.unsqueeze(2) * weight[:, c].unsqueeze(1)).reshape(nb, -1, ns, m)
    # The last channel's outer product is summed over the samples as it is made, so
    # the (bins^C, ns, m) products are never stored at once (a loop over the few samples
    # of a block, not over blocks).
    last = weight[:, nc - 1]
    hist = joint[:, :, None, 0] * last[:, None, :, 0]  # (B, bins^(C-1), bins, m)
    for k in range(1, ns):
        hist = hist.addcmul_(joint[:, :, None, k], last[:, None, :, k])
    return hist.reshape(nb, n_bins, m).mul_(1.0 / ns)


def kl_divergence(
    reference: torch.Tensor, observed: torch.Tensor, eps: float = 1e-3
) -> torch.Tensor:
    """``KL(reference || observed)`` of histograms, smoothed by ``eps`` per bin.

    Args:
        reference: histograms with shape :math:`(..., n_bins)`.
        observed: histograms broadcastable to ``reference``'s shape.
        eps: added to every bin (then renormalised) so empty bins stay finite.

    Returns:
        divergences ``>= 0`` with shape :math:`(...)`; 0 for identical histograms.

    Example:
        >>> h = torch.tensor([0.5, 0.5, 0.0])
        >>> kl_divergence(h, h)
        tensor(0.)
    """
    if not eps > 0:
        raise ConfigError(f"KL smoothing eps must be > 0, got {eps}")
    n = reference.shape[-1]
    p = (reference + eps) / (reference.sum(-1, keepdim=True) + n * eps)
    q = (observed + eps) / (observed.sum(-1, keepdim=True) + n * eps)
    return (p * (p.log() - q.log())).sum(-1).clamp(min=0.0)


def texture_log_likelihood(
    features: torch.Tensor,
    samples: torch.Tensor,
    reference: torch.Tensor,
    *,
    bins: int = 4,
    weight: float = 1.0,
    eps: float = 1e-3,
) -> torch.Tensor:
    """Per-limb texture log-likelihood ``-weight * sum_blocks KL``.

    Args:
        features: colour features with shape :math:`(B, C, H, W)`.
        samples: block sample points with shape :math:`(B, P, 4, n_blocks, n_samples, 2)`.
        reference: reference histograms with shape :math:`(4, n_blocks, bins ** C)`
            or :math:`(B, 4, n_blocks, bins ** C)`.
        bins: bins per channel.
        weight: ``lambda``, the weight of the texture term.
        eps: KL smoothing.

    Returns:
        log-likelihood with shape :math:`(B, P, 4)`.
    """
    check_shape(samples, (features.shape[0], None, 4, None, None, 2), "samples")
    n_blocks = samples.shape[3]
    n_bins = bins ** features.shape[1]
    check_shape(reference, ("...", 4, n_blocks, n_bins), "reference")
    if not eps > 0:
        raise ConfigError(f"KL smoothing eps must be > 0, got {eps}")
    nb, npart = samples.shape[:2]
    ns = samples.shape[-2]
    # (B, n_bins, P * 4 * n_blocks), rows over the bins sum to 1
    obs = _histogram_planes(features, samples.reshape(nb, -1, ns, 2), bins)
    # The reference in bin-major planes (B or 1, n_bins, 4 * nb), whatever its memory
    # layout: the sums over the bins then round the same way for any reference.
    ref = reference.to(obs.dtype).reshape(-1, 4 * n_blocks, n_bins).transpose(1, 2).contiguous()
    # KL(p || q) = sum p log p - sum p log q with p, q smoothed as in kl_divergence;
    # the first sum is per block, only the cross term needs the particles.
    p = (ref + eps) / (ref.sum(1, keepdim=True) + n_bins * eps)
    neg_entropy = (p * p.log()).sum(1).unsqueeze(1)  # (B or 1, 1, 4 * nb)
    p_planes = p.unsqueeze(2)  # (B or 1, n_bins, 1, 4 * nb)
    log_q = obs.add_(eps)
    log_q = (log_q.log() if log_q.requires_grad else log_q.log_()).reshape(
        nb, n_bins, npart, 4 * n_blocks)
    cross = (log_q * p_planes).sum(1) - math.log(1.0 + n_bins * eps)  # (B, P, 4 * nb)
    kl = (neg_entropy - cross).clamp(min=0.0).reshape(nb, npart, 4, n_blocks)
    return -weight * kl.sum(-1)


# -- joint colour histograms of whole images (the background / foreground models) ---------
def colour_bin_index(features: torch.Tensor, bins: int) -> torch.Tensor:
    """Joint colour bin of every pixel (hard assignment, channel 0 most significant).

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        bins: bins per channel.

    Returns:
        bin indices in ``[0, bins ** C)`` with shape :math:`(B, H, W)`, int64.

    Example:
        >>> colour_bin_index(torch.zeros(1, 3, 2, 2), 4).shape
        torch.Size([1, 2, 2])
    """
    check_shape(features, (None, None, None, None), "features")
    if bins < 1:
        raise ConfigError(f"bins must be >= 1, got {bins}")
    # in float32 (exact for the few thousand joint bins), one conversion at the end
    digit = (features.detach().to(torch.float32) * bins).floor_().clamp_(0, bins - 1)
    index = digit[:, 0]
    for c in range(1, features.shape[1]):
        index = index * bins + digit[:, c]
    return index.long()


def _smooth_bins(hist: torch.Tensor, bins: int, n_channels: int) -> torch.Tensor:
    """Blur joint histograms ``(B, M, bins ** C)`` with ``[1, 2, 1] / 4`` along each channel.

    Hard binning plus this blur approximates the triangular (soft) kernel of
    :func:`soft_bin_weights` at a fraction of its cost; the edges replicate so no mass
    leaves the colour cube.
    """
    if bins == 1:
        return hist
    lead = hist.shape[:-1]
    cube = hist.reshape(-1, *([bins] * n_channels))
    for axis in range(1, n_channels + 1):
        lo = torch.cat([cube.narrow(axis, 0, 1), cube.narrow(axis, 0, bins - 1)], dim=axis)
        hi = torch.cat([cube.narrow(axis, 1, bins - 1), cube.narrow(axis, bins - 1, 1)], dim=axis)
        cube = 0.5 * cube + 0.25 * (lo + hi)
    return cube.reshape(*lead, bins**n_channels)


def colour_histogram(
    features: torch.Tensor, weights: torch.Tensor, bins: int, *, smooth: bool = True,
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """Weighted joint colour histograms of images, one per weight map.

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        weights: non-negative pixel weights with shape :math:`(B, M, H, W)` (e.g. the
            masks of ``M`` limbs); a map of all zeros gives the uniform histogram.
        bins: bins per channel (``bins ** C`` joint bins).
        smooth: blur the histogram over neighbouring bins (see :func:`histogram_density`).
        index: :func:`colour_bin_index` of ``features`` if already computed.

    Returns:
        histograms summing to 1 with shape :math:`(B, M, bins ** C)`.

    Example:
        >>> h = colour_histogram(torch.rand(2, 3, 8, 8), torch.ones(2, 4, 8, 8), 4)
        >>> h.shape, bool(torch.allclose(h.sum(-1), torch.ones(2, 4)))
        (torch.Size([2, 4, 64]), True)
    """
    check_shape(weights, (features.shape[0], None, features.shape[2], features.shape[3]),
                "weights")
    nb, nc = features.shape[:2]
    m = weights.shape[1]
    n_bins = bins**nc
    if index is None:
        index = colour_bin_index(features, bins)
    flat = index.reshape(nb, 1, -1).expand(nb, m, -1)
    w = weights.detach().reshape(nb, m, -1).to(torch.float32)
    hist = torch.zeros(nb, m, n_bins, dtype=torch.float32, device=features.device)
    hist.scatter_add_(2, flat, w)
    if smooth:
        hist = _smooth_bins(hist, bins, nc)
    total = hist.sum(-1, keepdim=True)
    uniform = torch.full_like(hist, 1.0 / n_bins)
    return torch.where(total > 0, hist / total.clamp(min=1e-12), uniform)


def histogram_density(
    histograms: torch.Tensor, features: torch.Tensor, bins: int,
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """Colour density of every pixel under each histogram (per unit colour volume).

    A histogram's mass in a bin spread evenly over the bin, whose volume is
    ``bins ** -C`` of the colour cube: ``density = mass * bins ** C`` (1 everywhere for
    the uniform histogram).

    Args:
        histograms: histograms summing to 1 with shape :math:`(B, M, bins ** C)`.
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        bins: bins per channel.
        index: :func:`colour_bin_index` of ``features`` if already computed.

    Returns:
        densities with shape :math:`(B, M, H, W)`.

    Example:
        >>> h = torch.full((1, 2, 27), 1 / 27)
        >>> histogram_density(h, torch.rand(1, 3, 5, 5), 3).unique()
        tensor([1.])
    """
    nb, nc, hh, ww = features.shape
    n_bins = bins**nc
    check_shape(histograms, (nb, None, n_bins), "histograms")
    m = histograms.shape[1]
    if index is None:
        index = colour_bin_index(features, bins)
    flat = index.reshape(nb, 1, -1).expand(nb, m, -1)
    dens = torch.gather(histograms, 2, flat) * float(n_bins)
    return dens.reshape(nb, m, hh, ww)


def histogram_log_density(
    histograms: torch.Tensor, features: torch.Tensor, bins: int, *, uniform: float,
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log((1 - uniform) * density + uniform)`` of every pixel (:func:`histogram_density`).

    The value depends on a pixel's colour bin only, so it is computed once per bin
    (``bins ** C`` logarithms instead of one per pixel) and looked up: the same
    numbers as taking the log of :func:`histogram_density` pixel by pixel.

    Args:
        histograms: histograms summing to 1 with shape :math:`(B, M, bins ** C)`.
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        bins: bins per channel.
        uniform: share of the uniform density, in ``(0, 1]``.
        index: :func:`colour_bin_index` of ``features`` if already computed.

    Returns:
        log densities with shape :math:`(B, M, H, W)`.

    Example:
        >>> h = torch.full((1, 2, 27), 1 / 27)
        >>> histogram_log_density(h, torch.rand(1, 3, 5, 5), 3, uniform=0.1).abs().max()
        tensor(0.)
    """
    nb, nc, hh, ww = features.shape
    n_bins = bins**nc
    check_shape(histograms, (nb, None, n_bins), "histograms")
    m = histograms.shape[1]
    if index is None:
        index = colour_bin_index(features, bins)
    table = torch.log((1.0 - uniform) * (histograms * float(n_bins)) + uniform)
    flat = index.reshape(nb, 1, -1).expand(nb, m, -1)
    return torch.gather(table, 2, flat).reshape(nb, m, hh, ww)
