"""Per-particle scoring of the image likelihood: every ``(B, P)`` pose at once.

Seed paper, sections 3.2-3.3: each pose's four limbs are projected
(:func:`project_poses`, with the video's fitted limb widths, :func:`scale_widths`);
per limb ``log P = edge + texture``, the edge term from the virtual springs between
the limb's boundary lines and the frame's segments (:func:`edge_limbs`), the texture
term from the limb's block samples (:func:`limb_terms`). The sum over limbs, the
distortion blend and the split per arm are
:class:`~torchballet.likelihood.image.ImageLikelihood`'s.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from torchballet._checks import check_finite, check_shape
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import LimbProjection, project_limbs
from torchballet.errors import NotFittedError, ShapeError
from torchballet.likelihood.config import ImageLikelihoodConfig
from torchballet.likelihood.foreground import ratio_texture_log_likelihood
from torchballet.likelihood.observation import Observation
from torchballet.likelihood.springs import grouped_log_support
from torchballet.likelihood.texture import texture_log_likelihood

__all__ = [
    "PASS_PARTICLES",
    "LikelihoodTerms",
    "scale_widths",
    "project_poses",
    "edge_limbs",
    "check_particles",
    "limb_terms",
    "pose_confidence",
]


#: Videos are scored together in passes of about this many particles: the pairs and
#: histograms of a pass then stay in the cache (B = 8, P = 512, one thread: 10.3 ms per
#: video in one pass of 4096 particles, 8.4 in passes of 2048, 6.5 in passes of 1024;
#: at P = 64 all within 10%). It changes no number.
PASS_PARTICLES = 1024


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


def project_poses(
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    radius_scale: torch.Tensor | None,
) -> LimbProjection:
    """Project the limbs with the configuration's block grid and the fitted widths.

    Args:
        angles: radians :math:`(B, P, A=2, J=4)` (or any ``(..., 2, 4)`` when no
            widths are fitted).
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration (its block and sample grid).
        radius_scale: each video's factor on the four limbs' radii, :math:`(B, 4)`,
            or ``None``.

    Returns:
        the :class:`~torchballet.body.projection.LimbProjection`, boundary lines and
        samples widened or narrowed by ``radius_scale``.

    Raises:
        ShapeError: widths fitted on another number of videos than the angles'.
    """
    c = config
    proj = project_limbs(
        angles, body, camera,
        blocks_along=c.blocks_along, blocks_across=c.blocks_across,
        samples_along=c.samples_along, samples_across=c.samples_across,
    )
    scale = radius_scale
    if scale is None or bool((scale == 1.0).all()):
        return proj
    if scale.shape[0] not in (1, angles.shape[0]) or angles.dim() != 4:
        raise ShapeError(
            f"the limb widths were fitted on B={scale.shape[0]} videos; angles must be "
            f"(B, P, 2, 4) with that B, got {tuple(angles.shape)}"
        )
    return scale_widths(proj, scale[:, None].to(angles.dtype))


def edge_limbs(
    proj: LimbProjection,
    segments: torch.Tensor,
    weight: torch.Tensor,
    config: ImageLikelihoodConfig,
    counts: list[int] | None = None,
) -> torch.Tensor:
    """Edge log-likelihood per limb :math:`(B, P, 4)` of projected limbs.

    Args:
        proj: the projection of poses ``(B, P)``.
        segments: the frames' line segments, :math:`(B, S, 4)`.
        weight: their weights, :math:`(B, S)`.
        config: the likelihood's configuration.
        counts: each video's own segments among the ``S`` (read without pruning only).
    """
    c = config
    nb, npart = proj.boundaries.shape[:2]
    # The four limbs as groups: line frames and pruning masks in one pass, the pair
    # arithmetic per limb, each on the few segments near its own particle cloud.
    lines = proj.boundaries.transpose(1, 2).reshape(nb, 4, 2 * npart, 2, 2)
    logs = grouped_log_support(
        lines, segments, weight,
        sigma=c.spring_sigma, orientation_power=c.orientation_power,
        eps=c.edge_eps, prune_sigmas=c.prune_sigmas, counts=counts,
    )  # (B, 4, 2P)
    edge = logs.reshape(nb, 4, npart, 2).sum(-1).transpose(1, 2)
    if c.edge_weight != 1.0:
        edge = c.edge_weight * edge
    return edge


def check_particles(
    angles: torch.Tensor,
    observation: Observation,
    config: ImageLikelihoodConfig,
    reference: torch.Tensor | None,
) -> None:
    """Check particles :math:`(B, P, 2, 4)` against a prepared observation.

    Raises:
        ShapeError: an observation not from ``prepare``, without the log-ratio maps
            the configuration reads, or angles of another shape or batch.
        NotFittedError: the ``"kl"`` term without reference blocks.
        ValueRangeError: NaN or infinite angles.
    """
    if not isinstance(observation, Observation):
        raise ShapeError(
            "observation must come from ImageLikelihood.prepare, got "
            f"{type(observation).__name__}"
        )
    if config.uses_kl:
        if reference is None:
            raise NotFittedError(
                "ImageLikelihood.initialize (or fit_appearance) must be called before "
                "scoring"
            )
        n_ref = reference.shape[0]
        if n_ref not in (1, observation.batch_size):
            raise ShapeError(
                f"the reference appearance is for B={n_ref} videos but the observation "
                f"has B={observation.batch_size} frames"
            )
    if config.uses_ratio and observation.log_ratio is None:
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


def limb_terms(
    angles: torch.Tensor,
    obs: Observation,
    *,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    radius_scale: torch.Tensor | None,
    reference: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-limb edge and texture terms and length ratios, each :math:`(B, P, 4)`.

    The videos are scored in groups of about :data:`PASS_PARTICLES` particles (a
    video's numbers do not depend on its group: every term is computed per video), and
    a video with more than ``config.chunk_size`` particles in chunks of its particles
    (results agree up to the pruning bound).

    Args:
        angles: checked particles, radians, :math:`(B, P, A=2, J=4)`.
        obs: the prepared observation of the ``B`` frames.
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration.
        radius_scale: the fitted limb widths :math:`(B, 4)` or ``None``.
        reference: the ``"kl"`` term's block histograms or ``None``.
    """
    nb, npart = angles.shape[:2]
    group = max(1, min(nb, PASS_PARTICLES // npart))
    step = config.chunk_size
    if group == nb and npart <= step:
        return _limb_terms_chunk(angles, obs, body, camera, config, radius_scale, reference)
    groups = []
    for start in range(0, nb, group):  # a few groups of videos, for cache-sized passes
        stop = min(nb, start + group)
        o = obs if (start, stop) == (0, nb) else obs.videos(start, stop)
        scale, ref = _videos(radius_scale, start, stop), _videos(reference, start, stop)
        parts = [
            _limb_terms_chunk(a, o, body, camera, config, scale, ref)
            for a in angles[start:stop].split(step, dim=1)
        ]
        groups.append(tuple(torch.cat(t, 1) for t in zip(*parts)))
    edge, texture, ratio = (torch.cat(t, 0) for t in zip(*groups))
    return edge, texture, ratio


def _videos(t: torch.Tensor | None, start: int, stop: int) -> torch.Tensor | None:
    """Rows ``start .. stop - 1`` of per-video state (``None`` or one shared row as is)."""
    if t is None or t.shape[0] == 1:
        return t
    return t[start:stop]


def _limb_terms_chunk(
    angles: torch.Tensor,
    obs: Observation,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    radius_scale: torch.Tensor | None,
    reference: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    c = config
    proj = project_poses(angles, body, camera, c, radius_scale)
    counts = None  # (with pruning, each video's kept segments are counted anyway)
    if c.prune_sigmas is None and obs.batch_size > 1:
        counts = obs.segments.mask.sum(-1).clamp(min=1).tolist()
    edge = edge_limbs(proj, obs.segments.segments, obs.segment_weight, c, counts)
    texture = torch.zeros_like(edge)
    if c.uses_ratio:
        assert obs.log_ratio is not None
        texture = texture + ratio_texture_log_likelihood(
            obs.log_ratio, proj.samples, weight=c.ratio_weight, clip=c.ratio_clip,
            stride=c.model_stride,
        )
    if c.uses_kl:
        assert reference is not None
        texture = texture + texture_log_likelihood(
            obs.features, proj.samples, reference,
            bins=c.bins, weight=c.texture_weight, eps=c.kl_eps,
        )
    return edge, texture, proj.length_ratio


def pose_confidence(
    particles: torch.Tensor, weights: torch.Tensor, body: ArmBody, camera: Camera
) -> torch.Tensor:
    """Posterior certainty per arm from the image spread of elbow and wrist, :math:`(B, A)`.

    ``s`` is the weighted root-mean-square distance of the particles' elbow and wrist
    pixels from their weighted mean, divided by the arm's length in pixels;
    the confidence is ``exp(-(s / 0.1)^2)``.

    Args:
        particles: :math:`(B, P, A, J)`.
        weights: normalised per-arm weights :math:`(B, P, A)`.
        body: the body model.
        camera: the camera of the video.
    """
    kp = keypoints_2d(particles, body, camera)[..., 1:, :]  # (B, P, A, 2, 2)
    mean = torch.einsum("bpa,bpakc->bakc", weights, kp)
    d2 = ((kp - mean.unsqueeze(1)) ** 2).sum(-1).mean(-1)  # (B, P, A)
    spread = (weights * d2).sum(1).clamp_min(0).sqrt()
    arm_px = body.arm_length * camera.scale
    return torch.exp(-((spread / (0.1 * arm_px)) ** 2))
