"""Shared fixtures: location of the real CMU data, seeds."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

# Small tensors dominate the suite: one thread avoids oversubscription on 2 cores.
torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """``$TORCHBALLET_DATA`` or ``../shared/data`` beside the repository."""
    env = os.environ.get("TORCHBALLET_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    """The CMU samples folder; skips the test with a reason when it is absent."""
    d = shared_data_dir() / "cmu"
    if not (d / "05.asf").is_file():
        pytest.skip(f"CMU motion-capture samples not found at {d} (set TORCHBALLET_DATA)")
    return d


@pytest.fixture(params=[0, 1, 2])
def seed(request: pytest.FixtureRequest) -> int:
    """Several seeds: statistical tests must pass for any of them."""
    return int(request.param)
