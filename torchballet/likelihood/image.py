"""The image likelihood of arm poses: edges x texture, with the distortion factor.

``ImageLikelihood`` holds the body, the camera, a frozen configuration and what it
learns of each video: a background model (:mod:`~torchballet.likelihood.background`),
the arms' appearance (:mod:`~torchballet.likelihood.foreground`) and, for the paper's
texture term, reference block histograms. :meth:`ImageLikelihood.initialize` fits
them on the first frame of every video at its known pose; :meth:`ImageLikelihood.update`
keeps them up to date from each frame's estimate and its confidence (both in
:mod:`~torchballet.likelihood.appearance`). Per frame,
:meth:`ImageLikelihood.prepare` computes everything that does not depend on the
particles (:mod:`~torchballet.likelihood.observation`: Canny edges, line segments
weighted by their torso explanation and by the foreground / background contrast
across them, the per-limb log-likelihood-ratio maps);
:meth:`ImageLikelihood.log_likelihood` then scores a whole ``(B, P)`` particle set at
once (:mod:`~torchballet.likelihood.scoring`; seed paper, sections 3.2-3.3): per limb
``log P = edge + texture``, blended by the distortion factor, summed over the four
limbs (the limbs' measurements multiply).

A batch of ``B`` videos goes through every step at once, and each video's numbers are
bitwise those it gets alone (what it learns, its observation, its particles' scores).

Texture terms (``ImageLikelihoodConfig.texture_model``): ``"ratio"``, the
foreground-versus-background log-likelihood ratio of the limb's block samples;
``"kl"``, the paper's ``-lambda sum KL`` to the block histograms of the first frame;
and ``"both"`` (the default), their sum (the ratio weighted 0.25, chosen by tracking in
the tuning world), which tracked best with the mixture dynamics on the held-out
picture styles (docs/results/likelihood.md).
"""

from __future__ import annotations

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import LimbProjection
from torchballet.errors import NotFittedError, ShapeError
from torchballet.likelihood.appearance import (
    TorsoBox,
    first_frame_models,
    fit_widths,
    update_models,
)
from torchballet.likelihood.background import BackgroundModel, reduce_frames
from torchballet.likelihood.config import TEXTURE_MODELS, ImageLikelihoodConfig
from torchballet.likelihood.distortion import apply_distortion
from torchballet.likelihood.foreground import AppearanceModel, foreground_probability
from torchballet.likelihood.hands import HandModel, hand_log_likelihood, hand_samples
from torchballet.likelihood.observation import (
    Observation,
    appearance_maps,
    check_frames,
    edge_structure,
    frame_features,
    limb_radius_px,
    log_background,
    models_for,
)
from torchballet.likelihood.scoring import (
    LikelihoodTerms,
    check_particles,
    limb_terms,
    pose_confidence,
    project_poses,
    scale_widths,
)
from torchballet.likelihood.texture import colour_bin_index, colour_features
from torchballet.track.contracts import MeasurementModel

__all__ = [
    "TEXTURE_MODELS",
    "ImageLikelihoodConfig",
    "Observation",
    "LikelihoodTerms",
    "ImageLikelihood",
    "scale_widths",
]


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
        hands_: the hands' colour model
            (:class:`~torchballet.likelihood.hands.HandModel`, ``None`` unless
            ``hand_weight > 0``), learned by :meth:`initialize`, followed by
            :meth:`update` when ``hand_rate > 0``.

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
        self.hands_: HandModel | None = None
        self._feature_cache: tuple[torch.Tensor, int, torch.Tensor] | None = None
        # the frames ``prepare`` last checked (held, with their version counter): the
        # ``update`` on the same tensor does not check them again
        self._checked: tuple[torch.Tensor, int] | None = None
        self._index_cache: tuple[torch.Tensor, torch.Tensor] | None = None
        self._torso = TorsoBox(body, camera, self.config)
        self._since_update = 0

    def with_config(self, config: ImageLikelihoodConfig) -> ImageLikelihood:
        """Another likelihood of the same body and camera sharing this one's learned state."""
        other = ImageLikelihood(self.body, self.camera, config)
        other.reference_ = self.reference_
        other.background_ = self.background_
        other.appearance_ = self.appearance_
        other.radius_scale_ = self.radius_scale_
        other.hands_ = self.hands_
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
        return project_poses(angles, self.body, self.camera, self.config, self.radius_scale_)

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
        check_shape(first_observation, (None, 3, None, None), "first_observation")
        check_shape(pose, (first_observation.shape[0], 2, 4), "pose")
        check_finite(pose, "pose")
        features = frame_features(first_observation)
        pose = pose.detach().to(torch.float32)
        self._since_update = 0
        # Video by video (once per video, not per frame): the projection's matrix
        # products round by their size, and each video learns exactly what it learns
        # alone.
        learned = [
            self._first_frame(first_observation[b : b + 1], pose[b : b + 1],
                              features[b : b + 1])
            for b in range(first_observation.shape[0])
        ]
        scales, references, backgrounds, appearances, hands = zip(*learned)
        self.radius_scale_ = None if scales[0] is None else torch.cat(scales)
        self.reference_ = torch.cat(references)
        self.background_ = BackgroundModel(*(torch.cat(t) for t in zip(*backgrounds)))
        self.appearance_ = AppearanceModel(torch.cat([a.histogram for a in appearances]))
        self.hands_ = None if hands[0] is None else HandModel(
            *(torch.cat(t) for t in zip(*hands))
        )

    def _first_frame(
        self, frame: torch.Tensor, pose: torch.Tensor, features: torch.Tensor
    ) -> tuple[
        torch.Tensor | None, torch.Tensor, BackgroundModel, AppearanceModel, HandModel | None
    ]:
        """Widths, reference blocks, background, arm and hand colours of one video."""
        c = self.config
        scale = fit_widths(frame, pose, self.body, self.camera, c) if c.fit_widths else None
        reference, background, appearance, hands = first_frame_models(
            frame, pose, features, scale, body=self.body, camera=self.camera, config=c,
            torso=self._torso,
        )
        return scale, reference, background, appearance, hands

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
        checked = self._checked
        if checked is None or checked[0] is not observation or checked[1] != observation._version:
            check_finite(observation, "observation", frame_dim=0)  # not the prepared frames
        features = self._model_features(observation)
        self.background_, self.appearance_, self.reference_, self.hands_ = update_models(
            observation, estimate, confidence, features, background=self.background_,
            appearance=self.appearance_, reference=self.reference_,
            radius_scale=self.radius_scale_, body=self.body, camera=self.camera, config=c,
            torso=self._torso, index=self._bin_index(features), hands=self.hands_,
        )

    def _radius_px(self) -> float:
        return limb_radius_px(self.body, self.camera)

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

    def _bin_index(self, small: torch.Tensor) -> torch.Tensor:
        """The colour bins of the model-resolution features, kept for the same tensor."""
        cache = self._index_cache
        if cache is not None and cache[0] is small:
            return cache[1]
        index = colour_bin_index(small, self.config.colour_bins)
        self._index_cache = (small, index)
        return index

    # -- per frame ------------------------------------------------------------------
    def _models_for(self, features: torch.Tensor) -> tuple[BackgroundModel, AppearanceModel]:
        return models_for(self.background_, self.appearance_, features, self.config.model_stride)

    def background_log_density(self, frames: torch.Tensor) -> torch.Tensor:
        """``log p_bg`` of every pixel of frames :math:`(B, 3, H, W)` (a diagnostic).

        Returns:
            log densities at the models' resolution, :math:`(B, 1, H / s, W / s)` with
            ``s = model_stride``.
        """
        frame_features(frames)
        features = self._model_features(frames)
        bg, _ = self._models_for(features)
        return log_background(bg, features, self.config)

    def foreground_probability(self, frames: torch.Tensor) -> torch.Tensor:
        """Probability that each pixel shows an arm (a diagnostic).

        Args:
            frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.

        Returns:
            probabilities at the models' resolution, :math:`(B, 1, H / s, W / s)` with
            ``s = model_stride``.
        """
        check_shape(frames, (None, 3, None, None), "frames")
        frame_features(frames)
        features = self._model_features(frames)
        bg, fg = self._models_for(features)
        log_bg = log_background(bg, features, self.config)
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
        check_frames(frames, self.camera)  # size, finiteness, range: one pass
        self._checked = (frames, frames._version)
        features = colour_features(frames.to(torch.float32))
        edges, segments, weight = edge_structure(frames, self.body, self.camera, c)
        log_ratio = prob = hand = None
        if c.needs_background:
            small = self._model_features(frames)
            bg, fg = self._models_for(small)
            if c.uses_hands and self.hands_ is None:
                raise NotFittedError("ImageLikelihood.initialize must be called before "
                                     "prepare: the hands' colour is learned there")
            log_ratio, prob, weight, hand = appearance_maps(
                small, bg, fg, segments, weight, self._radius_px(), c, self._bin_index(small),
                hands=self.hands_ if c.uses_hands else None)
        return Observation(
            segments=segments, segment_weight=weight, features=features, edges=edges,
            log_ratio=log_ratio, foreground=prob, hand_ratio=hand,
        )

    # -- per particle -------------------------------------------------------------------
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
        edge, texture, ratio = self._limb_terms(angles, observation)
        if distortion:
            edge_total = apply_distortion(_particles_inner(edge), ratio).sum(-1)
            texture_total = apply_distortion(_particles_inner(texture), ratio).sum(-1)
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

        With ``hand_weight > 0`` each arm also gets its hand's colour term
        (:func:`~torchballet.likelihood.hands.hand_log_likelihood`, not blended by the
        distortion factor: a hand is a disc whatever the arm's foreshortening).

        Args:
            angles: particles, radians, shape :math:`(B, P, A=2, J=4)`.
            observation: from :meth:`prepare` on the ``B`` frames.
            distortion: as in :meth:`log_likelihood`.

        Returns:
            log values :math:`(B, P, A)`, differentiable w.r.t. ``angles``.
        """
        edge, texture, ratio = self._limb_terms(angles, observation)
        per_limb = _particles_inner(edge + texture)  # (B, P, 4): R upper, R fore, L upper, L fore
        if self.config.distortion if distortion is None else distortion:
            per_limb = apply_distortion(per_limb, ratio)
        arms = per_limb.reshape(*per_limb.shape[:-1], 2, 2).sum(-1)
        if self.config.uses_hands:
            if observation.hand_ratio is None:
                raise ShapeError("the observation has no hand map: prepare it with a "
                                 "likelihood whose hand_weight is > 0")
            arms = arms + self._hand_term(angles, observation.hand_ratio).to(arms.dtype)
        return arms

    def _hand_term(self, angles: torch.Tensor, hand_ratio: torch.Tensor) -> torch.Tensor:
        """The hands' colour term per arm :math:`(B, P, A)` of checked particles."""
        c = self.config
        pts = hand_samples(angles, self.body, self.camera, reach=c.hand_reach,
                           radius=c.hand_radius)
        return hand_log_likelihood(hand_ratio, pts, weight=c.hand_weight, clip=c.hand_clip,
                                   stride=c.model_stride)

    def proposal_log_likelihood_arms(
        self, angles: torch.Tensor, observation: Observation
    ) -> torch.Tensor:
        """A cheap per-arm score to draw proposals by: the hands' colour term alone.

        Without a usable hand term it is the full :meth:`log_likelihood_arms`.

        Args:
            angles: particles, radians, shape :math:`(B, P, A=2, J=4)`.
            observation: from :meth:`prepare` on the ``B`` frames.
        """
        c = self.config
        if not c.uses_hands or observation.hand_ratio is None or self.hands_ is None or not bool(
            self.hands_.usable.any()
        ):
            return self.log_likelihood_arms(angles, observation)
        check_particles(angles, observation, c, self.reference_)
        return self._hand_term(angles, observation.hand_ratio)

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
        return pose_confidence(particles, weights, self.body, self.camera)

    def _limb_terms(
        self, angles: torch.Tensor, obs: Observation
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Checked per-limb edge, texture and length ratio, each :math:`(B, P, 4)`."""
        check_particles(angles, obs, self.config, self.reference_)
        return limb_terms(angles, obs, body=self.body, camera=self.camera, config=self.config,
                          radius_scale=self.radius_scale_, reference=self.reference_)


def _particles_inner(per_limb: torch.Tensor) -> torch.Tensor:
    """Per-limb values :math:`(B, P, 4)` with the particles innermost in memory.

    One pass over all particles leaves them so; passes in groups are concatenated
    limb-last. The distortion's mean over the particles rounds by the layout it reads,
    so both get the one layout and a video's numbers do not depend on its batch.
    """
    if per_limb.stride(1) == 1:
        return per_limb
    return per_limb.transpose(1, 2).contiguous().transpose(1, 2)
