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

from torchballet.evaluate import metrics
from torchballet.evaluate.metrics import *  # noqa: F403 (the names of metrics.__all__)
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
__all__ += metrics.__all__
