"""Shared cases of the smoother tests: a two-primitive model, smooth truths, corruption."""

from __future__ import annotations

import math

import torch

from tests.toy_models import up_down_model as toy_up_down_model
from torchballet.learn.model import MotionModel
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import ConstantVelocityConfig, ConstantVelocityDynamics, Tracker

FPS = 25.0
CV = ConstantVelocityConfig(position_std=0.05, velocity_std=0.02)


def up_down_model() -> MotionModel:
    return toy_up_down_model(FPS)


def smooth_truth(n_frames: int, seed: int) -> torch.Tensor:
    """Slow random sinusoids per arm and joint, radians (T, 2, 4)."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(n_frames, dtype=torch.float32).view(-1, 1, 1) / FPS
    freq = 0.3 + 0.5 * torch.rand(1, 2, 4, generator=g)
    phase = 2 * math.pi * torch.rand(1, 2, 4, generator=g)
    return 0.6 * torch.sin(2 * math.pi * freq * t + phase)


def corrupt(truth: torch.Tensor, std: float, seed: int, gaps: list[tuple[int, int]]):
    g = torch.Generator().manual_seed(100 + seed)
    obs = truth + std * torch.randn(truth.shape, generator=g)
    miss = torch.zeros(truth.shape[0], dtype=torch.bool)
    for s, e in gaps:
        miss[s:e] = True
    obs[miss] = math.nan
    return obs, miss


def run_cv(obs: torch.Tensor, std: float, n_particles: int = 128, factor_arms: bool = True):
    dyn = ConstantVelocityDynamics(CV)
    tracker = Tracker(
        up_down_model(),
        AngleLikelihood(std),
        n_particles=n_particles,
        dynamics=dyn,
        seed=0,
        factor_arms=factor_arms,
    )
    return tracker.track(obs, obs[0], keep_history=True), dyn
