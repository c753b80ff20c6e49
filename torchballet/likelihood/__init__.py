"""Likelihoods: image edges, texture, background, distortion factor, joint-angle observations."""

from torchballet.likelihood.angles import (
    AngleLikelihood,
    aligned_mean,
    angle_log_likelihood,
    angle_residual,
    euler_alias,
    wrap_angle,
)
from torchballet.likelihood.background import (
    BackgroundModel,
    background_log_density,
    fit_background,
    update_background,
)
from torchballet.likelihood.distortion import apply_distortion, distortion_factor
from torchballet.likelihood.edges import (
    SegmentSet,
    canny_edges,
    contrast_weights,
    detect_segments,
)
from torchballet.likelihood.foreground import (
    AppearanceModel,
    fit_foreground,
    foreground_probability,
    log_ratio_maps,
    ratio_texture_log_likelihood,
    update_foreground,
)
from torchballet.likelihood.image import (
    TEXTURE_MODELS,
    ImageLikelihood,
    ImageLikelihoodConfig,
    LikelihoodTerms,
    Observation,
    scale_widths,
)
from torchballet.likelihood.masks import limb_masks, torso_mask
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
    "TEXTURE_MODELS",
    "scale_widths",
    "BackgroundModel",
    "fit_background",
    "update_background",
    "background_log_density",
    "limb_masks",
    "torso_mask",
    "AppearanceModel",
    "fit_foreground",
    "update_foreground",
    "log_ratio_maps",
    "foreground_probability",
    "ratio_texture_log_likelihood",
    "SegmentSet",
    "canny_edges",
    "contrast_weights",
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
