"""The hands: a colour cue at the end of each forearm.

A forearm in front of a torso of its own colour has no edges and no colour contrast:
the limb terms are flat there, and a fast arm is lost (``docs/results/tracking.md``,
session 6). The hand (skin, a glove) usually differs from the sleeve and the clothes,
and it is where the arm's pose shows most. :func:`fit_hands` learns one colour
histogram of both hands from the first frame at the known pose (the pixels of a disc
beyond each wrist that lie inside no limb) and one of the clothes (arms and torso
box); each frame's :func:`hand_ratio_map` is the log ratio of the hands' model to the
larger of the background's per-pixel density (the one the limb ratio uses) and the
clothes'; :func:`hand_log_likelihood` reads it at seven points of the disc where each
particle's hand lies, one clipped mean per arm. :func:`update_hands` lets both
histograms follow confident frames (``ImageLikelihoodConfig.hand_rate``, off by
default: no gain on the tuning world).

A video whose hands look like the sleeves (bare forearms of the same colour, hands
not drawn, gloves of the sleeve's colour) gets no hand term: the model is marked
unusable when its raw colour histogram overlaps a forearm's or the background's by
more than ``max_overlap`` (Bhattacharyya coefficient), or when too few hand pixels
are seen.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F

from torchballet._checks import check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.likelihood.foreground import AppearanceModel, log_ratio_maps
from torchballet.likelihood.texture import colour_bin_index, colour_histogram, pixel_grid

__all__ = [
    "HandModel",
    "hand_centres",
    "hand_samples",
    "fit_hands",
    "update_hands",
    "hand_ratio_map",
    "hand_log_likelihood",
]

#: Sample pattern of a hand, in units of its radius: the centre and a ring of six.
_RING = 6


def _pattern(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    a = torch.arange(_RING, dtype=torch.float64) * (2.0 * math.pi / _RING)
    ring = 0.6 * torch.stack([torch.cos(a), torch.sin(a)], -1)
    return torch.cat([torch.zeros(1, 2, dtype=torch.float64), ring]).to(dtype=dtype, device=device)


class HandModel(NamedTuple):
    """The hands' colour of ``B`` videos.

    Attributes:
        histogram: one histogram of both hands per video, :math:`(B, 1, bins^C)`.
        usable: bool :math:`(B,)`, whether the hands differ enough from the forearms
            (and were seen) for the term to count.
        overlap: the largest Bhattacharyya coefficient of the hands' raw histogram
            with the forearms' and the background's, :math:`(B,)` (a diagnostic; 1 =
            the same colours).
        clothes: one histogram of the arms' and the torso's clothing,
            :math:`(B, 1, bins^C)`: the alternative to a hand where the background
            model does not reach (the torso box, the arms).
    """

    histogram: torch.Tensor
    usable: torch.Tensor
    overlap: torch.Tensor
    clothes: torch.Tensor

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.histogram.shape[0])


def hand_centres(
    angles: torch.Tensor, body: ArmBody, camera: Camera, reach: float = 0.45
) -> torch.Tensor:
    """Pixel centre of each hand, ``reach`` hand lengths beyond the wrist.

    The hand continues the forearm, so its image offset from the wrist is the
    forearm's image vector scaled by ``reach * hand_length / forearm_length`` (the
    camera is a scaled orthographic one: the foreshortening is the forearm's).

    Args:
        angles: radians :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.
        reach: hand lengths from the wrist to the hand's centre.

    Returns:
        pixels :math:`(..., A, 2)`.
    """
    kp = keypoints_2d(angles, body, camera)  # (..., A, 3, 2)
    elbow, wrist = kp[..., 1, :], kp[..., 2, :]
    return wrist + (wrist - elbow) * (reach * body.hand_length / body.forearm_length)


def hand_samples(
    angles: torch.Tensor, body: ArmBody, camera: Camera, *, reach: float = 0.45,
    radius: float = 0.3,
) -> torch.Tensor:
    """Points of each hand's disc, :math:`(..., A, 7, 2)` pixels.

    Args:
        angles: radians :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.
        reach: see :func:`hand_centres`.
        radius: the disc's radius in hand lengths.
    """
    c = hand_centres(angles, body, camera, reach)
    r = radius * body.hand_length * camera.scale
    return c.unsqueeze(-2) + r * _pattern(c.dtype, c.device)


def _hand_masks(
    features: torch.Tensor, inside: torch.Tensor, centres: torch.Tensor, radius: float,
    stride: int, torso: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(hands, dressed, discs)`` masks :math:`(B, 1, H, W)` on the reduced grid."""
    nb, _, h, w = features.shape
    check_shape(inside, (nb, None, h, w), "inside")
    check_shape(centres, (nb, 2, 2), "centres")
    # pixel centres of the reduced grid in full-resolution coordinates
    ys = (torch.arange(h, dtype=torch.float32) * stride + 0.5 * (stride - 1)).view(1, 1, h, 1)
    xs = (torch.arange(w, dtype=torch.float32) * stride + 0.5 * (stride - 1)).view(1, 1, 1, w)
    c = centres.detach().to(torch.float32)
    d2 = (xs - c[..., 0, None, None]).square() + (ys - c[..., 1, None, None]).square()
    discs = (d2 <= radius * radius).any(1, keepdim=True)  # (B, 1, H, W)
    limbs = inside[:, :4].bool().any(1, keepdim=True)
    hands = discs & ~limbs
    dressed = limbs
    if torso is not None:
        check_shape(torso, (None, 1, h, w), "torso")
        dressed = dressed | torso.bool()
    return hands, dressed & ~discs, discs


def fit_hands(
    features: torch.Tensor, inside: torch.Tensor, centres: torch.Tensor, radius: float, *,
    bins: int, background: torch.Tensor | None = None, torso: torch.Tensor | None = None,
    stride: int = 1, min_pixels: int = 4, max_overlap: float = 0.8,
) -> HandModel:
    """Learn the hands' colour from the first frame.

    The hands' pixels are those of the discs the term scores (centre
    :func:`hand_centres`, ``radius`` pixels) that lie inside no limb.

    Args:
        features: colour features at the models' resolution, :math:`(B, C, H, W)`.
        inside: the limbs' interiors at the first pose, :math:`(B, N >= 4, H, W)`
            (:func:`~torchballet.likelihood.masks.limb_masks`; limbs 1 and 3 are the
            forearms).
        centres: the hands' centres at the first pose, full-resolution pixels
            :math:`(B, A=2, 2)`.
        radius: the discs' radius in full-resolution pixels.
        bins: bins per channel.
        background: the background's pixels :math:`(B, 1, H, W)` (hands not drawn
            show the background beyond the wrist); ``None``: not compared.
        torso: the torso box's pixels :math:`(B, 1, H, W)`, whose clothing joins the
            arms' in :attr:`HandModel.clothes`; ``None``: the arms' only.
        stride: the features' reduction of the frames.
        min_pixels: fewer hand pixels than this make the model unusable.
        max_overlap: a larger Bhattacharyya coefficient between the hands' raw colour
            histogram and either forearm's (or the background's) makes the model
            unusable.

    Returns:
        the :class:`HandModel`.
    """
    nb, _, h, w = features.shape
    if not 0.0 < max_overlap <= 1.0:
        raise ConfigError(f"hand max_overlap must be in (0, 1], got {max_overlap}")
    hands, dressed, _ = _hand_masks(features, inside, centres, radius, stride, torso)
    hands_f = hands.to(torch.float32)
    index = colour_bin_index(features, bins)
    hist = colour_histogram(features, hands_f, bins, index=index)  # smoothed: the density
    raw = colour_histogram(features, hands_f, bins, smooth=False, index=index)
    others = inside[:, [1, 3]].to(torch.float32)
    if background is not None:
        check_shape(background, (nb, 1, h, w), "background")
        others = torch.cat([others, background.to(torch.float32)], 1)
    ref = colour_histogram(features, others, bins, smooth=False, index=index)
    overlap = torch.sqrt(raw * ref).sum(-1).amax(-1)  # (B,)
    usable = (hands_f.flatten(1).sum(-1) >= min_pixels) & (overlap <= max_overlap)
    clothes = colour_histogram(features, dressed.to(torch.float32), bins, index=index)
    return HandModel(hist, usable, overlap, clothes)


def update_hands(
    model: HandModel, features: torch.Tensor, inside: torch.Tensor, centres: torch.Tensor,
    radius: float, confidence: torch.Tensor, *, bins: int, rate: float,
    min_confidence: float, torso: torch.Tensor | None = None, stride: int = 1,
    min_pixels: int = 4, index: torch.Tensor | None = None,
) -> HandModel:
    """Follow the hands' and the clothes' colours after a tracked frame.

    As the limbs' colour models do (:func:`~torchballet.likelihood.foreground.update_foreground`):
    each video's histograms move towards this frame's at the estimate by
    ``rate * confidence`` when its confidence is at least ``min_confidence`` (and
    enough hand pixels are seen); the usable flags and overlaps stay the first
    frame's.

    Args:
        model: the hands' model of the ``B`` videos (or of one, shared).
        features: this frame's colour features at the models' resolution.
        inside: the limbs' interiors at the estimate, :math:`(B, N >= 4, H, W)`.
        centres: the hands' centres at the estimate, :math:`(B, A=2, 2)` pixels.
        radius: the discs' radius in full-resolution pixels.
        confidence: per video in ``[0, 1]``, :math:`(B,)` (the less confident arm).
        bins: bins per channel.
        rate: the learning rate.
        min_confidence: no learning below this confidence.
        torso: the torso box :math:`(B, 1, H, W)` or ``None``.
        stride: the features' reduction of the frames.
        min_pixels: fewer hand pixels than this: no learning for that video.
        index: the colour bins of ``features`` (``colour_bin_index``) if already computed.

    Returns:
        the new :class:`HandModel`.
    """
    nb = features.shape[0]
    hist, clothes = model.histogram, model.clothes
    usable, overlap = model.usable, model.overlap
    if model.batch_size != nb:
        hist, clothes = hist.expand(nb, -1, -1), clothes.expand(nb, -1, -1)
        usable, overlap = usable.expand(nb), overlap.expand(nb)
    hands, dressed, _ = _hand_masks(features, inside, centres, radius, stride, torso)
    hands_f = hands.to(torch.float32)
    seen = hands_f.flatten(1).sum(-1) >= min_pixels
    conf = confidence.detach().to(torch.float32)
    w = (rate * conf * ((conf >= min_confidence) & seen)).view(nb, 1, 1)
    if index is None:
        index = colour_bin_index(features, bins)
    new_hist = colour_histogram(features, hands_f, bins, index=index)
    new_clothes = colour_histogram(features, dressed.to(torch.float32), bins, index=index)
    return HandModel((1.0 - w) * hist + w * new_hist, usable, overlap,
                     (1.0 - w) * clothes + w * new_clothes)


def hand_ratio_map(
    model: HandModel, features: torch.Tensor, log_background: torch.Tensor, *,
    uniform: float, index: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log p_hand(x) - max(log p_bg(x, pixel), log p_clothes(x))``, :math:`(B, 1, H, W)`.

    The background model does not cover the torso box (it wears the clothes) nor
    the arms; there the alternative to a hand is the clothing. Zero for the videos
    whose hand model is not usable.
    """
    nb = features.shape[0]
    hist, clothes, usable = model.histogram, model.clothes, model.usable
    if model.batch_size != nb:
        hist, clothes = hist.expand(nb, -1, -1), clothes.expand(nb, -1, -1)
        usable = usable.expand(nb)
    two = AppearanceModel(torch.cat([hist, clothes], 1))
    both = log_ratio_maps(two, features, log_background, uniform=uniform, index=index)
    ratio = both[:, :1] - both[:, 1:].clamp(min=0.0)  # log p_hand - max(log p_bg, log p_cl)
    return ratio * usable.to(ratio.dtype).view(nb, 1, 1, 1)


def hand_log_likelihood(
    ratio: torch.Tensor, samples: torch.Tensor, *, weight: float, clip: float, stride: int = 1
) -> torch.Tensor:
    """Per-arm hand term: the clipped mean log ratio over each hand's disc.

    Args:
        ratio: :func:`hand_ratio_map`, :math:`(B, 1, H, W)` at the models' resolution.
        samples: :func:`hand_samples` of the particles, :math:`(B, P, A, n, 2)`
            full-resolution pixels.
        weight: the term's weight.
        clip: soft bound ``clip * tanh(mean / clip)`` of each hand's mean.
        stride: the map's reduction of the frames.

    Returns:
        log values :math:`(B, P, A)`, differentiable in ``samples``.

    Example:
        >>> hand_log_likelihood(torch.zeros(1, 1, 12, 16), torch.rand(1, 5, 2, 7, 2) * 10,
        ...                     weight=1.0, clip=2.0).shape
        torch.Size([1, 5, 2])
    """
    check_shape(ratio, (None, 1, None, None), "ratio")
    check_shape(samples, (ratio.shape[0], None, None, None, 2), "samples")
    if not clip > 0:
        raise ConfigError(f"hand clip must be > 0, got {clip}")
    nb, npart, na, ns, _ = samples.shape
    h, w = ratio.shape[-2:]
    grid = pixel_grid(samples.reshape(nb, 1, npart * na * ns, 2), h, w, stride)
    vals = F.grid_sample(ratio.to(grid.dtype), grid, mode="bilinear", padding_mode="zeros",
                         align_corners=True)
    mean = vals.reshape(nb, npart, na, ns).mean(-1)
    return weight * clip * torch.tanh(mean / clip)
