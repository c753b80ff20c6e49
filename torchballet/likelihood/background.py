"""A per-video background model for a static camera, kept up to date while tracking.

Everything that is not the moving arms is background: the room, and also the fixed
torso and head of the body model (they do not move in the image of a static camera).
The model of video ``b`` holds, per pixel, a Gaussian over the colour features of
:func:`~torchballet.likelihood.texture.colour_features` (mean and variance per
channel) and how much that pixel has been seen (``known`` in ``[0, 1]``: pixels under
the arms in the first frame are unknown until the arms move off them), plus a global
colour histogram of all background pixels for robustness (noise, small camera shake,
what a pixel's Gaussian has not seen). Its colour density is::

    p_bg(x, pixel) = k (1 - g) N(x; mean, var) + (1 - k (1 - g)) p_global(x)

with ``k`` the pixel's ``known`` and ``g`` the global weight; ``p_global`` mixes the
histogram with a uniform floor. A global brightness gain (the median over known
pixels of observed / learned intensity) absorbs lighting drift before the Gaussian
is evaluated.

Functional core: :func:`fit_background`, :func:`update_background` (a running average
over the pixels far from the estimate's silhouette, the masks of
:mod:`~torchballet.likelihood.masks`) and :func:`background_log_density`.
:class:`~torchballet.likelihood.image.ImageLikelihood` holds one :class:`BackgroundModel`
per video.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from torchballet._checks import check_shape
from torchballet.errors import ConfigError, ShapeError

# The arms' silhouette masks live in ``masks``; their old home re-exports them.
from torchballet.likelihood.masks import limb_mask_set, limb_masks, reduced_grid, torso_mask
from torchballet.likelihood.texture import colour_histogram, histogram_log_density

__all__ = [
    "BackgroundModel",
    "limb_masks",
    "limb_mask_set",
    "torso_mask",
    "reduced_grid",
    "reduce_frames",
    "local_variance",
    "noise_std",
    "feature_noise_var",
    "inpaint",
    "fit_background",
    "update_background",
    "brightness_gain",
    "background_log_density",
    "select_videos",
]

_LOG_2PI = math.log(2.0 * math.pi)


class BackgroundModel(NamedTuple):
    """Learned background of ``B`` videos (see the module docstring).

    Attributes:
        mean: per-pixel mean colour features, shape :math:`(B, C, H, W)`.
        var: per-pixel variance of the features, shape :math:`(B, C, H, W)`.
        known: how much each pixel has been seen, in ``[0, 1]``, shape :math:`(B, 1, H, W)`.
        histogram: global background colour histogram, shape :math:`(B, bins ** C)`.
        noise: the camera's pixel noise (RGB standard deviation) per video, :math:`(B,)`.
        seen: 1 where the pixel has been observed as background (not only filled in),
            shape :math:`(B, 1, H, W)`; its first observation replaces the fill.
    """

    mean: torch.Tensor
    var: torch.Tensor
    known: torch.Tensor
    histogram: torch.Tensor
    noise: torch.Tensor
    seen: torch.Tensor

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.mean.shape[0])


def select_videos(model: BackgroundModel, batch: int) -> BackgroundModel:
    """The model for a batch of ``batch`` videos: itself, or one video's broadcast.

    Raises:
        ShapeError: when the model holds neither ``batch`` videos nor one.
    """
    if model.batch_size == batch:
        return model
    if model.batch_size == 1:
        return BackgroundModel(*(t.expand(batch, *t.shape[1:]) for t in model))
    raise ShapeError(
        f"the background model was fitted on B={model.batch_size} videos but the frames "
        f"have B={batch}; initialize the likelihood on this batch"
    )


def reduce_frames(frames: torch.Tensor, stride: int) -> torch.Tensor:
    """Average ``stride x stride`` pixel blocks (the last partial ones dropped).

    The background and colour models work at this reduced resolution: a quarter of
    the per-frame arithmetic at ``stride = 2``, and half the pixel noise.

    Args:
        frames: shape :math:`(B, C, H, W)`.
        stride: block size (1: unchanged).

    Returns:
        shape :math:`(B, C, H // stride, W // stride)`.
    """
    if stride == 1:
        return frames
    if stride != 2 or frames.requires_grad or not frames.is_floating_point():
        return F.avg_pool2d(frames, stride)
    # avg_pool2d's sum in its order ((a + b) + c) + d, times 1/4: its bits, 3x faster
    h, w = frames.shape[-2] // 2 * 2, frames.shape[-1] // 2 * 2
    top, bottom = frames[..., 0:h:2, :w], frames[..., 1:h:2, :w]
    out = torch.add(top[..., 0::2], top[..., 1::2])
    return out.add_(bottom[..., 0::2]).add_(bottom[..., 1::2]).mul_(0.25)


def noise_std(frames: torch.Tensor) -> torch.Tensor:
    """Pixel noise of each frame, RGB standard deviation (robust, from one frame).

    The median absolute response to the 3x3 kernel ``[[1,-2,1],[-2,4,-2],[1,-2,1]]``
    (which cancels smooth image structure; its L2 norm is 6), scaled to a Gaussian's
    standard deviation; the median ignores the edges.

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.

    Returns:
        noise standard deviations with shape :math:`(B,)`.
    """
    k = torch.tensor([[1.0, -2.0, 1.0], [-2.0, 4.0, -2.0], [1.0, -2.0, 1.0]])
    nb, nc = frames.shape[:2]
    resp = F.conv2d(frames.detach().to(torch.float32).reshape(nb * nc, 1, *frames.shape[2:]),
                    k.reshape(1, 1, 3, 3))
    mad = resp.abs().flatten(1).median(dim=1).values.reshape(nb, nc).mean(1)
    return mad / (0.6745 * 6.0)


def feature_noise_var(
    features: torch.Tensor, noise: torch.Tensor, floor: float = 0.05
) -> torch.Tensor:
    """Variance of the colour features caused by RGB pixel noise (first-order propagation).

    With ``r = (R + f/3) / (S + f)``, ``S = R + G + B`` and independent noise of variance
    ``s^2`` per channel: ``var r = s^2 ((1 - r)^2 + 2 r^2) / (S + f)^2`` (likewise ``g``)
    and ``var I = s^2 / 3``. Dark pixels have noisy chromaticity.

    Args:
        features: ``(r, g, I)`` from :func:`~torchballet.likelihood.texture.colour_features`,
            :math:`(B, 3, H, W)`.
        noise: RGB noise standard deviations :math:`(B,)`.
        floor: the ``floor`` of :func:`~torchballet.likelihood.texture.colour_features`.

    Returns:
        variances with shape :math:`(B, 3, H, W)`.
    """
    s2 = noise.reshape(-1, 1, 1, 1).square()
    chroma = features[:, :2]
    total = 3.0 * features[:, 2:3] + floor
    var_c = s2 * ((1.0 - chroma).square() + 2.0 * chroma.square()) / total.square()
    return torch.cat([var_c, (s2 / 3.0).expand_as(total)], dim=1)


def local_variance(features: torch.Tensor, window: int) -> torch.Tensor:
    """Per-channel variance of each pixel's ``window x window`` neighbourhood.

    A pixel on a textured or edge-rich part of the background is less certain under
    small shifts (blur, compression, camera shake) than one on a flat wall.

    Args:
        features: shape :math:`(B, C, H, W)`.
        window: odd neighbourhood size in pixels (1: zeros).

    Returns:
        variances with shape :math:`(B, C, H, W)`.
    """
    if window <= 1:
        return torch.zeros_like(features)
    # OpenCV's box filter: an order of magnitude faster than a stride-1 pooling
    x = features.detach().to(torch.float32).permute(0, 2, 3, 1).contiguous().cpu().numpy()
    out = np.empty_like(x)
    for b, img in enumerate(x):  # one call per video
        m1 = cv2.blur(img, (window, window), borderType=cv2.BORDER_REPLICATE)
        m2 = cv2.blur(img * img, (window, window), borderType=cv2.BORDER_REPLICATE)
        out[b] = (m2 - m1 * m1).reshape(img.shape)
    var = torch.from_numpy(out).to(features.device).permute(0, 3, 1, 2)
    return var.clamp_(min=0.0).contiguous()


def inpaint(features: torch.Tensor, unknown: torch.Tensor, radius: float = 5.0) -> torch.Tensor:
    """Fill the unknown pixels of each image from their surroundings (OpenCV Telea).

    Args:
        features: values in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        unknown: ``True`` (or 1) where a pixel is to be filled, :math:`(B, 1, H, W)`.
        radius: neighbourhood of the fill, pixels.

    Returns:
        the filled images, :math:`(B, 3, H, W)` (known pixels unchanged up to 1/255).
    """
    check_shape(features, (None, 3, None, None), "features")
    imgs = (features.detach().permute(0, 2, 3, 1).clamp(0, 1) * 255.0 + 0.5)
    imgs8 = imgs.to(torch.uint8).cpu().numpy()
    masks = (unknown.detach()[:, 0] > 0.5).to(torch.uint8).cpu().numpy()
    out = np.stack([
        cv2.inpaint(np.ascontiguousarray(img), np.ascontiguousarray(m), radius, cv2.INPAINT_TELEA)
        if m.any() else img
        for img, m in zip(imgs8, masks)  # one call per video
    ])
    filled = torch.from_numpy(out).to(features.device, torch.float32).div_(255.0)
    filled = filled.permute(0, 3, 1, 2)
    keep = unknown.detach() <= 0.5
    return torch.where(keep, features.detach().to(torch.float32), filled)


def fit_background(
    features: torch.Tensor,
    seen: torch.Tensor,
    noise: torch.Tensor,
    *,
    bins: int,
    std_floor: float,
    window: int = 5,
    inpaint_weight: float = 0.0,
    trusted_fill: torch.Tensor | None = None,
) -> BackgroundModel:
    """Learn the background from one frame, away from the arms at their known pose.

    The pixels near the arms are not seen; with ``inpaint_weight > 0`` they start from
    their surroundings filled in (:func:`inpaint`, from the seen pixels only: the wall
    beside an arm is a better guess of what lies behind it than the frame's global
    colours), with that weight as their ``known`` and a wider variance. Fills outside
    ``trusted_fill`` (e.g. inside the torso box, which the fill would paint with the
    colours of legs or neck) stay unknown.

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        seen: pixels that show the background, :math:`(B, 1, H, W)` in ``{0, 1}`` (away
            from the arms' silhouette at the frame's pose grown by a margin,
            :func:`~torchballet.likelihood.masks.limb_masks`, and maybe from the torso,
            :func:`~torchballet.likelihood.masks.torso_mask`).
        noise: RGB noise standard deviation per video, :math:`(B,)` (:func:`noise_std`).
        bins: bins per channel of the global histogram.
        std_floor: least standard deviation of a pixel's Gaussian, per channel.
        window: neighbourhood of the initial variance (:func:`local_variance`).
        inpaint_weight: ``known`` of the filled-in pixels, in ``[0, 1)``.
        trusted_fill: where a fill may be trusted, :math:`(B, 1, H, W)` in ``{0, 1}``;
            ``None``: everywhere.

    Returns:
        the :class:`BackgroundModel` of the ``B`` videos.
    """
    check_shape(features, (None, None, None, None), "features")
    check_shape(seen, (features.shape[0], 1, *features.shape[2:]), "seen")
    check_shape(noise, (features.shape[0],), "noise")
    if not std_floor > 0:
        raise ConfigError(f"background std_floor must be > 0, got {std_floor}")
    if not 0.0 <= inpaint_weight < 1.0:
        raise ConfigError(f"inpaint_weight must be in [0, 1), got {inpaint_weight}")
    feats = features.detach().to(torch.float32)
    seen = seen.detach().to(torch.float32)
    hist = colour_histogram(feats, seen, bins)[:, 0]
    mean = feats.clone()
    # a pixel's next value differs from this one by two draws of the noise
    noise_var = feature_noise_var(feats, noise)
    var = (local_variance(feats, window) + 2.0 * noise_var).clamp_(min=std_floor**2)
    known = seen
    if inpaint_weight > 0 and feats.shape[1] == 3:
        mean = inpaint(feats, 1.0 - seen)
        # the fill is a guess: its variance is that of its neighbourhood, at least 4 floors
        fill_var = local_variance(mean, 2 * window + 1) + 2.0 * feature_noise_var(mean, noise)
        var = torch.where(seen > 0.5, var, fill_var.clamp(min=(2 * std_floor) ** 2))
        trust = torch.ones_like(seen) if trusted_fill is None else trusted_fill.to(seen)
        known = seen + (1.0 - seen) * inpaint_weight * trust
    return BackgroundModel(mean=mean, var=var, known=known, histogram=hist,
                           noise=noise.detach().to(torch.float32), seen=seen.clone())


def update_background(
    model: BackgroundModel,
    features: torch.Tensor,
    away: torch.Tensor,
    confidence: torch.Tensor,
    *,
    rate: float,
    std_floor: float,
    index: torch.Tensor | None = None,
) -> BackgroundModel:
    """One running-average step over the pixels far from the estimate's silhouette.

    A pixel in ``away`` (far from the arms) is blended into its Gaussian at
    ``rate * confidence`` (a pixel never observed takes the new value outright, scaled by the
    confidence alone); the global histogram moves at the same rate. Pixels near the
    estimate are left as they are, so a moving arm is not learned as background.

    Args:
        model: the current model of ``B`` videos.
        features: the frame's colour features, :math:`(B, C, H, W)`.
        away: pixels far from the estimate's silhouette, :math:`(B, 1, H, W)` in
            ``{0, 1}`` (as ``seen`` in :func:`fit_background`).
        confidence: trust in the estimate per video in ``[0, 1]``, :math:`(B,)`.
        rate: update rate per frame in ``[0, 1]``.
        std_floor: least standard deviation per channel.
        index: the colour bins of ``features`` (``colour_bin_index``) if already computed.

    Returns:
        the updated :class:`BackgroundModel`.
    """
    nb = model.batch_size
    check_shape(features, (nb, model.mean.shape[1], *model.mean.shape[2:]), "features")
    check_shape(away, (nb, 1, *model.mean.shape[2:]), "away")
    check_shape(confidence, (nb,), "confidence")
    feats = features.detach().to(torch.float32)
    conf = confidence.detach().to(torch.float32).clamp(0.0, 1.0).reshape(nb, 1, 1, 1)
    away = away.detach().to(torch.float32)
    known = model.known
    # a pixel's first observation replaces its fill (or nothing); later ones blend in
    first = 1.0 - model.seen
    not_first = 1.0 - first
    w = (away * conf).mul_(first + not_first * rate)  # (B, 1, H, W)
    resid = feats - model.mean
    # a pixel not seen before keeps its prior variance (the fill's, or the first frame's
    # neighbourhood's): one residual says little about the spread (fresh buffers in place)
    target_var = resid.square().mul_(not_first).add_(first * model.var)
    mean = (w * resid).add_(model.mean)
    # (a running mean of squared residuals includes the camera noise: no noise floor)
    var = target_var.mul_(w).add_((1.0 - w) * model.var).clamp_(min=std_floor**2)
    new_known = known + away * conf * (1.0 - known)
    # the global histogram from every other row and column: a quarter of the work
    sub = None if index is None else index[..., ::2, ::2]
    frame_hist = colour_histogram(feats[..., ::2, ::2], away[..., ::2, ::2], _bins_of(model),
                                  index=sub)[:, 0]
    h_rate = rate * conf.reshape(nb, 1) * (away.flatten(1).amax(1, keepdim=True))
    hist = (1.0 - h_rate) * model.histogram + h_rate * frame_hist
    seen = torch.maximum(model.seen, away * (conf > 0).to(away))
    return BackgroundModel(mean=mean, var=var, known=new_known, histogram=hist,
                           noise=model.noise, seen=seen)


def _bins_of(model: BackgroundModel) -> int:
    n_bins, nc = model.histogram.shape[-1], model.mean.shape[1]
    bins = round(n_bins ** (1.0 / nc))
    assert bins**nc == n_bins
    return int(bins)


def brightness_gain(
    model: BackgroundModel, features: torch.Tensor, stride: int = 4
) -> torch.Tensor:
    """Global brightness gain of each frame against its background model.

    The median, over known pixels (every ``stride``-th row and column), of the observed
    intensity divided by the learned one: lighting drift and camera auto-exposure
    scale the intensity channel of the whole frame alike.

    Args:
        model: the background of ``B`` videos.
        features: colour features (intensity last) with shape :math:`(B, C, H, W)`.
        stride: subsampling of the pixels.

    Returns:
        gains with shape :math:`(B,)` (1 where no pixel is known).
    """
    obs = features[:, -1, ::stride, ::stride].flatten(1)
    ref = model.mean[:, -1, ::stride, ::stride].flatten(1)
    ok = (model.known[:, 0, ::stride, ::stride].flatten(1) > 0.5) & (ref > 0.05)
    ratio = torch.where(ok, obs / ref.clamp(min=0.05), torch.full_like(obs, math.nan))
    gain = torch.nanmedian(ratio, dim=1).values
    return torch.where(torch.isfinite(gain), gain, torch.ones_like(gain)).clamp(0.25, 4.0)


def background_log_density(
    model: BackgroundModel,
    features: torch.Tensor,
    *,
    global_weight: float,
    uniform: float,
    gain: torch.Tensor | None = None,
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log p_bg(x, pixel)`` of every pixel (the mixture of the module docstring).

    Args:
        model: the background of ``B`` videos.
        features: colour features with shape :math:`(B, C, H, W)`.
        global_weight: ``g``, share of the global histogram where a pixel is known.
        uniform: share of the uniform density inside ``p_global``.
        gain: brightness gains :math:`(B,)` applied to the learned intensity, or ``None``.
        index: the features' colour bins (``colour_bin_index``) if already computed.

    Returns:
        log densities with shape :math:`(B, 1, H, W)`.
    """
    nb, nc = features.shape[:2]
    check_shape(features, (model.batch_size, model.mean.shape[1], *model.mean.shape[2:]),
                "features")
    feats = features.to(torch.float32)
    # By channel, in place: the gain scales the intensity (last) only, and the sums run
    # over the channels in the order of ``sum(1)``.
    maha = logdet = torch.empty(0)
    for ch in range(nc):
        mean, var = model.mean[:, ch : ch + 1], model.var[:, ch : ch + 1]
        if gain is not None and ch == nc - 1:
            g = gain.to(mean.dtype).reshape(nb, 1, 1, 1)
            mean, var = mean * g, var * g.square().clamp(min=1.0)
        term = (feats[:, ch : ch + 1] - mean).square_().div_(var)
        maha = term if ch == 0 else maha.add_(term)
        logdet = var.log() if ch == 0 else logdet.add_(var.log())
    log_gauss = maha.add_(logdet).add_(nc * _LOG_2PI).mul_(-0.5)
    log_global = histogram_log_density(model.histogram[:, None], feats, _bins_of(model),
                                       uniform=uniform, index=index)
    k = model.known * (1.0 - global_weight)
    return torch.logaddexp(
        torch.log(k.clamp(min=1e-6)) + log_gauss, torch.log((1.0 - k).clamp(min=1e-6)) + log_global
    )
