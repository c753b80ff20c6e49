"""Shared fixtures of the initialisation tests: a small learned model of ballet poses."""

from __future__ import annotations

import pytest
import torch

from torchballet.data.synthetic import POSE_NAMES, STANDARD_POSES
from torchballet.learn.model import MotionModel, Primitive


def _move(a: torch.Tensor, b: torch.Tensor, n: int = 8) -> torch.Tensor:
    t = torch.linspace(0, 1, n).unsqueeze(1)
    return a + t * (b - a)


@pytest.fixture(scope="module")
def ballet_model() -> MotionModel:
    """Static primitives at the standard poses and moves between them."""
    eye = torch.eye(4)
    prims = [Primitive(f"static:{n}", "static", STANDARD_POSES[n].expand(3, 4).clone(), eye,
                       torch.zeros(4), 0.01 * eye, 10.0, 2.0) for n in POSE_NAMES]
    for a, b in zip(POSE_NAMES, POSE_NAMES[1:]):
        m = _move(STANDARD_POSES[a], STANDARD_POSES[b])
        prims.append(Primitive(f"move:{a}->{b}", "dynamic", m, eye, m[1] - m[0], 0.01 * eye,
                               8.0, 1.0))
    k = len(prims)
    return MotionModel(prims, torch.full((k, k), 1.0 / k), torch.full((k,), 1.0 / k), fps=25.0)
