"""The image likelihood of arm poses: edges x texture, with the distortion factor.

``ImageLikelihood`` holds the body, the camera, a frozen configuration and what it
learns of each video: a background model (:mod:`~torchballet.likelihood.background`),
the arms' appearance (:mod:`~torchballet.likelihood.foreground`) and, for the paper's
texture term, reference block histograms. :meth:`ImageLikelihood.initialize` fits
them on the first frame of every video at its known pose; :meth:`ImageLikelihood.update`
keeps them up to date from each frame's estimate and its confidence. Per frame,
:meth:`ImageLikelihood.prepare` computes everything that does not depend on the
particles (Canny edges, line segments weighted by their torso explanation and by the
foreground / background contrast across them, the per-limb log-likelihood-ratio
maps); :meth:`ImageLikelihood.log_likelihood` then scores a whole ``(B, P)`` particle
set at once (seed paper, sections 3.2-3.3): per limb ``log P = edge + texture``,
blended by the distortion factor, summed over the four limbs (the limbs'
measurements multiply).

Texture terms (``ImageLikelihoodConfig.texture_model``): ``"ratio"``, the
foreground-versus-background log-likelihood ratio of the limb's block samples;
``"kl"``, the paper's ``-lambda sum KL`` to the block histograms of the first frame;
and ``"both"`` (the default), their sum (the ratio weighted 0.25, chosen by tracking in
the tuning world), which tracked best with the mixture dynamics on the held-out
picture styles (docs/results/likelihood.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import LimbProjection, project_limbs, torso_lines
from torchballet.errors import NotFittedError, ShapeError, ValueRangeError
from torchballet.likelihood.background import (
    BackgroundModel,
    background_log_density,
    brightness_gain,
    fit_background,
    limb_mask_set,
    noise_std,
    reduce_frames,
    select_videos,
    torso_mask,
    update_background,
)
from torchballet.likelihood.config import TEXTURE_MODELS, ImageLikelihoodConfig
from torchballet.likelihood.distortion import apply_distortion
from torchballet.likelihood.edges import (
    SegmentSet,
    contrast_weights,
    edge_maps,
    segments_from_edges,
)
from torchballet.likelihood.foreground import (
    AppearanceModel,
    fit_foreground,
    foreground_probability,
    gaussian_blur,
    log_ratio_maps,
    ratio_texture_log_likelihood,
    update_foreground,
)
from torchballet.likelihood.springs import explained_by_lines, grouped_log_support
from torchballet.likelihood.texture import (
    block_histograms,
    colour_bin_index,
    colour_features,
    texture_log_likelihood,
)
from torchballet.track.contracts import MeasurementModel

__all__ = [
    "TEXTURE_MODELS",
    "ImageLikelihoodConfig",
    "Observation",
    "LikelihoodTerms",
    "ImageLikelihood",
    "scale_widths",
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
    """

    segments: SegmentSet
    segment_weight: torch.Tensor
    features: torch.Tensor
    edges: torch.Tensor
    log_ratio: torch.Tensor | None = None
    foreground: torch.Tensor | None = None

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.features.shape[0])


class LikelihoodTerms(NamedTuple):
    """The likelihood's parts (log values), for studies of edges alone / texture alone.

    With ``distortion=True`` each term is blended by the distortion factor on its
    own, so ``edge + texture`` then differs from the combined log-likelihood.

    Attributes:
        edge: edge log-likelihood, shape :math:`(B, P)`.
        texture: texture log-likelihood, shape :math:`(B, P)`.
        edge_limbs: per-limb edge term before distortion, shape :math:`(B, P, 4)`.
        texture_limbs: per-limb texture term before distortion, shape :math:`(B, P, 4)`.
        length_ratio: projected / full limb length, shape :math:`(B, P, 4)`.
    """

    edge: torch.Tensor
    texture: torch.Tensor
    edge_limbs: torch.Tensor
    texture_limbs: torch.Tensor
    length_ratio: torch.Tensor


def scale_widths(proj: LimbProjection, scale: torch.Tensor) -> LimbProjection:
    """Widen or narrow projected limbs about their axes.

    The boundary lines and the texture samples lie at ``axis + offset * normal``;
    both offsets are multiplied by the factor, the axes stay.

    Args:
        proj: the :class:`~torchballet.body.projection.LimbProjection` of poses
            ``(B, P)``.
        scale: factors on the limbs' radii broadcastable to :math:`(B, P, 4)`.

    Returns:
        the scaled :class:`~torchballet.body.projection.LimbProjection`.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 60, 80)
        >>> proj = project_limbs(torch.zeros(1, 3, 2, 4), ArmBody(), cam)
        >>> wide = scale_widths(proj, torch.full((1, 1, 4), 2.0))
        >>> bool(torch.allclose(wide.axes, proj.axes)), wide.samples.shape
        (True, torch.Size([1, 3, 4, 6, 9, 2]))
    """
    s = scale.to(proj.boundaries.dtype)
    axes = proj.axes  # (B, P, 4, end, uv)
    centre = axes.unsqueeze(-3)  # (B, P, 4, 1, end, uv)
    boundaries = centre + s[..., None, None, None] * (proj.boundaries - centre)
    start = axes[..., 0, :]
    vec = axes[..., 1, :] - start
    normal = torch.stack([-vec[..., 1], vec[..., 0]], dim=-1)
    normal = normal / torch.sqrt((normal * normal).sum(-1, keepdim=True) + 1e-6)
    n = normal[..., None, None, :]  # (B, P, 4, 1, 1, uv)
    rel = proj.samples - start[..., None, None, :]
    across = (rel * n).sum(-1, keepdim=True) * n
    samples = proj.samples + (s[..., None, None, None] - 1.0) * across
    return LimbProjection(axes=axes, boundaries=boundaries, length_ratio=proj.length_ratio,
                          samples=samples)


class ImageLikelihood(MeasurementModel):
    """Edge (virtual springs) x texture likelihood of arm poses, adapting to each video.

    Args:
        body: the body model.
        camera: the camera of the video.
        config: hyper-parameters.

    Attributes:
        background_: the :class:`~torchballet.likelihood.background.BackgroundModel`
            of the ``B`` videos, set by :meth:`initialize` and kept up to date by
            :meth:`update`.
        appearance_: the per-limb colour models
            (:class:`~torchballet.likelihood.foreground.AppearanceModel`), likewise.
        reference_: reference block histograms of the ``"kl"`` texture term, shape
            :math:`(B, 4, n_blocks, bins^3)`, fixed after :meth:`initialize`.
        radius_scale_: each video's factor on the four limbs' radii, :math:`(B, 4)`
            (ones unless ``fit_widths``).

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 60, 80)
        >>> lik = ImageLikelihood(body, cam)
        >>> frames = torch.rand(1, 3, 60, 80)
        >>> lik.initialize(frames, torch.zeros(1, 2, 4))
        >>> obs = lik.prepare(frames)
        >>> lik.log_likelihood_arms(torch.zeros(1, 16, 2, 4), obs).shape
        torch.Size([1, 16, 2])
        >>> lik.update(frames, torch.zeros(1, 2, 4), torch.ones(1, 2))
    """

    def __init__(
        self, body: ArmBody, camera: Camera, config: ImageLikelihoodConfig | None = None
    ) -> None:
        self.body = body
        self.camera = camera
        self.config = config or ImageLikelihoodConfig()
        self.reference_: torch.Tensor | None = None
        self.background_: BackgroundModel | None = None
        self.appearance_: AppearanceModel | None = None
        self.radius_scale_: torch.Tensor | None = None
        self._feature_cache: tuple[torch.Tensor, int, torch.Tensor] | None = None
        self._torso_cache: torch.Tensor | None = None
        self._since_update = 0

    def with_config(self, config: ImageLikelihoodConfig) -> ImageLikelihood:
        """Another likelihood of the same body and camera sharing this one's learned state."""
        other = ImageLikelihood(self.body, self.camera, config)
        other.reference_ = self.reference_
        other.background_ = self.background_
        other.appearance_ = self.appearance_
        other.radius_scale_ = self.radius_scale_
        return other

    # -- projection ---------------------------------------------------------------
    def project(self, angles: torch.Tensor) -> LimbProjection:
        """Project the limbs with this likelihood's block grid and fitted widths.

        Args:
            angles: radians :math:`(B, P, A=2, J=4)` (or any ``(..., 2, 4)`` when no
                widths are fitted).

        Returns:
            the :class:`~torchballet.body.projection.LimbProjection` (see
            ``project_limbs``), boundary lines and samples widened or narrowed by
            :attr:`radius_scale_`.
        """
        c = self.config
        proj = project_limbs(
            angles, self.body, self.camera,
            blocks_along=c.blocks_along, blocks_across=c.blocks_across,
            samples_along=c.samples_along, samples_across=c.samples_across,
        )
        scale = self.radius_scale_
        if scale is None or bool((scale == 1.0).all()):
            return proj
        if scale.shape[0] not in (1, angles.shape[0]) or angles.dim() != 4:
            raise ShapeError(
                f"the limb widths were fitted on B={scale.shape[0]} videos; angles must be "
                f"(B, P, 2, 4) with that B, got {tuple(angles.shape)}"
            )
        return scale_widths(proj, scale[:, None].to(angles.dtype))

    def _radius_px(self) -> float:
        return float(self.body.upper_arm_radius * self.camera.scale)

    # -- learning from the video ------------------------------------------------------
    def fit_appearance(self, frame: torch.Tensor, angles: torch.Tensor) -> ImageLikelihood:
        """Learn from one frame at a known pose (:meth:`initialize` for one video).

        Args:
            frame: RGB in ``[0, 1]`` with shape :math:`(3, H, W)` (the first frame).
            angles: the pose in that frame, radians, shape :math:`(A=2, J=4)`.

        Returns:
            ``self``; its models then serve any batch of frames of this video.
        """
        check_shape(frame, (3, None, None), "frame")
        check_shape(angles, (2, 4), "angles")
        self.initialize(frame[None], angles[None])
        return self

    def initialize(self, first_observation: torch.Tensor, pose: torch.Tensor) -> None:
        """Learn each video's background, arm colours and reference blocks.

        Args:
            first_observation: the first frame of each video, RGB in ``[0, 1]``,
                :math:`(B, 3, H, W)`.
            pose: the pose in that frame, radians :math:`(B, A=2, J=4)`.
        """
        c = self.config
        check_shape(first_observation, (None, 3, None, None), "first_observation")
        check_shape(pose, (first_observation.shape[0], 2, 4), "pose")
        check_finite(pose, "pose")
        features = self._features(first_observation)
        pose = pose.detach().to(torch.float32)
        self.radius_scale_ = None
        self._since_update = 0
        if c.fit_widths:
            self.radius_scale_ = self._fit_widths(first_observation, pose)
        proj = self.project(pose[:, None])
        hist = block_histograms(features, proj.samples, c.bins)  # (B, 1, 4, nb, n)
        self.reference_ = hist[:, 0].detach()
        reduced = reduce_frames(first_observation.to(torch.float32), c.model_stride)
        model_features = colour_features(reduced)
        h, w = model_features.shape[-2:]
        seen, inside = self._masks(pose, h, w, self.radius_scale_)
        trusted = None
        if c.bg_exclude_torso:  # the torso box's fill would come from legs and neck
            trusted = 1.0 - self._torso(h, w).expand_as(seen)
        self.background_ = fit_background(
            model_features, seen, noise_std(reduced), bins=c.colour_bins,
            std_floor=c.bg_std_floor, window=c.bg_window, inpaint_weight=c.bg_inpaint_weight,
            trusted_fill=trusted,
        )
        self.appearance_ = fit_foreground(model_features, inside, bins=c.colour_bins)

    def update(
        self, observation: torch.Tensor, estimate: torch.Tensor, confidence: torch.Tensor
    ) -> None:
        """Keep the background and the arms' colours up to date after a frame.

        The background learns the pixels away from the estimate's silhouette at
        ``bg_rate`` times the video's confidence (the lower of its two arms'); each
        limb's colour model learns its pixels at ``fg_rate`` times its arm's
        confidence when that is at least ``fg_min_confidence``; only every
        ``update_every``-th call learns (counted from :meth:`initialize`). The ``"kl"`` reference
        blocks stay those of the first frame (the paper's fixed appearance) unless
        ``kl_update``.

        Args:
            observation: the frame just tracked, RGB in ``[0, 1]``, :math:`(B, 3, H, W)`.
            estimate: its pose estimate, radians :math:`(B, A=2, J=4)`.
            confidence: trust in the estimate per arm in ``[0, 1]``, :math:`(B, A=2)`.

        Raises:
            NotFittedError: before :meth:`initialize`.
        """
        c = self.config
        if self.background_ is None or self.appearance_ is None:
            raise NotFittedError("ImageLikelihood.initialize must be called before update")
        if not (c.needs_background or (c.kl_update and c.uses_kl)):
            return  # nothing this configuration reads changes
        check_shape(observation, (None, 3, None, None), "observation")
        nb = observation.shape[0]
        check_shape(estimate, (nb, 2, 4), "estimate")
        check_shape(confidence, (nb, 2), "confidence")
        check_finite(estimate, "estimate")
        check_finite(confidence, "confidence")
        self._since_update += 1
        if self._since_update < c.update_every:
            return
        self._since_update = 0
        if observation.shape[0] == 0 or min(observation.shape[-2:]) < 3:
            raise ShapeError(f"observation must be a non-empty (B, 3, H, W) batch, got "
                             f"{tuple(observation.shape)}")
        check_finite(observation, "observation", frame_dim=0)
        features = self._model_features(observation)
        h, w = features.shape[-2:]
        bg = select_videos(self.background_, nb)
        if tuple(bg.mean.shape[-2:]) != (h, w):
            raise ShapeError(
                f"frames are {observation.shape[-2]}x{observation.shape[-1]} but the "
                f"likelihood was initialised on frames of another size"
            )
        fg = self.appearance_
        if fg.batch_size == 1 and nb > 1:
            fg = AppearanceModel(fg.histogram.expand(nb, -1, -1))
        scale = self.radius_scale_
        if scale is not None and scale.shape[0] != nb:
            scale = scale.expand(nb, -1)
        away, inside = self._masks(estimate, h, w, scale)
        conf = confidence.detach().to(torch.float32)
        self.background_ = update_background(
            bg, features, away, conf.amin(1), rate=c.bg_rate, std_floor=c.bg_std_floor,
        )
        self.appearance_ = update_foreground(
            fg, features, inside, conf, rate=c.fg_rate, min_confidence=c.fg_min_confidence,
        )
        if c.kl_update and c.uses_kl and self.reference_ is not None:
            ref = self.reference_.expand(nb, *self.reference_.shape[1:])
            proj = self.project(estimate.detach().to(torch.float32)[:, None])
            full = colour_features(observation.to(torch.float32))
            blocks = block_histograms(full, proj.samples, c.bins)[:, 0]  # (B, 4, nb, n)
            arm = conf.repeat_interleave(2, dim=1)  # (B, 4)
            share = (c.fg_rate * arm * (arm >= c.fg_min_confidence)).reshape(nb, 4, 1, 1)
            self.reference_ = (1.0 - share) * ref + share * blocks

    def _torso(self, height: int, width: int) -> torch.Tensor:
        """The torso box grown by the background margin, :math:`(1, 1, H, W)` float."""
        if self._torso_cache is None or self._torso_cache.shape[-2:] != (height, width):
            margin = self.config.bg_margin * self._radius_px()
            self._torso_cache = torso_mask(self.body, self.camera, height, width, grow=margin,
                                           stride=self.config.model_stride).to(torch.float32)
        return self._torso_cache

    def _masks(
        self, pose: torch.Tensor, height: int, width: int, scale: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Background pixels :math:`(B, 1, H, W)` and limb interiors :math:`(B, 6, H, W)`.

        The background is what lies farther than ``bg_margin`` from the arms (and, with
        ``bg_exclude_torso``, from the torso box); the interiors are shrunk by
        ``fg_inset``.
        """
        c = self.config
        margin = c.bg_margin * self._radius_px()
        grown, inside = limb_mask_set(
            pose, self.body, self.camera, height, width, grows=(margin, -c.fg_inset),
            radius_scale=scale, stride=c.model_stride,
        )
        near = grown.any(1, keepdim=True)
        if c.bg_exclude_torso:
            near = near | self._torso(height, width).bool()
        return (~near).to(torch.float32), inside

    def _check_frames(self, frames: torch.Tensor) -> None:
        """Frames in ``[0, 1]`` and a camera whose centre lies inside them."""
        if frames.is_floating_point() and frames.numel():
            lo, hi = float(frames.amin()), float(frames.amax())
            if lo < -1e-6 or hi > 1.0 + 1e-6:
                raise ValueRangeError(
                    f"frames must be RGB in [0, 1] (or uint8 0-255), got values in "
                    f"[{lo:.3g}, {hi:.3g}]"
                )
        h, w = int(frames.shape[-2]), int(frames.shape[-1])
        cx, cy = self.camera.center
        if not (0 <= cx <= w and 0 <= cy <= h):
            raise ValueRangeError(
                f"the camera's centre ({cx:.1f}, {cy:.1f}) px lies outside the {w}x{h} "
                f"frames: a camera made for another image size?"
            )

    def _model_features(self, frames: torch.Tensor) -> torch.Tensor:
        """Colour features at the models' resolution (frames already checked).

        The tracker prepares a frame and then updates on the same tensor: the last
        result is kept for that very tensor object (held, so its memory cannot be
        reused by another) while it is not modified in place.
        """
        cache = self._feature_cache
        if cache is not None and cache[0] is frames and cache[1] == frames._version:
            return cache[2]
        small = colour_features(reduce_frames(frames.to(torch.float32), self.config.model_stride))
        self._feature_cache = (frames, frames._version, small)
        return small

    def _features(self, frames: torch.Tensor) -> torch.Tensor:
        if frames.shape[0] == 0 or frames.shape[-1] < 3 or frames.shape[-2] < 3:
            raise ShapeError(
                f"frames must be a non-empty (B, 3, H, W) batch with H, W >= 3, "
                f"got {tuple(frames.shape)}"
            )
        check_finite(frames, "frames", frame_dim=0)
        return colour_features(frames.to(torch.float32))

    # -- per frame ------------------------------------------------------------------
    def _models_for(self, features: torch.Tensor) -> tuple[BackgroundModel, AppearanceModel]:
        if self.background_ is None or self.appearance_ is None:
            raise NotFittedError(
                "ImageLikelihood.initialize(first_frames, poses) (or fit_appearance) must "
                "be called before prepare: the background and arm colour models are learned "
                "from the first frame"
            )
        nb = features.shape[0]
        bg = select_videos(self.background_, nb)
        if tuple(bg.mean.shape[-2:]) != tuple(features.shape[-2:]):
            s = self.config.model_stride
            raise ShapeError(
                f"frames are about {features.shape[-2] * s}x{features.shape[-1] * s} but the "
                f"likelihood was initialised on {bg.mean.shape[-2] * s}x"
                f"{bg.mean.shape[-1] * s} frames"
            )
        fg = self.appearance_
        if fg.batch_size != nb:
            if fg.batch_size != 1:
                raise ShapeError(
                    f"the appearance was learned on B={fg.batch_size} videos but the frames "
                    f"have B={nb}"
                )
            fg = AppearanceModel(fg.histogram.expand(nb, -1, -1))
        return bg, fg

    def background_log_density(self, frames: torch.Tensor) -> torch.Tensor:
        """``log p_bg`` of every pixel of frames :math:`(B, 3, H, W)` (a diagnostic).

        Returns:
            log densities at the models' resolution, :math:`(B, 1, H / s, W / s)` with
            ``s = model_stride``.
        """
        self._features(frames)
        features = self._model_features(frames)
        bg, _ = self._models_for(features)
        return self._log_background(bg, features)

    def _log_background(
        self, bg: BackgroundModel, features: torch.Tensor, index: torch.Tensor | None = None
    ) -> torch.Tensor:
        c = self.config
        gain = brightness_gain(bg, features) if c.gain_compensation else None
        return background_log_density(
            bg, features, global_weight=c.bg_global_weight, uniform=c.bg_uniform, gain=gain,
            index=index,
        )

    def foreground_probability(self, frames: torch.Tensor) -> torch.Tensor:
        """Probability that each pixel shows an arm (a diagnostic).

        Args:
            frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.

        Returns:
            probabilities at the models' resolution, :math:`(B, 1, H / s, W / s)` with
            ``s = model_stride``.
        """
        check_shape(frames, (None, 3, None, None), "frames")
        self._features(frames)
        features = self._model_features(frames)
        bg, fg = self._models_for(features)
        log_bg = self._log_background(bg, features)
        return foreground_probability(fg, features, log_bg, uniform=self.config.fg_uniform)

    def prepare(self, frames: torch.Tensor) -> Observation:
        """Compute the particle-independent structures of a batch of frames.

        Args:
            frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)` (frame ``t`` of
                each of ``B`` videos).

        Returns:
            the :class:`Observation`.

        Raises:
            NotFittedError: before :meth:`initialize` when the configuration uses the
                background model (the ``"ratio"`` texture or ``edge_contrast``).
        """
        c = self.config
        check_shape(frames, (None, 3, None, None), "frames")
        features = self._features(frames)  # shape and finiteness first
        self._check_frames(frames)
        edges, segments, weight = self._segments(frames)
        log_ratio = prob = None
        if c.needs_background:
            small = self._model_features(frames)
            bg, fg = self._models_for(small)
            index = colour_bin_index(small, c.colour_bins)
            log_bg = self._log_background(bg, small, index)
            if c.uses_ratio:
                log_ratio = log_ratio_maps(fg, small, log_bg, uniform=c.fg_uniform,
                                           index=index)
                if c.ratio_blur > 0:
                    log_ratio = gaussian_blur(
                        log_ratio, c.ratio_blur * self._radius_px() / c.model_stride
                    )
            if c.edge_contrast:
                prob = foreground_probability(fg, small, log_bg, uniform=c.fg_uniform,
                                              index=index)
                contrast = contrast_weights(
                    segments, prob, offset=c.edge_contrast_offset * self._radius_px(),
                    stride=c.model_stride,
                )
                floor = c.edge_contrast_floor
                weight = weight * (floor + (1.0 - floor) * contrast)
        return Observation(
            segments=segments, segment_weight=weight, features=features, edges=edges,
            log_ratio=log_ratio, foreground=prob,
        )

    def _segments(self, frames: torch.Tensor) -> tuple[torch.Tensor, SegmentSet, torch.Tensor]:
        """Edge map, line segments and their weights before the contrast (checked frames)."""
        c = self.config
        # The caller checked the frames; the edge functions' own checks are skipped.
        edges = edge_maps(frames, c.canny_low, c.canny_high, c.canny_sigma, c.edge_detector)
        segments = segments_from_edges(edges, c.min_segment_length, c.max_segments, 1.5)
        weight = segments.mask.to(torch.float32)
        if c.explain_torso:
            torso = torso_lines(self.body, self.camera).to(segments.segments.device)
            explained = explained_by_lines(
                segments.segments, torso, sigma=c.spring_sigma,
                orientation_power=c.orientation_power,
            )
            weight = weight * (1.0 - explained)
        return edges, segments, weight

    def _fit_widths(self, frames: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """Radius factors :math:`(B, 4)` whose model lines best fit the frames' edges.

        Every candidate of ``width_scales`` is scored as one "particle" at the known
        pose; the upper arms share a factor, the forearms another (summed over both
        arms: one end-on or hidden arm does not decide), plus a log-normal prior.
        """
        c = self.config
        _, segments, weight = self._segments(frames)
        nb = pose.shape[0]
        scales = torch.tensor(c.width_scales, dtype=torch.float32)
        ns = scales.shape[0]
        angles = pose[:, None].expand(nb, ns, 2, 4)
        # the edge term reads only the boundary lines: the coarsest sample grid will do
        proj = project_limbs(angles, self.body, self.camera, blocks_along=1, blocks_across=1,
                             samples_along=1, samples_across=1)
        proj = scale_widths(proj, scales.reshape(1, ns, 1).expand(nb, ns, 4))
        edge = self._edge_limbs(proj, segments.segments, weight)  # (B, ns, 4)
        prior = -0.5 * (scales.log() / c.width_prior).square()  # (ns,)
        upper = edge[..., 0] + edge[..., 2] + 2.0 * prior
        fore = edge[..., 1] + edge[..., 3] + 2.0 * prior
        best_u = scales[upper.argmax(1)]
        best_f = scales[fore.argmax(1)]
        return torch.stack([best_u, best_f, best_u, best_f], dim=1)

    def _edge_limbs(
        self, proj: LimbProjection, segments: torch.Tensor, weight: torch.Tensor
    ) -> torch.Tensor:
        """Edge log-likelihood per limb :math:`(B, P, 4)` of projected limbs."""
        c = self.config
        nb, npart = proj.boundaries.shape[:2]
        # The four limbs as groups: line frames and pruning masks in one pass, the pair
        # arithmetic per limb, each on the few segments near its own particle cloud.
        lines = proj.boundaries.transpose(1, 2).reshape(nb, 4, 2 * npart, 2, 2)
        logs = grouped_log_support(
            lines, segments, weight,
            sigma=c.spring_sigma, orientation_power=c.orientation_power,
            eps=c.edge_eps, prune_sigmas=c.prune_sigmas,
        )  # (B, 4, 2P)
        edge = logs.reshape(nb, 4, npart, 2).sum(-1).transpose(1, 2)
        if c.edge_weight != 1.0:
            edge = c.edge_weight * edge
        return edge

    # -- per particle -------------------------------------------------------------------
    def _check(self, angles: torch.Tensor, observation: Observation) -> None:
        if not isinstance(observation, Observation):
            raise ShapeError(
                "observation must come from ImageLikelihood.prepare, got "
                f"{type(observation).__name__}"
            )
        if self.config.uses_kl:
            if self.reference_ is None:
                raise NotFittedError(
                    "ImageLikelihood.initialize (or fit_appearance) must be called before "
                    "scoring"
                )
            n_ref = self.reference_.shape[0]
            if n_ref not in (1, observation.batch_size):
                raise ShapeError(
                    f"the reference appearance is for B={n_ref} videos but the observation "
                    f"has B={observation.batch_size} frames"
                )
        if self.config.uses_ratio and observation.log_ratio is None:
            raise ShapeError(
                "the observation has no log-ratio maps: prepare it with a likelihood whose "
                "texture_model is 'ratio' or 'both'"
            )
        check_shape(angles, (None, None, 2, 4), "angles")
        if angles.shape[0] != observation.batch_size:
            raise ShapeError(
                f"angles are for B={angles.shape[0]} videos but the observation has "
                f"B={observation.batch_size} frames"
            )
        if angles.shape[1] == 0:
            raise ShapeError(f"angles must have at least one particle, got {tuple(angles.shape)}")
        check_finite(angles, "angles")

    def terms(
        self, angles: torch.Tensor, observation: Observation, distortion: bool = False
    ) -> LikelihoodTerms:
        """Edge and texture log-likelihoods separately.

        Args:
            angles: particles, radians, shape :math:`(B, P, A=2, J=4)`.
            observation: from :meth:`prepare` on the ``B`` frames.
            distortion: blend each term by the distortion factor.

        Returns:
            the :class:`LikelihoodTerms`.
        """
        self._check(angles, observation)
        edge, texture, ratio = self._limb_terms(angles, observation)
        if distortion:
            edge_total = apply_distortion(edge, ratio).sum(-1)
            texture_total = apply_distortion(texture, ratio).sum(-1)
        else:
            edge_total, texture_total = edge.sum(-1), texture.sum(-1)
        return LikelihoodTerms(edge_total, texture_total, edge, texture, ratio)

    def log_likelihood(
        self, angles: torch.Tensor, observation: Observation, distortion: bool | None = None
    ) -> torch.Tensor:
        """Log-likelihood of every particle of every video.

        Args:
            angles: particles, radians, shape :math:`(B, P, A=2, J=4)`.
            observation: from :meth:`prepare` on the ``B`` frames.
            distortion: apply the distortion factor (section 3.3); ``None`` follows
                ``config.distortion``.

        Returns:
            log-likelihoods with shape :math:`(B, P)`, differentiable w.r.t. ``angles``.
        """
        return self.log_likelihood_arms(angles, observation, distortion).sum(-1)

    def log_likelihood_arms(
        self, angles: torch.Tensor, observation: Observation, distortion: bool | None = None
    ) -> torch.Tensor:
        """Per-arm log-likelihood: each arm's two limbs (upper arm, forearm) summed.

        Args:
            angles: particles, radians, shape :math:`(B, P, A=2, J=4)`.
            observation: from :meth:`prepare` on the ``B`` frames.
            distortion: as in :meth:`log_likelihood`.

        Returns:
            log values :math:`(B, P, A)`, differentiable w.r.t. ``angles``.
        """
        self._check(angles, observation)
        edge, texture, ratio = self._limb_terms(angles, observation)
        per_limb = edge + texture  # (B, P, 4): R upper, R fore, L upper, L fore
        if self.config.distortion if distortion is None else distortion:
            per_limb = apply_distortion(per_limb, ratio)
        return per_limb.reshape(*per_limb.shape[:-1], 2, 2).sum(-1)

    def keypoints(self, angles: torch.Tensor) -> torch.Tensor:
        """Shoulder, elbow, wrist pixels :math:`(B, T, A, 3, 2)` of poses :math:`(B, T, A, J)`."""
        return keypoints_2d(angles, self.body, self.camera)

    def confidence(self, particles: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Posterior certainty per arm from the image spread of elbow and wrist, :math:`(B, A)`.

        ``s`` is the weighted root-mean-square distance of the particles' elbow and wrist
        pixels from their weighted mean, divided by the arm's length in pixels;
        the confidence is ``exp(-(s / 0.1)^2)``.

        Args:
            particles: :math:`(B, P, A, J)`.
            weights: normalised per-arm weights :math:`(B, P, A)`.
        """
        kp = keypoints_2d(particles, self.body, self.camera)[..., 1:, :]  # (B, P, A, 2, 2)
        mean = torch.einsum("bpa,bpakc->bakc", weights, kp)
        d2 = ((kp - mean.unsqueeze(1)) ** 2).sum(-1).mean(-1)  # (B, P, A)
        spread = (weights * d2).sum(1).clamp_min(0).sqrt()
        arm_px = self.body.arm_length * self.camera.scale
        return torch.exp(-((spread / (0.1 * arm_px)) ** 2))

    def _limb_terms(
        self, angles: torch.Tensor, obs: Observation
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        nb, npart = angles.shape[:2]
        step = max(1, self.config.chunk_size // nb)
        if npart <= step:
            return self._limb_terms_chunk(angles, obs)
        parts = [self._limb_terms_chunk(a, obs) for a in angles.split(step, dim=1)]
        edge, texture, ratio = zip(*parts)
        return torch.cat(edge, 1), torch.cat(texture, 1), torch.cat(ratio, 1)

    def _limb_terms_chunk(
        self, angles: torch.Tensor, obs: Observation
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        c = self.config
        proj = self.project(angles)
        edge = self._edge_limbs(proj, obs.segments.segments, obs.segment_weight)
        texture = torch.zeros_like(edge)
        if c.uses_ratio:
            assert obs.log_ratio is not None
            texture = texture + ratio_texture_log_likelihood(
                obs.log_ratio, proj.samples, weight=c.ratio_weight, clip=c.ratio_clip,
                stride=c.model_stride,
            )
        if c.uses_kl:
            assert self.reference_ is not None
            texture = texture + texture_log_likelihood(
                obs.features, proj.samples, self.reference_,
                bins=c.bins, weight=c.texture_weight, eps=c.kl_eps,
            )
        return edge, texture, proj.length_ratio
