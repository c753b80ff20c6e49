"""Hyper-parameters of the automatic initialisation: :class:`InitConfig`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from torchballet.errors import ConfigError
from torchballet.likelihood.config import ImageLikelihoodConfig

__all__ = ["InitConfig"]

_EDGE_ONLY = ImageLikelihoodConfig(texture_model="kl", edge_contrast=False, fit_widths=False,
                                   hand_weight=0.0)


@dataclass(frozen=True)
class InitConfig:
    """Hyper-parameters of :func:`initialize`.

    Chosen on synthetic-ballet renders (held-out seeds 2000+, default style), except
    ``scale_prior``, switched on after looking at frame 0 of the real video in
    ``../shared/data/real`` (see ``docs/results/init.md``).

    Attributes:
        grid_size: longer side of the search grid in pixels (the frame is area-averaged
            down to it).
        refine_grid_size: longer side of the finer grid of the gradient refinement
            (a coarse grid biases the scale by a few per cent).
        border: width of the border strip that models the backdrop, fraction of the
            shorter image side.
        colour_bins: histogram bins per RGB channel of the colour models.
        prior_logit: log prior odds of a pixel being the dancer.
        n_scales: camera scales tried, log-spaced over ``scale_range``.
        scale_range: camera scales relative to :meth:`Camera.fit_to_image`'s (the
            refinement stays inside it too).
        scale_prior: standard deviation of a Gaussian prior on ``log(scale /
            fit_to_image scale)``: the dancer is assumed framed roughly as
            :meth:`Camera.fit_to_image` frames her (upper body with raised arms filling
            the frame; whole body in view is about 0.85). ``None``: no prior. The body
            model has no hips or legs, so with a dancer dressed alike from neck to
            feet the image alone barely tells the scale; the prior then decides.
        scale_prior_weight: the prior's weight, in the objective's units.
        n_cameras: distinct cameras from the template search passed to the pose search.
        torso_widths: factors on the body's torso half width tried by the template
            search (people and clothes differ; the arms' geometry is unchanged); the
            best is kept for the silhouette of that camera.
        legs: model hips and legs below the torso; ``False`` ignores the column below
            the waist instead (for bodies the model's legs would not fit).
        n_poses: most candidate poses per arm (farthest-point subset of the learned poses).
        edge_weight: weight of the edge term against the silhouette term.
        border_weight: weight of the border colour model's log-odds summed over the
            silhouette, beside the segmentation score (which alone lets a silhouette
            take in backdrop to cover the whole of a figure the model cannot fit).
        ascent_rounds: coordinate-ascent rounds over the two arms.
        n_refine: best (camera, pose) candidates refined by gradient steps.
        refine_steps: gradient steps of each refinement phase.
        refine_scale_step: the refinement moves the scale by at most this factor.
        fine_scale_starts: the fine phase starts from the coarse scale times each of
            these and keeps the best (the soft silhouette's gradient tends to grow the
            scale, where covering blurred boundary pixels pays a little).
        learning_rate: Adam step on the angles (radians); the camera steps are scaled.
        min_score: scores below this are flagged ``low_score``.
        contrast_level: segmentation score per unit of body area (nats per 0.01 m^2
            at the default framing's scale) above which the colour contrast counts
            fully in the score; below, the score falls in proportion.
        min_size: smallest frame side accepted, pixels.
        min_contrast: smallest standard deviation of a frame's pixel values accepted.
        min_contrast_nats: least template-search gain per template pixel (nats) for
            a dancer to count as found.
        likelihood: the image-likelihood configuration whose edge term is read; by
            default one that learns nothing from the frame (no width fit, no
            background contrast): at initialisation the pose it would learn at is
            what is being searched for. Its ``fit_widths`` is ignored (always off).
    """

    grid_size: int = 128
    refine_grid_size: int = 320
    border: float = 0.04
    colour_bins: int = 16
    prior_logit: float = -0.5
    n_scales: int = 20
    scale_range: tuple[float, float] = (0.3, 1.6)
    n_cameras: int = 6
    torso_widths: tuple[float, ...] = (1.0,)
    legs: bool = True
    n_poses: int = 192
    edge_weight: float = 1.0
    border_weight: float = 0.0
    scale_prior: float | None = 0.35
    scale_prior_weight: float = 30.0
    ascent_rounds: int = 2
    n_refine: int = 3
    refine_steps: int = 40
    refine_scale_step: float = 1.15
    fine_scale_starts: tuple[float, ...] = (1.0,)
    learning_rate: float = 0.03
    min_score: float = 0.5
    contrast_level: float = 80.0
    min_size: int = 32
    min_contrast: float = 0.01
    min_contrast_nats: float = 0.3
    likelihood: ImageLikelihoodConfig = field(default_factory=lambda: _EDGE_ONLY)

    def __post_init__(self) -> None:
        ints = {
            "grid_size": (self.grid_size, 16),
            "refine_grid_size": (self.refine_grid_size, 16), "colour_bins": (self.colour_bins, 2),
            "n_scales": (self.n_scales, 1), "n_cameras": (self.n_cameras, 1),
            "n_poses": (self.n_poses, 1), "n_refine": (self.n_refine, 1),
            "ascent_rounds": (self.ascent_rounds, 1), "refine_steps": (self.refine_steps, 0),
            "min_size": (self.min_size, 8),
        }
        for name, (v, lo) in ints.items():
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"InitConfig.{name} must be an int >= {lo}, got {v!r}")
        low, high = self.scale_range
        if not (0 < low <= high and math.isfinite(high)):
            raise ConfigError(
                f"InitConfig.scale_range must be 0 < low <= high, got {low, high}")
        if not 0 < self.border < 0.5:
            raise ConfigError(f"InitConfig.border must be in (0, 0.5), got {self.border}")
        for name in ("edge_weight", "learning_rate", "min_contrast", "min_contrast_nats"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"InitConfig.{name} must be >= 0, got {getattr(self, name)}")
