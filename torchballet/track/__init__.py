"""Tracking: resampling schemes, particle dynamics, the batched filter, the Tracker."""

from torchballet.track.dynamics import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    ConstantVelocityState,
    MixtureConfig,
    MixtureDynamics,
    MixtureState,
)
from torchballet.track.filter import (
    MeasurementModel,
    StepResult,
    arm_factored_step,
    condensation_step,
    gather_particles,
    gather_particles_per_arm,
    reweight,
)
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
    "MixtureDynamics",
    "MixtureConfig",
    "MixtureState",
    "ConstantVelocityDynamics",
    "ConstantVelocityConfig",
    "ConstantVelocityState",
    "MeasurementModel",
    "StepResult",
    "condensation_step",
    "arm_factored_step",
    "gather_particles_per_arm",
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
