"""Learning the structured motion model: symbols, vocabulary, primitives, dynamics."""

from torchballet.learn.estimator import FitConfig, MotionModelEstimator, fit, fit_clips
from torchballet.learn.merge import MergeResult, mdl_alpha, merge_deltas, merge_primitives
from torchballet.learn.model import MotionModel, Primitive, PrimitiveTable, TrainingReport
from torchballet.learn.quantize import SYMBOLS, FCMResult, Symbolization, fuzzy_cmeans, symbolize
from torchballet.learn.vocabulary import (
    Vocabulary,
    description_length,
    is_valid_vocabulary,
    mdl_vocabulary,
)

__all__ = [
    "FitConfig",
    "MotionModel",
    "MotionModelEstimator",
    "Primitive",
    "PrimitiveTable",
    "TrainingReport",
    "fit",
    "fit_clips",
    "mdl_vocabulary",
    "symbolize",
    "SYMBOLS",
    "FCMResult",
    "Symbolization",
    "fuzzy_cmeans",
    "Vocabulary",
    "description_length",
    "is_valid_vocabulary",
    "MergeResult",
    "mdl_alpha",
    "merge_deltas",
    "merge_primitives",
]
