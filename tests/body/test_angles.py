from __future__ import annotations

import math

import pytest
import torch

import torchballet.likelihood.angles as likelihood_angles
from torchballet.body.angles import euler_alias, wrap_angle
from torchballet.body.kinematics import forward_kinematics
from torchballet.errors import ShapeError


def test_wrap_angle_range_and_identity() -> None:
    x = torch.linspace(-20, 20, 401, dtype=torch.float64)
    w = wrap_angle(x)
    assert bool((w > -math.pi).all()) and bool((w <= math.pi).all())
    k = (x - w) / (2 * math.pi)
    assert torch.allclose(k, k.round(), atol=1e-9)
    assert wrap_angle(torch.tensor(-math.pi, dtype=torch.float64)) == pytest.approx(math.pi)
    assert torch.isnan(wrap_angle(torch.tensor(float("nan"))))


def test_euler_alias_is_the_same_pose(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    angles = 6 * (torch.rand(50, 2, 4, generator=g) - 0.5)
    alias = euler_alias(angles)
    assert torch.allclose(forward_kinematics(angles), forward_kinematics(alias), atol=1e-5)
    # the alias of the alias is the original pose, modulo full turns
    assert wrap_angle(euler_alias(alias) - angles).abs().max() < 1e-5
    assert torch.equal(alias[..., 3], angles[..., 3])  # the elbow has one representation


def test_euler_alias_exception() -> None:
    with pytest.raises(ShapeError, match="angles"):
        euler_alias(torch.zeros(2, 3))


def test_likelihood_re_exports_the_same_functions() -> None:
    assert likelihood_angles.wrap_angle is wrap_angle
    assert likelihood_angles.euler_alias is euler_alias
