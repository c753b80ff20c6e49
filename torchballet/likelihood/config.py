"""Hyper-parameters of the image likelihood: :class:`ImageLikelihoodConfig`.

One frozen dataclass for every term of :class:`~torchballet.likelihood.image.ImageLikelihood`
(edges, texture, the background and colour models, the distortion factor), validated
when made.
"""

from __future__ import annotations

from dataclasses import dataclass

from torchballet.errors import ConfigError
from torchballet.likelihood.edges import EDGE_DETECTORS

__all__ = ["TEXTURE_MODELS", "ImageLikelihoodConfig"]

#: Names of the texture terms :class:`ImageLikelihoodConfig` accepts.
TEXTURE_MODELS = ("ratio", "kl", "both")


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
        bins: histogram bins per colour channel (``bins ** 3`` joint bins) of the
            ``"kl"`` texture term.
        texture_weight: ``lambda``, weight of ``-sum KL``.
        kl_eps: KL smoothing per bin.
        chunk_size: most particles of one video scored in one pass; a larger set goes
            in chunks of particles so the intermediates stay in cache (results agree up
            to the pruning bound). Videos are grouped into passes of about
            :data:`~torchballet.likelihood.scoring.PASS_PARTICLES` particles, which
            changes no number.
        distortion: blend each limb's term by the distortion factor (section 3.3), so
            a foreshortened limb's measurement counts less.
        texture_model: ``"ratio"`` (foreground / background log-likelihood ratio of the
            limb's samples), ``"kl"`` (the paper's KL to the first frame's blocks) or
            ``"both"`` (their sum).
        colour_bins: bins per colour channel of the background and foreground colour
            histograms.
        bg_std_floor: least standard deviation of a background pixel's Gaussian
            (colour feature units, ``[0, 1]``).
        bg_window: neighbourhood (pixels, odd) of a background pixel's first variance.
        bg_global_weight: share of the global background histogram in a known
            pixel's background density.
        bg_uniform: share of the uniform density in the global background density.
        bg_rate: running-update rate of the background per frame.
        bg_margin: pixels nearer than this to the estimate's silhouette are not
            learned as background, in units of the upper arm's image radius.
        gain_compensation: divide out a global brightness gain (lighting drift) before
            comparing a frame with its background.
        fg_uniform: share of the uniform density in each limb's colour model.
        fg_rate: update rate of the limbs' colour models per confident frame.
        fg_min_confidence: least confidence of an arm's estimate for its limbs'
            colour models to be updated.
        fg_inset: only pixels deeper than this inside a limb (pixels) train its
            colour model.
        model_stride: the background and colour models, the log-ratio and foreground
            maps work on frames reduced this many times (averaged ``s x s`` blocks): a
            quarter of their per-frame cost at 2; 1 is full resolution.
        update_every: :meth:`ImageLikelihood.update` learns from every ``n``-th frame
            only (the rates are per learning step): half the cost at 2 (1 tracked better
            in the tuning world).
        kl_update: also blend the ``"kl"`` term's reference blocks towards the
            estimate's blocks in :meth:`ImageLikelihood.update` (at ``fg_rate``, under the
            same confidence rule); off: the paper's appearance fixed at the first frame.
        ratio_weight: weight of the ``"ratio"`` texture term.
        ratio_clip: soft bound on a block's mean log ratio.
        ratio_blur: Gaussian blur of the log-ratio maps, in units of the upper arm's
            image radius (0: none): the clothing's own pattern (stripes, dots) then
            does not make a block's value depend on where its few samples fall.
        edge_contrast: weight each line segment by the foreground / background
            contrast across it, so texture edges inside the clothing and edges of the
            room's clutter count little.
        edge_contrast_floor: least weight of a segment with no contrast.
        edge_contrast_offset: distance of the contrast samples from a segment, in
            units of the upper arm's image radius.
        bg_exclude_torso: keep the torso box out of the background (it wears the
            arms' clothing: learned as background, it would explain an arm in front of
            it as well as itself).
        bg_inpaint_weight: the pixels hidden by the arms in the first frame start as
            their surroundings filled in, with this much trust (0: unknown, left to
            the global background histogram).
        fit_widths: at :meth:`ImageLikelihood.initialize`, fit each video's upper-arm and
            forearm widths (a factor on the body's radii) to the first frame's edges at
            the known pose; the model lines then sit on the video's own silhouette.
        width_scales: the candidate factors.
        width_prior: standard deviation of the log factor's prior (centred on 1).
        hand_weight: weight of the hands' colour term
            (:mod:`~torchballet.likelihood.hands`): each arm's hand disc scored by the
            log ratio of the hands' colour (learned on the first frame) to the
            background; 0 disables. The default 2.0 was chosen on the tuning world
            (``studio``, frontal, 60 frames, the 8 CMU trials: 9.3% of the arm without,
            7.6 / 5.8 / 5.5% at 1 / 2 / 3); see ``docs/results/tracking.md``.
        hand_clip: soft bound of each hand's mean log ratio.
        hand_reach: hand lengths from the wrist to the scored disc's centre.
        hand_radius: the disc's radius in hand lengths.
        hand_max_overlap: a video whose hands' raw colour histogram overlaps a
            forearm's or the background's by more than this (Bhattacharyya
            coefficient) gets no hand term (hands not drawn, or dressed as the arms).
        hand_rate: the hands' and the clothes' colour models follow each confident
            frame at this rate (as the limbs' do at ``fg_rate``, above
            ``fg_min_confidence``); 0 keeps the first frame's.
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
    texture_model: str = "both"
    colour_bins: int = 8
    bg_std_floor: float = 0.02
    bg_window: int = 5
    bg_global_weight: float = 0.1
    bg_uniform: float = 0.05
    bg_rate: float = 0.05
    bg_margin: float = 1.0
    gain_compensation: bool = True
    fg_uniform: float = 0.2
    fg_rate: float = 0.1
    fg_min_confidence: float = 0.5
    kl_update: bool = False
    update_every: int = 1
    model_stride: int = 2
    fg_inset: float = 1.0
    ratio_weight: float = 0.25
    ratio_clip: float = 3.0
    ratio_blur: float = 0.0
    edge_contrast: bool = False
    edge_contrast_floor: float = 0.2
    edge_contrast_offset: float = 0.4
    bg_exclude_torso: bool = True
    bg_inpaint_weight: float = 0.5
    fit_widths: bool = True
    width_scales: tuple[float, ...] = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8)
    width_prior: float = 0.3
    hand_weight: float = 2.0
    hand_clip: float = 2.0
    hand_reach: float = 0.45
    hand_radius: float = 0.3
    hand_max_overlap: float = 0.8
    hand_rate: float = 0.0

    def __post_init__(self) -> None:
        positive = {
            "canny_sigma": self.canny_sigma,
            "min_segment_length": self.min_segment_length,
            "spring_sigma": self.spring_sigma,
            "edge_eps": self.edge_eps,
            "kl_eps": self.kl_eps,
            "bg_std_floor": self.bg_std_floor,
            "ratio_clip": self.ratio_clip,
            "edge_contrast_offset": self.edge_contrast_offset,
            "hand_clip": self.hand_clip,
            "hand_radius": self.hand_radius,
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
        if self.texture_model not in TEXTURE_MODELS:
            raise ConfigError(
                f"ImageLikelihoodConfig.texture_model must be one of "
                f"{', '.join(TEXTURE_MODELS)}, got {self.texture_model!r}"
            )
        shares = {
            "bg_global_weight": (self.bg_global_weight, True),
            "bg_uniform": (self.bg_uniform, False),
            "bg_rate": (self.bg_rate, True),
            "hand_rate": (self.hand_rate, True),
            "fg_uniform": (self.fg_uniform, False),
            "fg_rate": (self.fg_rate, True),
            "fg_min_confidence": (self.fg_min_confidence, True),
            "edge_contrast_floor": (self.edge_contrast_floor, True),
        }
        for name, (value, zero_ok) in shares.items():
            if not ((0.0 <= value if zero_ok else 0.0 < value) and value <= 1.0):
                low = "0 <=" if zero_ok else "0 <"
                raise ConfigError(f"ImageLikelihoodConfig.{name} must be {low} x <= 1, got {value}")
        if self.update_every < 1:
            raise ConfigError(f"ImageLikelihoodConfig.update_every must be >= 1, got "
                              f"{self.update_every}")
        if self.model_stride < 1:
            raise ConfigError(f"ImageLikelihoodConfig.model_stride must be >= 1, got "
                              f"{self.model_stride}")
        if self.colour_bins < 2 or self.bg_window < 1 or self.bg_window % 2 == 0:
            raise ConfigError(
                f"need colour_bins >= 2 and an odd bg_window >= 1, got {self.colour_bins}, "
                f"{self.bg_window}"
            )
        if self.bg_margin < 0 or self.fg_inset < 0 or self.ratio_weight < 0 or self.ratio_blur < 0:
            raise ConfigError("bg_margin, fg_inset, ratio_weight and ratio_blur must be >= 0")
        if not 0.0 <= self.bg_inpaint_weight < 1.0:
            raise ConfigError(
                f"ImageLikelihoodConfig.bg_inpaint_weight must be in [0, 1), got "
                f"{self.bg_inpaint_weight}"
            )
        if self.hand_weight < 0 or self.hand_reach < 0 or not 0 < self.hand_max_overlap <= 1:
            raise ConfigError(
                f"need hand_weight >= 0, hand_reach >= 0 and 0 < hand_max_overlap <= 1, got "
                f"{self.hand_weight}, {self.hand_reach}, {self.hand_max_overlap}"
            )
        if not self.width_scales or min(self.width_scales) <= 0 or not self.width_prior > 0:
            raise ConfigError(
                f"width_scales must be positive factors and width_prior > 0, got "
                f"{self.width_scales}, {self.width_prior}"
            )

    @property
    def needs_background(self) -> bool:
        """Whether :meth:`ImageLikelihood.prepare` reads the background model."""
        return self.uses_ratio or self.edge_contrast or self.uses_hands

    @property
    def uses_hands(self) -> bool:
        """Whether the likelihood includes the hands' colour term."""
        return self.hand_weight > 0

    @property
    def uses_ratio(self) -> bool:
        """Whether the texture term includes the foreground / background log ratio."""
        return self.texture_model in ("ratio", "both")

    @property
    def uses_kl(self) -> bool:
        """Whether the texture term includes the paper's KL to the reference blocks."""
        return self.texture_model in ("kl", "both")
