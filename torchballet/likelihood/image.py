"""The image likelihood of arm poses: edges x texture, with the distortion factor.

``ImageLikelihood`` holds the body, the camera, a frozen configuration and the learned
appearance (reference block histograms). Per frame, :meth:`ImageLikelihood.prepare`
computes everything that does not depend on the particles (Canny edges, line
segments, their torso explanation, colour features); :meth:`ImageLikelihood.log_likelihood`
then scores a whole ``(B, P)`` particle set at once (seed paper, sections 3.2-3.3):
per limb ``log P = edge + texture``, blended by the distortion factor, summed over
the four limbs (the limbs' measurements multiply).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import LimbProjection, project_limbs, torso_lines
from torchballet.errors import ConfigError, NotFittedError, ShapeError
from torchballet.likelihood.distortion import apply_distortion
from torchballet.likelihood.edges import (
    EDGE_DETECTORS,
    SegmentSet,
    edge_maps,
    segments_from_edges,
)
from torchballet.likelihood.springs import explained_by_lines, grouped_log_support
from torchballet.likelihood.texture import (
    block_histograms,
    colour_features,
    texture_log_likelihood,
)
from torchballet.track.contracts import MeasurementModel

__all__ = ["ImageLikelihoodConfig", "Observation", "LikelihoodTerms", "ImageLikelihood"]


@dataclass(frozen=True)
class ImageLikelihoodConfig:
    """Hyper-parameters of the image likelihood.

    Attributes:
        canny_low: Canny hysteresis low threshold (gradient magnitude, image in [0, 1]).
        canny_high: Canny hysteresis high threshold.
        canny_sigma: Canny Gaussian smoothing, pixels.
        edge_detector: the Canny implementation, one of
            :data:`~torchballet.likelihood.edges.EDGE_DETECTORS`: ``"opencv"``
            (``cv2.Canny``, fast; the default) or ``"kornia"`` (``kornia.filters.canny``).
        min_segment_length: shortest line segment kept, pixels.
        max_segments: most segments kept per frame (longest first).
        spring_sigma: decay length of the virtual-spring force, pixels.
        orientation_power: ``k`` of the orientation weight ``cos^(2k)``.
        edge_eps: support floor of a model line with no segment near it.
        edge_weight: weight of the edge log-likelihood.
        prune_sigmas: segments farther than this many ``spring_sigma`` from a limb's
            particle cloud are skipped; ``None`` keeps all.
        explain_torso: down-weight segments lying along the fixed torso outline.
        blocks_along: texture blocks along each limb.
        blocks_across: texture blocks across each limb.
        samples_along: samples per block along the limb.
        samples_across: samples per block across the limb.
        bins: histogram bins per colour channel (``bins ** 3`` joint bins).
        texture_weight: ``lambda``, weight of ``-sum KL``.
        kl_eps: KL smoothing per bin.
        chunk_size: most particles (``B * P``) scored in one pass; larger sets go in
            chunks of particles so the intermediates stay in cache (results agree up to
            the pruning bound).
        distortion: blend each limb's term by the distortion factor (section 3.3), so
            a foreshortened limb's measurement counts less.
    """

    canny_low: float = 0.08
    canny_high: float = 0.2
    canny_sigma: float = 1.0
    edge_detector: str = "opencv"
    min_segment_length: float = 8.0
    max_segments: int = 300
    spring_sigma: float = 3.0
    orientation_power: int = 2
    edge_eps: float = 1e-2
    edge_weight: float = 1.0
    prune_sigmas: float | None = 8.0
    explain_torso: bool = True
    blocks_along: int = 3
    blocks_across: int = 2
    samples_along: int = 2
    samples_across: int = 2
    bins: int = 3
    texture_weight: float = 1.0
    kl_eps: float = 1e-3
    chunk_size: int = 4096
    distortion: bool = True

    def __post_init__(self) -> None:
        positive = {
            "canny_sigma": self.canny_sigma,
            "min_segment_length": self.min_segment_length,
            "spring_sigma": self.spring_sigma,
            "edge_eps": self.edge_eps,
            "kl_eps": self.kl_eps,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f"ImageLikelihoodConfig.{name} must be > 0, got {value}")
        if self.edge_detector not in EDGE_DETECTORS:
            raise ConfigError(
                f"ImageLikelihoodConfig.edge_detector must be one of "
                f"{', '.join(EDGE_DETECTORS)}, got {self.edge_detector!r}"
            )
        if not 0 < self.canny_low < self.canny_high:
            raise ConfigError(
                f"need 0 < canny_low < canny_high, got {self.canny_low}, {self.canny_high}"
            )
        counts = {
            "max_segments": self.max_segments,
            "blocks_along": self.blocks_along,
            "blocks_across": self.blocks_across,
            "samples_along": self.samples_along,
            "samples_across": self.samples_across,
            "bins": self.bins,
            "chunk_size": self.chunk_size,
        }
        for name, count in counts.items():
            if count < 1:
                raise ConfigError(f"ImageLikelihoodConfig.{name} must be >= 1, got {count}")
        if self.orientation_power < 0 or self.edge_weight < 0 or self.texture_weight < 0:
            raise ConfigError("orientation_power, edge_weight and texture_weight must be >= 0")


@dataclass(frozen=True)
class Observation:
    """Per-frame image structures, independent of the particles.

    Attributes:
        segments: the line segments, :class:`SegmentSet` with ``(B, S, 4)`` / ``(B, S)``.
        segment_weight: per-segment weight in ``[0, 1]`` (0 for padding, low for
            segments explained by the torso outline), shape :math:`(B, S)`.
        features: colour features ``(r, g, intensity)``, shape :math:`(B, 3, H, W)`.
        edges: the Canny edge map, shape :math:`(B, 1, H, W)`.
    """

    segments: SegmentSet
    segment_weight: torch.Tensor
    features: torch.Tensor
    edges: torch.Tensor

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


class ImageLikelihood(MeasurementModel):
    """Edge (virtual springs) x texture (block histograms, KL) likelihood of arm poses.

    Args:
        body: the body model.
        camera: the camera of the video.
        config: hyper-parameters.

    Attributes:
        reference_: reference block histograms, shape :math:`(4, n_blocks, bins^3)`,
            set by :meth:`fit_appearance`.

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 60, 80)
        >>> lik = ImageLikelihood(body, cam)
        >>> frame = torch.rand(3, 60, 80)
        >>> _ = lik.fit_appearance(frame, torch.zeros(2, 4))
        >>> obs = lik.prepare(frame[None])
        >>> lik.log_likelihood(torch.zeros(1, 16, 2, 4), obs).shape
        torch.Size([1, 16])
    """

    def __init__(
        self, body: ArmBody, camera: Camera, config: ImageLikelihoodConfig | None = None
    ) -> None:
        self.body = body
        self.camera = camera
        self.config = config or ImageLikelihoodConfig()
        self.reference_: torch.Tensor | None = None

    # -- projection ---------------------------------------------------------------
    def project(self, angles: torch.Tensor) -> LimbProjection:
        """Project the limbs with this likelihood's block grid (see ``project_limbs``)."""
        c = self.config
        return project_limbs(
            angles, self.body, self.camera,
            blocks_along=c.blocks_along, blocks_across=c.blocks_across,
            samples_along=c.samples_along, samples_across=c.samples_across,
        )

    # -- appearance -----------------------------------------------------------------
    def fit_appearance(self, frame: torch.Tensor, angles: torch.Tensor) -> ImageLikelihood:
        """Learn each block's reference colour histogram from a frame at a known pose.

        Args:
            frame: RGB in ``[0, 1]`` with shape :math:`(3, H, W)` (the first frame).
            angles: the pose in that frame, radians, shape :math:`(A=2, J=4)`.

        Returns:
            ``self``.
        """
        check_shape(frame, (3, None, None), "frame")
        check_shape(angles, (2, 4), "angles")
        check_finite(angles, "angles")
        features = self._features(frame[None])
        proj = self.project(angles[None, None].to(torch.float32))
        hist = block_histograms(features, proj.samples, self.config.bins)  # (1, 1, 4, nb, n)
        self.reference_ = hist[0, 0].detach()
        return self

    def _features(self, frames: torch.Tensor) -> torch.Tensor:
        if frames.shape[0] == 0 or frames.shape[-1] < 3 or frames.shape[-2] < 3:
            raise ShapeError(
                f"frames must be a non-empty (B, 3, H, W) batch with H, W >= 3, "
                f"got {tuple(frames.shape)}"
            )
        check_finite(frames, "frames", frame_dim=0)
        return colour_features(frames.to(torch.float32))

    # -- per frame ------------------------------------------------------------------
    def prepare(self, frames: torch.Tensor) -> Observation:
        """Compute the particle-independent structures of a batch of frames.

        Args:
            frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)` (frame ``t`` of
                each of ``B`` videos).

        Returns:
            the :class:`Observation`.
        """
        c = self.config
        check_shape(frames, (None, 3, None, None), "frames")
        features = self._features(frames)
        # _features checked the frames; the edge functions' own checks are skipped.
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
        return Observation(segments=segments, segment_weight=weight, features=features, edges=edges)

    # -- per particle -------------------------------------------------------------------
    def _check(self, angles: torch.Tensor, observation: Observation) -> None:
        if self.reference_ is None:
            raise NotFittedError(
                "ImageLikelihood.fit_appearance(frame, angles) must be called before scoring"
            )
        if not isinstance(observation, Observation):
            raise ShapeError(
                "observation must come from ImageLikelihood.prepare, got "
                f"{type(observation).__name__}"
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

    def initialize(self, first_observation: torch.Tensor, pose: torch.Tensor) -> None:
        """Learn the appearance from the first frame of video 0 at its pose.

        Args:
            first_observation: frames :math:`(B, 3, H, W)`.
            pose: radians :math:`(B, A, J)`.
        """
        self.fit_appearance(first_observation[0], pose[0])

    def keypoints(self, angles: torch.Tensor) -> torch.Tensor:
        """Shoulder, elbow, wrist pixels :math:`(B, T, A, 3, 2)` of poses :math:`(B, T, A, J)`."""
        return keypoints_2d(angles, self.body, self.camera)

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
        assert self.reference_ is not None
        nb, npart = angles.shape[:2]
        proj = self.project(angles)
        # The four limbs as groups: line frames and pruning masks in one pass, the pair
        # arithmetic per limb, each on the few segments near its own particle cloud.
        lines = proj.boundaries.transpose(1, 2).reshape(nb, 4, 2 * npart, 2, 2)
        logs = grouped_log_support(
            lines, obs.segments.segments, obs.segment_weight,
            sigma=c.spring_sigma, orientation_power=c.orientation_power,
            eps=c.edge_eps, prune_sigmas=c.prune_sigmas,
        )  # (B, 4, 2P)
        edge = logs.reshape(nb, 4, npart, 2).sum(-1).transpose(1, 2)
        if c.edge_weight != 1.0:
            edge = c.edge_weight * edge
        texture = texture_log_likelihood(
            obs.features, proj.samples, self.reference_,
            bins=c.bins, weight=c.texture_weight, eps=c.kl_eps,
        )
        return edge, texture, proj.length_ratio
