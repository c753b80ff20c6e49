"""Likelihoods: image edges, texture, distortion factor, and joint-angle observations."""

from torchballet.likelihood.angles import (
    AngleLikelihood,
    aligned_mean,
    angle_log_likelihood,
    angle_residual,
    euler_alias,
    wrap_angle,
)
from torchballet.likelihood.distortion import apply_distortion, distortion_factor
from torchballet.likelihood.edges import SegmentSet, canny_edges, detect_segments
from torchballet.likelihood.image import (
    ImageLikelihood,
    ImageLikelihoodConfig,
    LikelihoodTerms,
    Observation,
)
from torchballet.likelihood.springs import (
    SpringForce,
    explained_by_lines,
    line_log_support,
    spring_force,
    spring_support,
)
from torchballet.likelihood.texture import (
    block_histograms,
    colour_features,
    kl_divergence,
    texture_log_likelihood,
)

__all__ = [
    "AngleLikelihood",
    "angle_log_likelihood",
    "angle_residual",
    "aligned_mean",
    "euler_alias",
    "wrap_angle",
    "ImageLikelihood",
    "ImageLikelihoodConfig",
    "LikelihoodTerms",
    "Observation",
    "SegmentSet",
    "canny_edges",
    "detect_segments",
    "SpringForce",
    "spring_force",
    "spring_support",
    "line_log_support",
    "explained_by_lines",
    "block_histograms",
    "colour_features",
    "kl_divergence",
    "texture_log_likelihood",
    "distortion_factor",
    "apply_distortion",
]
