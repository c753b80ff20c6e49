"""Small models and motions for the evaluation tests (seconds, not minutes)."""

from __future__ import annotations

import pytest
import torch

from torchballet.evaluate.tracking import Motion
from torchballet.learn.model import MotionModel, Primitive

L = 15


def up_down_model() -> MotionModel:
    """Two primitives, up and down, each the reverse of the other."""
    t = torch.linspace(0, 1, L).unsqueeze(1)
    up = torch.cat([0.8 * t, -0.6 * t, 0.4 * t, 1.2 * t], dim=1)
    down = up.flip(0)
    eye = torch.eye(4)
    prims = [
        Primitive("up", "dynamic", up, eye, up[1] - up[0], 0.01 * eye, float(L), 1.0, 0.1),
        Primitive("down", "dynamic", down, eye, down[1] - down[0], 0.01 * eye, float(L), 1.0, 0.1),
    ]
    return MotionModel(
        prims, torch.tensor([[0.0, 1.0], [1.0, 0.0]]), torch.tensor([0.5, 0.5]), fps=30.0
    )


@pytest.fixture(scope="session")
def toy_motion() -> Motion:
    """12 frames following the model's up primitive on both arms, with labels."""
    model = up_down_model()
    angles = model.primitives[0].mean[:12].unsqueeze(1).repeat(1, 2, 1).contiguous()
    labels = (["up"] * 12, ["up"] * 6 + ["down"] * 6)
    return Motion("toy", "synthetic", angles, model, ("up_down_model",), labels)
