"""Likelihoods: image edges, texture, distortion factor, and joint-angle observations."""

from torchballet.likelihood.angles import AngleLikelihood, angle_log_likelihood

__all__ = ["AngleLikelihood", "angle_log_likelihood"]
