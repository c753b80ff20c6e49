"""Hyper-parameters of the primitive mixture dynamics (:class:`MixtureConfig`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from torchballet.errors import ConfigError
from torchballet.learn.free_mode import FreeModeStats

__all__ = ["MixtureConfig"]


@dataclass(frozen=True)
class MixtureConfig:
    """Hyper-parameters of :class:`MixtureDynamics`.

    Attributes:
        pull: per-frame spring towards the mean trajectory at the particle's phase,
            in ``[0, 1]`` (0 = pure learned dynamics, 1 = snap to the mean).
        dynamics_weight: share in ``[0, 1]`` of the angle step taken from the learned
            ``A, D``; the rest follows the mean trajectory's own step between phases.
        noise_scale: factor on the learned noise ``B w``.
        min_noise_std: radians of extra isotropic noise per joint and frame, so a
            primitive with a tiny learned ``B`` still explores.
        speed_walk_std: ``sigma_s`` of the speed random walk ``s ~ N(s_prev, sigma_s)``.
        min_speed: lower clamp of the speed factor (keeps it positive).
        max_speed: upper clamp of the speed factor.
        init_std: radians of jitter around the initial angles.
        init_temperature: radians; softness of the initial choice of primitive and
            phase by distance to the mean trajectories (and of the entry phase).
        entry_window: on entering a primitive, its phase is drawn among the points of
            its first ``entry_window`` (fraction in ``[0, 1]``) by closeness to the
            particle's pose; 0 always enters at phase 0 (the paper).
        free_fraction: share in ``[0, 1]`` of particle-arms that, each frame, ignore
            their primitive and take a random-walk step of ``free_std`` radians.
        free_std: radians per frame of the free random walk.
        resync_distance: radians; a particle-arm farther than this from its
            primitive's mean at its phase is re-assigned the primitive and phase of a
            near mean-trajectory point (sampled as at initialisation); 0 disables.
        jump_fraction: share in ``[0, 1]`` of particle-arms that, each frame, jump to a
            uniformly drawn primitive and phase of the model, at its mean pose (plus
            ``init_std`` jitter). The likelihood keeps the few that land near the
            truth, so a lost arm is found again; 0 disables (the paper has no such step).
        relocate_fraction: share in ``[0, 1]`` of particle-arms that, each frame, keep
            their angles but take a new primitive and phase, sampled (as at
            initialisation) by closeness of their angles to the points of all mean
            trajectories. Where trajectories cross (a move passing a held pose, two
            moves sharing a stretch) particles can change branch there, not only at a
            primitive's end; 0 disables (the paper switches only at the end). The
            defaults ``relocate_fraction=0.05, jump_fraction=0.01`` (and
            ``speed_walk_std=0.1, min_noise_std=0.02``) were chosen on synthetic seeds
            0-14 of ``scripts/eval_track.py``; the README reports held-out seeds.
        jump_prior: the prior probability per frame that an arm re-enters at a random
            model state; ``None`` means ``jump_fraction`` (the jump is then part of the
            prior itself). With a smaller value the jump is a *defensive proposal*: the
            jumped particle-arms get the importance factor ``jump_prior /
            jump_fraction`` and the others ``(1 - jump_prior) / (1 - jump_fraction)``
            (see :meth:`MixtureDynamics.log_weight_correction`), so a jumped particle
            takes over only where it explains the frame clearly better than the
            particles that followed the dynamics (a lost arm), not on a near-tie.
        free_mode: give each arm's discrete state a generic "free" value beside the
            ``K`` primitives: a free particle-arm follows constant-velocity dynamics
            (``v += N(0, free_velocity_std)``, ``theta += v + N(0, free_position_std)``),
            so motion the vocabulary does not explain is still followed. The switching
            probabilities and noise should come from training data
            (:func:`torchballet.learn.free_mode.estimate_free_mode` by cross-validation
            over training clips, applied with :meth:`with_free_mode`); the defaults
            below are only a fallback for models without such estimates. Off by
            default: on the tuning world (``studio``, 80 frames, P = 512, both views)
            it raised the CMU error from 11.0% to 14.5% of the arm and the synthetic
            one from 1.1% to 4.1%, and the held-out worlds agreed (13.7% against
            16.4%); see ``docs/results/tracking.md``.
        free_enter: per-frame probability that an on-model arm turns free.
        free_leave: per-frame probability that a free arm returns to the model (it
            takes the primitive and phase of a mean-trajectory point near its pose).
        free_velocity_std: radians per frame of velocity noise of the free mode.
        free_position_std: radians of position noise per frame of the free mode.
        free_from_model: when the model carries free-mode estimates from its training
            data (``MotionModel.free_mode``), use them instead of the four ``free_*``
            values above.
        gradient_steps: ascent steps on the log-likelihood that move each free arm's
            proposal (a Langevin-type drift from the constant-velocity prediction
            ``m``: ``x = m + mu(m) + s e``, ``s^2`` the free mode's variance, each step
            ``s^2 / 2`` times the gradient); the importance factor
            ``N(x; m, s^2) / N(x; m + mu, s^2)`` keeps the filter a valid sampler.
            0 disables.
        gradient_clip: largest drift per arm, in units of ``s`` (bounds the variance
            of the importance factors).
        image_jump_fraction: share ``f`` of particle-arms re-drawn each frame among
            the pose bank by this frame's likelihood (an image-driven proposal that
            finds a fast-moving or lost arm in one frame); 0 disables.
        image_jump_prior: the prior probability ``r`` per frame that an arm
            re-enters at a bank pose; the re-drawn arms are weighted by ``r / f``
            times the bank's uniform-over-proposal ratio.
        image_proposal: what the re-draws are drawn by: ``"likelihood"`` (the frame's
            per-arm log-likelihood of every bank pose) or ``"cheap"`` (the
            measurement model's ``proposal_log_likelihood_arms``: for the image
            likelihood, the hands' colour term alone); the weights stay exact either way.
        bank_size: poses in the bank: half the points of the mean trajectories
            (evenly subsampled), half spread over the training poses' range (in the
            free mode when ``free_mode``).
        anneal_layers: annealed search layers before the frame's final weighting
            (Deutscher's annealed particle filter, as bodytrack runs it): each layer
            weights the particle-arms by the likelihood raised to a small power,
            resamples them and diffuses their angles by a share of the cloud's
            spread, so a fast arm is found by a coarse-to-fine search; the tracker
            then resamples every frame. 0 disables.
        anneal_survival: each layer's power is chosen so that the weights keep this
            effective share of the particles (Deutscher's survival rate ``alpha``).
        anneal_spread: a layer's diffusion std per joint, as a share of the weighted
            particle std of that joint (the search narrows layer by layer).
        anneal_min_std: radians, the smallest diffusion std per joint.
    """

    pull: float = 0.2
    dynamics_weight: float = 0.3
    noise_scale: float = 1.0
    min_noise_std: float = 0.02
    speed_walk_std: float = 0.1
    min_speed: float = 0.2
    max_speed: float = 4.0
    init_std: float = 0.02
    init_temperature: float = 0.15
    entry_window: float = 0.0
    free_fraction: float = 0.0
    free_std: float = 0.05
    resync_distance: float = 0.0
    jump_fraction: float = 0.01
    relocate_fraction: float = 0.05
    jump_prior: float | None = None
    free_mode: bool = False
    free_enter: float = 0.02
    free_leave: float = 0.1
    free_velocity_std: float = 0.05
    free_position_std: float = 0.02
    free_from_model: bool = True
    gradient_steps: int = 0
    gradient_clip: float = 1.5
    image_jump_fraction: float = 0.0
    image_jump_prior: float = 0.01
    bank_size: int = 256
    image_proposal: str = "likelihood"
    anneal_layers: int = 0
    anneal_survival: float = 0.5
    anneal_spread: float = 0.5
    anneal_min_std: float = 0.01

    @classmethod
    def paper(cls) -> MixtureConfig:
        """The paper's pure mixture: no free mode, no jumps, no relocation.

        Particles stay on the primitives and change primitive only at a primitive's end.
        """
        return cls(free_mode=False, jump_fraction=0.0, relocate_fraction=0.0)

    @classmethod
    def free_only(cls) -> MixtureConfig:
        """Every arm in the free mode: constant velocity with the model's learned noise."""
        return cls(free_mode=True, free_enter=1.0, free_leave=0.0, jump_fraction=0.0,
                   relocate_fraction=0.0)

    @classmethod
    def image_search(cls) -> MixtureConfig:
        """The free mode plus image-driven re-draws (10% of arms, a 128-pose bank).

        Each frame a tenth of the arms is re-drawn among the bank's poses by the frame's
        likelihood, with exact importance factors. With the hands' colour term this
        finds a fast or lost arm in one frame where the likelihood tells the hands from
        everything else: on the real dance video
        (clicked first frame) 17.7% of frames over 15% of the arm against 30.7% for the
        default, on the rendered tuning world 10.1% lost against 18.0%; but where the
        clothes have hand-like colours or the light drifts it follows the wrong blob
        (held-out rendered worlds 15.0% of the arm against 14.7%; synthetic ballet 5.0%
        against 3.0%), and it costs about 0.75x the speed. Not the default;
        ``torchballet track --search image``. See ``docs/results/tracking.md``.

        Returns:
            the preset.
        """
        return cls(free_mode=True, image_jump_fraction=0.1, bank_size=128)

    def with_free_mode(self, stats: FreeModeStats) -> MixtureConfig:
        """A copy whose free mode uses switching rates and noise estimated from data.

        Args:
            stats: from :func:`torchballet.learn.free_mode.estimate_free_mode`.

        Returns:
            the new configuration (``free_mode=True``).
        """
        return dataclasses.replace(
            self,
            free_mode=True,
            free_enter=stats.enter,
            free_leave=stats.leave,
            free_velocity_std=stats.velocity_std,
            free_position_std=stats.position_std,
        )

    @classmethod
    def for_mocap(cls) -> MixtureConfig:
        """Settings for filtering noisy joint-angle mocap (``AngleLikelihood``).

        Real dance instances deviate from the learned means and move fast for 30 fps
        (0.16-0.25 rad per joint and frame at the 90th percentile), so: no pull
        towards the mean trajectory, 30% of particle-arms random-walking 0.2 rad per
        frame, 10% relocated each frame, 3% jumps, and the free mode (with the model's
        rates) on, as it was when ``torchballet clean`` and the smoothing study were
        measured. Chosen on CMU 05_07 only (see ``scripts/eval_track.py --skip-video``;
        05_08 and 86_01 are held out).

        Returns:
            the preset.
        """
        return cls(
            free_mode=True,
            pull=0.0,
            min_noise_std=0.05,
            speed_walk_std=0.05,
            free_fraction=0.3,
            free_std=0.2,
            relocate_fraction=0.1,
            jump_fraction=0.03,
        )

    def __post_init__(self) -> None:
        for name in (
            "pull",
            "dynamics_weight",
            "entry_window",
            "free_fraction",
            "jump_fraction",
            "relocate_fraction",
            "free_enter",
            "free_leave",
        ):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"MixtureConfig.{name} must be in [0, 1], got {v}")
        for name in (
            "noise_scale",
            "min_noise_std",
            "speed_walk_std",
            "init_std",
            "free_std",
            "resync_distance",
            "free_velocity_std",
            "free_position_std",
        ):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"MixtureConfig.{name} must be >= 0 and finite, got {v}")
        if not 0 < self.min_speed < self.max_speed:
            raise ConfigError(
                f"MixtureConfig needs 0 < min_speed < max_speed, got {self.min_speed}, "
                f"{self.max_speed}"
            )
        if not 0.0 <= self.image_jump_fraction < 1.0 or not 0.0 < self.image_jump_prior < 1.0:
            raise ConfigError(
                "MixtureConfig needs image_jump_fraction in [0, 1) and image_jump_prior in "
                f"(0, 1), got {self.image_jump_fraction}, {self.image_jump_prior}"
            )
        if self.anneal_layers < 0 or not 0.0 < self.anneal_survival < 1.0:
            raise ConfigError(
                "MixtureConfig needs anneal_layers >= 0 and anneal_survival in (0, 1), got "
                f"{self.anneal_layers}, {self.anneal_survival}"
            )
        if not (self.anneal_spread >= 0 and self.anneal_min_std >= 0):
            raise ConfigError(
                "MixtureConfig needs anneal_spread >= 0 and anneal_min_std >= 0, got "
                f"{self.anneal_spread}, {self.anneal_min_std}"
            )
        if self.image_proposal not in ("likelihood", "cheap"):
            raise ConfigError(
                f"MixtureConfig.image_proposal must be 'likelihood' or 'cheap', got "
                f"{self.image_proposal!r}"
            )
        if self.bank_size < 2:
            raise ConfigError(f"MixtureConfig.bank_size must be >= 2, got {self.bank_size}")
        if self.gradient_steps < 0 or not self.gradient_clip > 0:
            raise ConfigError(
                "MixtureConfig needs gradient_steps >= 0 and gradient_clip > 0, got "
                f"{self.gradient_steps}, {self.gradient_clip}"
            )
        if self.jump_prior is not None and not 0.0 < self.jump_prior <= 1.0:
            raise ConfigError(
                f"MixtureConfig.jump_prior must be in (0, 1] or None, got {self.jump_prior}"
            )
        if not self.init_temperature > 0:
            raise ConfigError(
                f"MixtureConfig.init_temperature must be > 0, got {self.init_temperature}"
            )
