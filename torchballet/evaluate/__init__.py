"""Evaluation: metrics, tracker presets, rendering worlds and studies that return plain dicts.

* :mod:`~torchballet.evaluate.metrics`: keypoint error, the lost-frame rule (one arm
  length), confidence detection and ROC;
* :mod:`~torchballet.evaluate.segmentation`: boundary precision/recall/F1, frame accuracy;
* :mod:`~torchballet.evaluate.presets`: named tracker configurations (a registry);
* :mod:`~torchballet.evaluate.worlds`: the picture styles a study tunes on and reports on;
* studies: :mod:`~torchballet.evaluate.tracking` (worlds x motions x views x presets x
  seeds), :mod:`~torchballet.evaluate.mocap` (noisy, gappy mocap),
  :mod:`~torchballet.evaluate.learning`, :mod:`~torchballet.evaluate.words`,
  :mod:`~torchballet.evaluate.likelihood_peak`; ``scripts/`` are thin shells over them.
"""

from torchballet.evaluate.metrics import (
    LOST_FRACTION,
    arm_length_cm,
    arm_length_px,
    confidence_roc,
    detection_rates,
    joint_errors_cm,
    keypoint_errors,
    lost_frames,
    lost_share,
    tracking_scores,
)
from torchballet.evaluate.presets import (
    PRESETS,
    TrackerPreset,
    build_tracker,
    get_preset,
    register,
)
from torchballet.evaluate.segmentation import boundary_scores, frame_accuracy
from torchballet.evaluate.tracking import cmu_motions, synthetic_motions, world_study
from torchballet.evaluate.worlds import TUNING_WORLD, WORLDS, World, get_world, render_world

__all__ = [
    "LOST_FRACTION",
    "arm_length_px",
    "arm_length_cm",
    "keypoint_errors",
    "joint_errors_cm",
    "lost_frames",
    "lost_share",
    "tracking_scores",
    "detection_rates",
    "confidence_roc",
    "boundary_scores",
    "frame_accuracy",
    "PRESETS",
    "TrackerPreset",
    "register",
    "get_preset",
    "build_tracker",
    "WORLDS",
    "World",
    "TUNING_WORLD",
    "get_world",
    "render_world",
    "world_study",
    "synthetic_motions",
    "cmu_motions",
]
