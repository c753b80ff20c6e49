"""Tracking: the contracts, resampling schemes, particle dynamics, the filter, the Tracker."""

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
]
