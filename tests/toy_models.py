"""Toy motion models shared by the tests (one copy of each)."""

from __future__ import annotations

import torch

from torchballet.learn.model import MotionModel, Primitive

L = 15  # frames per primitive of the up/down model


def up_down_model(fps: float = 30.0) -> MotionModel:
    """Two primitives, up and down, each the reverse of the other, ``L`` frames each."""
    t = torch.linspace(0, 1, L).unsqueeze(1)
    up = torch.cat([0.8 * t, -0.6 * t, 0.4 * t, 1.2 * t], dim=1)
    down = up.flip(0)
    eye = torch.eye(4)
    prims = [
        Primitive("up", "dynamic", up, eye, up[1] - up[0], 0.01 * eye, float(L), 1.0, 0.1),
        Primitive("down", "dynamic", down, eye, down[1] - down[0], 0.01 * eye, float(L), 1.0, 0.1),
    ]
    return MotionModel(
        prims, torch.tensor([[0.0, 1.0], [1.0, 0.0]]), torch.tensor([0.5, 0.5]), fps=fps
    )
