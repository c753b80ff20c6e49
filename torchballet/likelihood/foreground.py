"""The arms' appearance and the texture term as a foreground / background likelihood ratio.

Each limb of each video has a colour histogram (the foreground model), learned from
the pixels inside the limb's silhouette in the first frame and blended with those of
later frames where the estimate is confident. Per frame, every pixel gets, for each
limb ``l``, the log-likelihood ratio::

    r_l(pixel) = log p_fg,l(x) - log p_bg(x, pixel)

with ``p_fg,l = (1 - u) hist_l + u`` (a uniform floor for colours the limb has not
shown yet) and ``p_bg`` from :mod:`torchballet.likelihood.background`. A particle's
texture term for limb ``l`` reads ``r_l`` at the limb's block sample points (bilinear,
so it is differentiable in the angles), averages each block's samples, softly clips
the block value to ``+-clip`` (``clip * tanh(v / clip)``: one odd block, an occluder
or a highlight, cannot dominate) and sums over the blocks. A hypothesis lying on
background pixels scores below zero, one lying on arm-coloured pixels that the
background does not explain scores above, whatever the palette of the video: nothing
here is tuned to one look.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F

from torchballet._checks import check_shape
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.texture import colour_histogram, histogram_log_density, pixel_grid

__all__ = [
    "AppearanceModel",
    "fit_foreground",
    "update_foreground",
    "log_ratio_maps",
    "foreground_probability",
    "ratio_texture_log_likelihood",
    "gaussian_blur",
]

N_LIMBS = 4


class AppearanceModel(NamedTuple):
    """Per-limb colour histograms of ``B`` videos.

    Attributes:
        histogram: shape :math:`(B, 4, bins ** C)`, rows summing to 1 (limbs in
            projection order: R upper, R fore, L upper, L fore).
    """

    histogram: torch.Tensor

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.histogram.shape[0])


def _limb_weights(inside: torch.Tensor) -> torch.Tensor:
    """Pixels inside exactly one limb, ``(B, 4, H, W)`` float.

    A pixel inside two limbs (crossing arms) goes to neither: which one is in front
    is not known here.
    """
    limbs = inside[:, :N_LIMBS].bool()
    return (limbs & (limbs.sum(1, keepdim=True) == 1)).to(torch.float32)


def fit_foreground(
    features: torch.Tensor, inside: torch.Tensor, *, bins: int, min_pixels: int = 8
) -> AppearanceModel:
    """Learn each limb's colour histogram from the pixels inside it.

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        inside: the limbs' pixels at the frame's pose, :math:`(B, N >= 4, H, W)`
            (:func:`~torchballet.likelihood.masks.limb_masks`, best shrunk a
            little so no background pixel counts).
        bins: bins per channel.
        min_pixels: a limb with fewer pixels (seen end-on, out of the image) takes the
            histogram of all the arms' pixels instead.

    Returns:
        the :class:`AppearanceModel`.
    """
    check_shape(inside, (features.shape[0], None, *features.shape[2:]), "inside")
    if inside.shape[1] < N_LIMBS:
        raise ShapeError(f"inside needs the 4 limbs in dim 1, got {tuple(inside.shape)}")
    weights = _limb_weights(inside)
    limbs = colour_histogram(features, weights, bins)  # (B, 4, n)
    arms = colour_histogram(features, weights.sum(1, keepdim=True), bins)  # (B, 1, n)
    enough = (weights.flatten(2).sum(-1) >= min_pixels).unsqueeze(-1)
    return AppearanceModel(torch.where(enough, limbs, arms))


def update_foreground(
    model: AppearanceModel,
    features: torch.Tensor,
    inside: torch.Tensor,
    confidence: torch.Tensor,
    *,
    rate: float,
    min_confidence: float,
    min_pixels: int = 8,
    index: torch.Tensor | None = None,
) -> AppearanceModel:
    """Blend in each limb's colours at the estimate where the estimate is trusted.

    Limb ``l`` of video ``b`` moves towards the frame's histogram at
    ``rate * confidence[b, arm(l)]`` when that confidence is at least
    ``min_confidence`` and the limb shows ``min_pixels`` pixels; otherwise it stays.

    Args:
        model: the current :class:`AppearanceModel` of ``B`` videos.
        features: colour features :math:`(B, C, H, W)`.
        inside: the limbs' pixels at the estimate, :math:`(B, N >= 4, H, W)` (as in
            :func:`fit_foreground`).
        confidence: per arm in ``[0, 1]``, :math:`(B, A=2)`.
        rate: update rate per frame in ``[0, 1]``.
        min_confidence: least confidence for an update.
        min_pixels: least visible pixels of a limb for an update.
        index: the colour bins of ``features`` (``colour_bin_index``) if already computed.

    Returns:
        the updated :class:`AppearanceModel`.
    """
    nb = model.batch_size
    check_shape(confidence, (nb, 2), "confidence")
    bins = _bins_of(model, features.shape[1])
    check_shape(inside, (nb, None, *features.shape[2:]), "inside")
    # every other row and column: a quarter of the work for a smoothed histogram
    weights = _limb_weights(inside[..., ::2, ::2])
    sub = None if index is None else index[..., ::2, ::2]
    frame = colour_histogram(features[..., ::2, ::2], weights, bins, index=sub)
    conf = confidence.detach().to(torch.float32).clamp(0.0, 1.0).repeat_interleave(2, dim=1)
    ok = (conf >= min_confidence) & (4.0 * weights.flatten(2).sum(-1) >= min_pixels)
    w = (rate * conf * ok).unsqueeze(-1)  # (B, 4, 1)
    return AppearanceModel((1.0 - w) * model.histogram + w * frame)


def _bins_of(model: AppearanceModel, n_channels: int) -> int:
    bins = round(model.histogram.shape[-1] ** (1.0 / n_channels))
    if bins**n_channels != model.histogram.shape[-1]:
        raise ShapeError(
            f"appearance histograms of {model.histogram.shape[-1]} bins do not fit "
            f"{n_channels} colour channels"
        )
    return int(bins)


def log_ratio_maps(
    model: AppearanceModel, features: torch.Tensor, log_background: torch.Tensor, *,
    uniform: float, index: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log p_fg,l(x) - log p_bg(x, pixel)`` of every pixel for each limb.

    Args:
        model: the foreground of ``B`` videos.
        features: colour features :math:`(B, C, H, W)`.
        log_background: :func:`~torchballet.likelihood.background.background_log_density`,
            :math:`(B, 1, H, W)`.
        uniform: share of the uniform density in each limb's model.
        index: the features' colour bins (``colour_bin_index``) if already computed.

    Returns:
        log ratios with shape :math:`(B, 4, H, W)`.
    """
    if not 0.0 < uniform <= 1.0:
        raise ConfigError(f"foreground uniform share must be in (0, 1], got {uniform}")
    log_fg = histogram_log_density(model.histogram, features,
                                   _bins_of(model, features.shape[1]), uniform=uniform,
                                   index=index)
    return log_fg.sub_(log_background)


def foreground_probability(
    model: AppearanceModel, features: torch.Tensor, log_background: torch.Tensor, *,
    uniform: float, prior: float = 0.5, index: torch.Tensor | None = None,
) -> torch.Tensor:
    """Posterior probability that each pixel shows an arm rather than the background.

    The arms' colour model is the mean of the four limbs' histograms.

    Args:
        model: the foreground of ``B`` videos.
        features: colour features :math:`(B, C, H, W)`.
        log_background: :math:`(B, 1, H, W)` background log densities.
        uniform: share of the uniform density in the arms' model.
        prior: prior probability of the foreground.
        index: the features' colour bins (``colour_bin_index``) if already computed.

    Returns:
        probabilities in ``[0, 1]`` with shape :math:`(B, 1, H, W)`.
    """
    if not 0.0 < prior < 1.0:
        raise ConfigError(f"foreground prior must be in (0, 1), got {prior}")
    arms = AppearanceModel(model.histogram.mean(1, keepdim=True))
    log_fg = histogram_log_density(arms.histogram, features,
                                   _bins_of(model, features.shape[1]), uniform=uniform,
                                   index=index)
    logit = log_fg - log_background + torch.logit(torch.tensor(prior)).item()
    return torch.sigmoid(logit)


def gaussian_blur(maps: torch.Tensor, sigma: float) -> torch.Tensor:
    """Separable Gaussian blur of every channel, :math:`(B, M, H, W)` in and out.

    Args:
        maps: shape :math:`(B, M, H, W)`.
        sigma: standard deviation in pixels (the kernel spans ``+-3 sigma``).
    """
    if not sigma > 0:
        return maps
    radius = max(1, int(math.ceil(3.0 * sigma)))
    x = torch.arange(-radius, radius + 1, dtype=maps.dtype, device=maps.device)
    k = torch.exp(-0.5 * (x / sigma).square())
    k = k / k.sum()
    nb, m, h, w = maps.shape
    flat = maps.reshape(nb * m, 1, h, w)
    flat = F.conv2d(F.pad(flat, (radius, radius, 0, 0), mode="replicate"), k.reshape(1, 1, 1, -1))
    flat = F.conv2d(F.pad(flat, (0, 0, radius, radius), mode="replicate"), k.reshape(1, 1, -1, 1))
    return flat.reshape(nb, m, h, w)


def ratio_texture_log_likelihood(
    log_ratio: torch.Tensor, samples: torch.Tensor, *, weight: float = 1.0, clip: float = 3.0,
    stride: int = 1,
) -> torch.Tensor:
    """Per-limb texture log-likelihood: clipped block means of the log ratio, summed.

    Args:
        log_ratio: :func:`log_ratio_maps`, shape :math:`(B, 4, H, W)`.
        samples: block sample points in pixels, :math:`(B, P, 4, n_blocks, n_samples, 2)`.
        weight: weight of the texture term.
        clip: soft bound on each block's mean log ratio.
        stride: the maps are of frames reduced ``stride`` times
            (:func:`~torchballet.likelihood.background.reduce_frames`); the samples
            stay in full-resolution pixels.

    Returns:
        log-likelihood with shape :math:`(B, P, 4)`, differentiable in ``samples``.

    Example:
        >>> ratio = torch.zeros(1, 4, 20, 30)
        >>> ratio_texture_log_likelihood(ratio, torch.rand(1, 5, 4, 6, 4, 2) * 19).shape
        torch.Size([1, 5, 4])
    """
    check_shape(log_ratio, (None, N_LIMBS, None, None), "log_ratio")
    check_shape(samples, (log_ratio.shape[0], None, N_LIMBS, None, None, 2), "samples")
    if not clip > 0:
        raise ConfigError(f"texture clip must be > 0, got {clip}")
    nb, npart, _, n_blocks, ns, _ = samples.shape
    h, w = log_ratio.shape[-2:]
    # One map per (video, limb), each read at its own limb's samples.
    grid = pixel_grid(samples.transpose(1, 2).reshape(nb * N_LIMBS, 1, npart * n_blocks * ns, 2),
                      h, w, stride)
    maps = log_ratio.to(grid.dtype).reshape(nb * N_LIMBS, 1, h, w)
    vals = F.grid_sample(maps, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    block = vals.reshape(nb, N_LIMBS, npart, n_blocks, ns).mean(-1)
    score = clip * torch.tanh(block / clip)
    return weight * score.sum(-1).transpose(1, 2)
