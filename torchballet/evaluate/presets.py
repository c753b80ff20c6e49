"""Named tracker configurations: a registry, like :data:`~torchballet.track.RESAMPLERS`.

A :class:`TrackerPreset` is everything that tells one tracker variant from another:
the dynamics (a name the :class:`~torchballet.track.Tracker` knows, or a factory of
a :class:`~torchballet.track.DynamicsModel`), its configuration, overrides of the
image likelihood's configuration, and extra ``Tracker`` keyword arguments. The demo,
the CLI, the studies and the scripts all build their trackers with
:func:`build_tracker`, so a variant is defined once.

Adding a variant is one :func:`register` call::

    register(TrackerPreset(
        "mixture_gradient", "mixture",
        tracker_options={"refine_steps": 3},
        description="the mixture with 3 gradient steps on the log-likelihood",
    ))
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from torchballet._checks import lookup
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
from torchballet.track import (
    ConstantVelocityConfig,
    DynamicsModel,
    MeasurementModel,
    MixtureConfig,
    Tracker,
)

__all__ = ["TrackerPreset", "PRESETS", "register", "get_preset", "build_tracker"]

#: Builds a dynamics model from the learned model (for dynamics the Tracker has no name for).
DynamicsFactory = Callable[[MotionModel], DynamicsModel[Any]]
#: Builds a measurement model from body, camera and the (overridden) image configuration.
LikelihoodFactory = Callable[[ArmBody, Camera, ImageLikelihoodConfig], MeasurementModel]


@dataclass(frozen=True)
class TrackerPreset:
    """One named tracker variant.

    Attributes:
        name: the registry key.
        dynamics: ``"mixture"`` or ``"constant_velocity"`` (the Tracker's own), or a
            factory ``model -> DynamicsModel``.
        mixture: the :class:`~torchballet.track.MixtureConfig` (``None``: defaults).
        constant_velocity: the :class:`~torchballet.track.ConstantVelocityConfig`
            (``None``: defaults).
        likelihood: overrides of :class:`~torchballet.likelihood.ImageLikelihoodConfig`
            fields, e.g. ``{"distortion": False}``; used only for video.
        likelihood_factory: builds the measurement model for video from body, camera
            and the overridden configuration; ``None`` is
            :class:`~torchballet.likelihood.ImageLikelihood`.
        tracker_options: further keyword arguments of ``Tracker`` (``resampling``,
            ``ess_threshold``, ``factor_arms``, ...).
        description: one line for tables and ``--help``.
    """

    name: str
    dynamics: str | DynamicsFactory
    mixture: MixtureConfig | None = None
    constant_velocity: ConstantVelocityConfig | None = None
    likelihood: Mapping[str, Any] = field(default_factory=dict)
    likelihood_factory: LikelihoodFactory | None = None
    tracker_options: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""

    def image_config(self) -> ImageLikelihoodConfig:
        """The image likelihood's configuration with this preset's overrides.

        Raises:
            ConfigError: when an override names no field of ``ImageLikelihoodConfig``.
        """
        try:
            return ImageLikelihoodConfig(**dict(self.likelihood))
        except TypeError as exc:
            raise ConfigError(f"preset {self.name!r}: bad likelihood override: {exc}") from exc


#: name -> preset. Extend with :func:`register`.
PRESETS: dict[str, TrackerPreset] = {}


def register(preset: TrackerPreset) -> TrackerPreset:
    """Add ``preset`` to :data:`PRESETS` under its name.

    Raises:
        ConfigError: when the name is taken.
    """
    if preset.name in PRESETS:
        raise ConfigError(f"a tracker preset named {preset.name!r} exists already")
    PRESETS[preset.name] = preset
    return preset


register(TrackerPreset("mixture", "mixture", description="the learned mixture, defaults"))
register(
    TrackerPreset(
        "mixture_paper",
        "mixture",
        mixture=MixtureConfig.paper(),
        description="the paper's mixture: no free mode, branches only at a primitive's end",
    )
)
register(
    TrackerPreset(
        "mixture_no_free",
        "mixture",
        mixture=MixtureConfig(free_mode=False),
        description="no free mode, jumps and relocation (the default again since session 5)",
    )
)
register(
    TrackerPreset(
        "mixture_free",
        "mixture",
        mixture=MixtureConfig(free_mode=True),
        description="the mixture with the generic free mode (rates and noise from the model)",
    )
)
register(
    TrackerPreset(
        "mixture_no_hands",
        "mixture",
        likelihood={"hand_weight": 0.0},
        description="the mixture without the hands' colour term (the default before session 6)",
    )
)
register(
    TrackerPreset(
        "constant_velocity_no_hands",
        "constant_velocity",
        likelihood={"hand_weight": 0.0},
        description="constant velocity without the hands' colour term",
    )
)
register(
    TrackerPreset(
        "mixture_no_distortion",
        "mixture",
        likelihood={"distortion": False},
        description="the mixture without the distortion factor in the likelihood",
    )
)
register(
    TrackerPreset(
        "constant_velocity", "constant_velocity", description="generic constant velocity"
    )
)
register(
    TrackerPreset(
        "mocap",
        "mixture",
        mixture=MixtureConfig.for_mocap(),
        description="MixtureConfig.for_mocap(): no pull, 30% free random walk (chosen on 05_07)",
    )
)
register(
    TrackerPreset(
        "random_walk",
        "constant_velocity",
        constant_velocity=ConstantVelocityConfig(position_std=0.2, velocity_std=0.0, damping=0.0),
        description="a plain random walk of 0.2 rad per frame",
    )
)


def get_preset(name: str | TrackerPreset) -> TrackerPreset:
    """The preset called ``name`` (a preset passes through).

    Raises:
        ConfigError: for an unknown name; the message lists the valid ones.
    """
    return lookup(PRESETS, name, "tracker preset", "presets", TrackerPreset)


def build_tracker(
    preset_name: str | TrackerPreset,
    model: MotionModel,
    likelihood_or_body_camera: MeasurementModel | tuple[ArmBody, Camera],
    n_particles: int = 512,
    seed: int = 0,
) -> Tracker:
    """A :class:`~torchballet.track.Tracker` configured by a preset.

    Args:
        preset_name: a name in :data:`PRESETS` or a :class:`TrackerPreset`.
        model: the learned motion model.
        likelihood_or_body_camera: a ready measurement model (e.g. ``AngleLikelihood``
            for mocap; the preset's likelihood overrides must then be empty), or
            ``(body, camera)`` to build the preset's image likelihood.
        n_particles: ``P``.
        seed: the tracker's seed.

    Returns:
        the tracker (nothing computed yet).

    Raises:
        ConfigError: unknown preset, bad overrides, or image overrides given with a
            ready measurement model.

    Example:
        >>> import torch
        >>> from torchballet.likelihood.angles import AngleLikelihood
        >>> from torchballet.learn.model import MotionModel, Primitive
        >>> prim = Primitive("a", "dynamic", torch.zeros(5, 4), torch.eye(4),
        ...                  torch.zeros(4), 0.01 * torch.eye(4), 5.0, 1.0)
        >>> model = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=30.0)
        >>> build_tracker("constant_velocity", model, AngleLikelihood(0.1), 16)
        Tracker(likelihood=AngleLikelihood, dynamics='constant_velocity', ...)
    """
    preset = get_preset(preset_name)
    if isinstance(likelihood_or_body_camera, MeasurementModel):
        if preset.likelihood or preset.likelihood_factory is not None:
            raise ConfigError(
                f"preset {preset.name!r} configures the image likelihood; pass (body, camera) "
                "instead of a ready measurement model"
            )
        lik = likelihood_or_body_camera
    else:
        try:
            body, camera = likelihood_or_body_camera
        except (TypeError, ValueError):
            raise ConfigError(
                "likelihood_or_body_camera must be a MeasurementModel or a (body, camera) "
                f"pair, got {type(likelihood_or_body_camera).__name__}"
            ) from None
        cfg = preset.image_config()
        make = preset.likelihood_factory
        lik = make(body, camera, cfg) if make is not None else ImageLikelihood(body, camera, cfg)
    dynamics = preset.dynamics if isinstance(preset.dynamics, str) else preset.dynamics(model)
    return Tracker(
        model,
        lik,
        n_particles=n_particles,
        dynamics=dynamics,
        seed=seed,
        mixture_config=preset.mixture,
        cv_config=preset.constant_velocity,
        **dict(preset.tracker_options),
    )
register(
    TrackerPreset(
        "free_only",
        "mixture",
        mixture=MixtureConfig.free_only(),
        description="every arm in the free mode: constant velocity with the model's noise",
    )
)
register(
    TrackerPreset(
        "mixture_gradient",
        "mixture",
        mixture=MixtureConfig(free_mode=True, gradient_steps=2),
        description="mixture_free with 2 clipped gradient steps on free arms' proposals",
    )
)
register(
    TrackerPreset(
        "mixture_image",
        "mixture",
        mixture=MixtureConfig(free_mode=True, image_jump_fraction=0.1),
        description="mixture_free with 10% image-driven re-draws from the pose bank",
    )
)
register(
    TrackerPreset(
        "mixture_image128",
        "mixture",
        mixture=MixtureConfig.image_search(),
        description="MixtureConfig.image_search(): mixture_image with a 128-pose bank",
    )
)
register(
    TrackerPreset(
        "mixture_image_hands",
        "mixture",
        mixture=MixtureConfig(free_mode=True, image_jump_fraction=0.1, bank_size=256,
                              image_proposal="cheap"),
        description="mixture_image drawn by the hands' colour alone (the cheap proposal)",
    )
)
register(
    TrackerPreset(
        "mixture_image_gradient",
        "mixture",
        mixture=MixtureConfig(free_mode=True, image_jump_fraction=0.1, gradient_steps=2),
        description="image-driven re-draws and gradient drift of free arms",
    )
)
register(
    TrackerPreset(
        "mixture_anneal",
        "mixture",
        mixture=MixtureConfig(free_mode=True, anneal_layers=3),
        description="mixture_free with 3 annealed search layers per frame (bodytrack's APF)",
    )
)
