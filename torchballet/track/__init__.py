"""Tracking: the contracts, resampling schemes, particle dynamics, the filter, the Tracker.

The first-frame initialisation lives in :mod:`torchballet.initialize` (it reads the
image likelihood, which the tracker knows only through
:class:`~torchballet.track.contracts.MeasurementModel`); its names (``initialize``,
``Initialization``, ``InitConfig``, ...) are also reachable here, imported on first
use, so importing :mod:`torchballet.track` imports neither the likelihood nor the
initialisation.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from torchballet.track.constant_velocity import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    ConstantVelocityState,
)
from torchballet.track.contracts import DynamicsModel, MeasurementModel
from torchballet.track.filter import StepResult, condensation_step, gather_particles, reweight
from torchballet.track.mixture import MixtureConfig, MixtureDynamics, MixtureState
from torchballet.track.resampling import (
    RESAMPLERS,
    effective_sample_size,
    get_resampler,
    multinomial,
    resample_if_needed,
    residual,
    stratified,
    systematic,
)
from torchballet.track.tracker import Tracker, TrackResult, segments_from_probs

if TYPE_CHECKING:  # for type checkers only: at run time the names come from __getattr__
    from torchballet.initialize import (
        InitConfig,
        Initialization,
        candidate_poses,
        foreground_logit,
        initialize,
        initialize_from_keypoints,
    )

#: Names of :mod:`torchballet.initialize` reachable from here, imported on first use.
_INITIALIZE_NAMES = (
    "initialize",
    "initialize_from_keypoints",
    "Initialization",
    "InitConfig",
    "candidate_poses",
    "foreground_logit",
)

__all__ = [
    "Tracker",
    "TrackResult",
    "segments_from_probs",
    "MeasurementModel",
    "DynamicsModel",
    "MixtureDynamics",
    "MixtureConfig",
    "MixtureState",
    "ConstantVelocityDynamics",
    "ConstantVelocityConfig",
    "ConstantVelocityState",
    "StepResult",
    "condensation_step",
    "gather_particles",
    "reweight",
    "RESAMPLERS",
    "get_resampler",
    "systematic",
    "stratified",
    "multinomial",
    "residual",
    "effective_sample_size",
    "resample_if_needed",
    # the initialisation (torchballet.initialize), imported on first use
    "initialize",
    "initialize_from_keypoints",
    "Initialization",
    "InitConfig",
    "candidate_poses",
    "foreground_logit",
]


def __getattr__(name: str) -> Any:
    """The initialisation's names (:data:`_INITIALIZE_NAMES`), imported on first use."""
    if name in _INITIALIZE_NAMES:
        return getattr(importlib.import_module("torchballet.initialize"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
