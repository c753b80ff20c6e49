"""Per-frame preparation of the image likelihood: everything that does not see particles.

:meth:`~torchballet.likelihood.image.ImageLikelihood.prepare` turns a batch of frames
into an :class:`Observation` once per frame: the colour features, the Canny edge map,
the line segments weighted by how little the torso outline explains them
(:func:`edge_structure`) and, when the configuration reads the video's colour models,
the per-limb foreground / background log-likelihood-ratio maps and the contrast
weights of the segments (:func:`appearance_maps`). The particles are then scored
against it by :mod:`~torchballet.likelihood.scoring`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from torchballet._checks import check_finite
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import torso_lines
from torchballet.errors import NotFittedError, ShapeError, ValueRangeError
from torchballet.likelihood.background import (
    BackgroundModel,
    background_log_density,
    brightness_gain,
    select_videos,
)
from torchballet.likelihood.config import ImageLikelihoodConfig
from torchballet.likelihood.edges import (
    SegmentSet,
    contrast_weights,
    edge_maps_uint8,
    segments_from_maps,
)
from torchballet.likelihood.foreground import (
    AppearanceModel,
    foreground_probability,
    gaussian_blur,
    log_ratio_maps,
)
from torchballet.likelihood.hands import HandModel, hand_ratio_map
from torchballet.likelihood.springs import explained_by_lines
from torchballet.likelihood.texture import colour_bin_index, colour_features

__all__ = [
    "Observation",
    "limb_radius_px",
    "frame_features",
    "check_frames",
    "edge_structure",
    "models_for",
    "log_background",
    "appearance_maps",
]


@dataclass(frozen=True)
class Observation:
    """Per-frame image structures, independent of the particles.

    Attributes:
        segments: the line segments, :class:`SegmentSet` with ``(B, S, 4)`` / ``(B, S)``.
        segment_weight: per-segment weight in ``[0, 1]`` (0 for padding, low for
            segments explained by the torso outline), shape :math:`(B, S)`.
        features: colour features ``(r, g, intensity)``, shape :math:`(B, 3, H, W)`.
        edges: the Canny edge map, shape :math:`(B, 1, H, W)`.
        log_ratio: per-limb foreground / background log-likelihood ratio of every
            pixel at the models' resolution, shape :math:`(B, 4, H / s, W / s)` with
            ``s = model_stride`` (``None`` for the ``"kl"`` texture term).
        foreground: probability that a pixel shows an arm, shape
            :math:`(B, 1, H / s, W / s)` (``None`` unless ``edge_contrast``; see
            :meth:`ImageLikelihood.foreground_probability`).
        hand_ratio: the hands' colour against the background, log ratio of every
            pixel at the models' resolution, :math:`(B, 1, H / s, W / s)` (``None``
            without the hand term; :mod:`~torchballet.likelihood.hands`).
    """

    segments: SegmentSet
    segment_weight: torch.Tensor
    features: torch.Tensor
    edges: torch.Tensor
    log_ratio: torch.Tensor | None = None
    foreground: torch.Tensor | None = None
    hand_ratio: torch.Tensor | None = None

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.features.shape[0])

    def videos(self, start: int, stop: int) -> Observation:
        """The observation of videos ``start .. stop - 1`` (views, no copies)."""
        sl = slice(start, stop)
        return Observation(
            segments=SegmentSet(self.segments.segments[sl], self.segments.mask[sl]),
            segment_weight=self.segment_weight[sl], features=self.features[sl],
            edges=self.edges[sl],
            log_ratio=None if self.log_ratio is None else self.log_ratio[sl],
            foreground=None if self.foreground is None else self.foreground[sl],
            hand_ratio=None if self.hand_ratio is None else self.hand_ratio[sl],
        )


def limb_radius_px(body: ArmBody, camera: Camera) -> float:
    """The upper arm's radius in pixels: the length unit of the image margins."""
    return float(body.upper_arm_radius * camera.scale)


def frame_features(frames: torch.Tensor) -> torch.Tensor:
    """Full-resolution colour features :math:`(B, 3, H, W)` of checked-size frames.

    Raises:
        ShapeError: an empty batch or frames smaller than 3x3.
        ValueRangeError: NaN or infinite pixels (the frame is named).
    """
    _check_size(frames)
    check_finite(frames, "frames", frame_dim=0)
    return colour_features(frames.to(torch.float32))


def _check_size(frames: torch.Tensor) -> None:
    if frames.shape[0] == 0 or frames.shape[-1] < 3 or frames.shape[-2] < 3:
        raise ShapeError(
            f"frames must be a non-empty (B, 3, H, W) batch with H, W >= 3, "
            f"got {tuple(frames.shape)}"
        )


def check_frames(frames: torch.Tensor, camera: Camera) -> None:
    """Frames of a usable size, finite, in ``[0, 1]``, with the camera's centre inside.

    One pass over the pixels (their minimum and maximum: NaN and infinities show in
    them); the full finiteness check runs only to name the bad frame.

    Raises:
        ShapeError: an empty batch or frames smaller than 3x3.
        ValueRangeError: NaN or infinite pixels (the frame is named), pixel values
            outside ``[0, 1]`` or the camera's centre outside the frames.
    """
    _check_size(frames)
    if frames.is_floating_point() and frames.numel():
        lo_t, hi_t = torch.aminmax(frames.detach())
        lo, hi = float(lo_t), float(hi_t)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            check_finite(frames, "frames", frame_dim=0)
        if lo < -1e-6 or hi > 1.0 + 1e-6:
            raise ValueRangeError(
                f"frames must be RGB in [0, 1] (or uint8 0-255), got values in "
                f"[{lo:.3g}, {hi:.3g}]"
            )
    h, w = int(frames.shape[-2]), int(frames.shape[-1])
    cx, cy = camera.center
    if not (0 <= cx <= w and 0 <= cy <= h):
        raise ValueRangeError(
            f"the camera's centre ({cx:.1f}, {cy:.1f}) px lies outside the {w}x{h} "
            f"frames: a camera made for another image size?"
        )


@functools.lru_cache(maxsize=8)
def _torso_lines(body: ArmBody, camera: Camera) -> torch.Tensor:
    """The torso outline of a body and camera, made once (it never moves)."""
    return torso_lines(body, camera)


def edge_structure(
    frames: torch.Tensor, body: ArmBody, camera: Camera, config: ImageLikelihoodConfig
) -> tuple[torch.Tensor, SegmentSet, torch.Tensor]:
    """Edge map, line segments and their weights before the contrast (checked frames).

    Args:
        frames: RGB in ``[0, 1]``, :math:`(B, 3, H, W)`, already checked.
        body: the body model (its torso outline explains segments).
        camera: the camera of the video.
        config: the likelihood's configuration.

    Returns:
        the edge map :math:`(B, 1, H, W)`, the :class:`SegmentSet` and the
        per-segment weights :math:`(B, S)`.
    """
    c = config
    # The caller checked the frames; the edge functions' own checks are skipped.
    maps = edge_maps_uint8(frames, c.canny_low, c.canny_high, c.canny_sigma, c.edge_detector)
    # (a copy: the line detector consumes its input)
    edges = torch.from_numpy(maps).unsqueeze(1).to(frames.device, torch.float32).div_(255.0)
    segments = segments_from_maps(maps, c.min_segment_length, c.max_segments, 1.5,
                                  device=frames.device)
    weight = segments.mask.to(torch.float32)
    if c.explain_torso:
        torso = _torso_lines(body, camera).to(segments.segments.device)
        explained = explained_by_lines(
            segments.segments, torso, sigma=c.spring_sigma,
            orientation_power=c.orientation_power,
        )
        weight = weight * (1.0 - explained)
    return edges, segments, weight


def models_for(
    background: BackgroundModel | None,
    appearance: AppearanceModel | None,
    features: torch.Tensor,
    stride: int,
) -> tuple[BackgroundModel, AppearanceModel]:
    """The colour models of ``B`` videos for features :math:`(B, 3, H / s, W / s)`.

    A model learned on one video serves a batch of ``B``.

    Raises:
        NotFittedError: before the models are learned.
        ShapeError: frames of another size, or another number of videos.
    """
    if background is None or appearance is None:
        raise NotFittedError(
            "ImageLikelihood.initialize(first_frames, poses) (or fit_appearance) must "
            "be called before prepare: the background and arm colour models are learned "
            "from the first frame"
        )
    nb = features.shape[0]
    bg = select_videos(background, nb)
    if tuple(bg.mean.shape[-2:]) != tuple(features.shape[-2:]):
        s = stride
        raise ShapeError(
            f"frames are about {features.shape[-2] * s}x{features.shape[-1] * s} but the "
            f"likelihood was initialised on {bg.mean.shape[-2] * s}x"
            f"{bg.mean.shape[-1] * s} frames"
        )
    fg = appearance
    if fg.batch_size != nb:
        if fg.batch_size != 1:
            raise ShapeError(
                f"the appearance was learned on B={fg.batch_size} videos but the frames "
                f"have B={nb}"
            )
        fg = AppearanceModel(fg.histogram.expand(nb, -1, -1))
    return bg, fg


def log_background(
    bg: BackgroundModel,
    features: torch.Tensor,
    config: ImageLikelihoodConfig,
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log p_bg`` :math:`(B, 1, H / s, W / s)` of model-resolution features."""
    c = config
    gain = brightness_gain(bg, features) if c.gain_compensation else None
    return background_log_density(
        bg, features, global_weight=c.bg_global_weight, uniform=c.bg_uniform, gain=gain,
        index=index,
    )


def appearance_maps(
    small: torch.Tensor,
    bg: BackgroundModel,
    fg: AppearanceModel,
    segments: SegmentSet,
    weight: torch.Tensor,
    radius_px: float,
    config: ImageLikelihoodConfig,
    index: torch.Tensor | None = None,
    hands: HandModel | None = None,
) -> tuple[torch.Tensor | None, torch.Tensor | None, torch.Tensor, torch.Tensor | None]:
    """What the video's colour models tell about one frame.

    Args:
        small: colour features at the models' resolution, :math:`(B, 3, H / s, W / s)`.
        bg: the background models of the ``B`` videos.
        fg: the arms' colour models of the ``B`` videos.
        segments: the frame's line segments.
        weight: their weights before the contrast, :math:`(B, S)`.
        radius_px: the upper arm's radius in pixels (:func:`limb_radius_px`).
        config: the likelihood's configuration.
        index: the colour bins of ``small`` (``colour_bin_index``) if already computed.
        hands: the hands' colour model (``None``: no hand map).

    Returns:
        the per-limb log-ratio maps :math:`(B, 4, H / s, W / s)` (``None`` without the
        ``"ratio"`` texture term), the foreground probability :math:`(B, 1, H / s, W / s)`
        (``None`` without ``edge_contrast``) and the segment weights :math:`(B, S)`
        with the contrast applied, and the hands' log-ratio map :math:`(B, 1, H / s, W / s)`
        (``None`` without ``hands``).
    """
    c = config
    log_ratio = prob = hand = None
    if index is None:
        index = colour_bin_index(small, c.colour_bins)
    log_bg = log_background(bg, small, c, index)
    if c.uses_ratio:
        log_ratio = log_ratio_maps(fg, small, log_bg, uniform=c.fg_uniform, index=index)
        if c.ratio_blur > 0:
            log_ratio = gaussian_blur(log_ratio, c.ratio_blur * radius_px / c.model_stride)
    if c.edge_contrast:
        prob = foreground_probability(fg, small, log_bg, uniform=c.fg_uniform, index=index)
        contrast = contrast_weights(
            segments, prob, offset=c.edge_contrast_offset * radius_px,
            stride=c.model_stride,
        )
        floor = c.edge_contrast_floor
        weight = weight * (floor + (1.0 - floor) * contrast)
    if hands is not None:
        hand = hand_ratio_map(hands, small, log_bg, uniform=c.fg_uniform, index=index)
    return log_ratio, prob, weight, hand
