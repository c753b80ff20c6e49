"""The distortion factor for foreshortened limbs (seed paper, section 3.3).

A limb seen nearly end-on shows little of itself, so its measurement says little.
With ``v = 1 - projected length / full length`` per limb, the particle's measurement
``P`` is blended with the mean measurement over the particle set ``P_bar``:
``w = (1 - v) * P + v * P_bar``. ``P_bar`` is the mean in probability space, per
video: ``logsumexp_p log P - log(n_particles)``. Everything stays in log space.
"""

from __future__ import annotations

import math

import torch

from torchballet._checks import check_shape

__all__ = ["distortion_factor", "apply_distortion"]


def distortion_factor(length_ratio: torch.Tensor) -> torch.Tensor:
    """``v = 1 - projected length / full length``, clamped to ``[0, 1]``.

    Args:
        length_ratio: projected / full limb length with shape :math:`(...)`.

    Returns:
        the distortion factor with shape :math:`(...)`.

    Example:
        >>> distortion_factor(torch.tensor([1.0, 0.25, 0.0]))
        tensor([0.0000, 0.7500, 1.0000])
    """
    return (1.0 - length_ratio).clamp(0.0, 1.0)


def apply_distortion(log_measurement: torch.Tensor, length_ratio: torch.Tensor) -> torch.Tensor:
    """Blend each limb's measurement with the particle mean: ``log((1-v) P + v P_bar)``.

    Args:
        log_measurement: per-limb log measurement ``log P`` with shape :math:`(B, P, 4)`
            (any number of limbs in the last dim).
        length_ratio: projected / full length with the same shape.

    Returns:
        ``log w`` with shape :math:`(B, P, 4)`. Rows of ``-inf`` stay ``-inf``
        (never NaN).

    Example:
        >>> lp = torch.log(torch.tensor([[[0.2], [0.6]]]))
        >>> apply_distortion(lp, torch.tensor([[[0.5], [0.5]]])).exp()
        tensor([[[0.3000],
                 [0.5000]]])
    """
    check_shape(log_measurement, (None, None, None), "log_measurement")
    check_shape(length_ratio, tuple(log_measurement.shape), "length_ratio")
    n = log_measurement.shape[1]
    v = distortion_factor(length_ratio.to(log_measurement.dtype))
    mean = torch.logsumexp(log_measurement, dim=1, keepdim=True) - math.log(n)  # (B, 1, 4)
    mean = mean.expand_as(log_measurement)
    top = torch.maximum(log_measurement, mean)
    top = torch.where(torch.isfinite(top), top, torch.zeros_like(top)).detach()
    mixed = (1.0 - v) * torch.exp(log_measurement - top) + v * torch.exp(mean - top)
    return torch.log(mixed) + top
