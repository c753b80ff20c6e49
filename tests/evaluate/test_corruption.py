from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.evaluate.corruption import CONDITIONS, Condition, corrupt, gap_mask, hash_seed


def test_gap_mask_cardinality_and_ends(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    m = gap_mask(200, 5, 15, 0.3, g)
    assert m.shape == (200,) and m.dtype == torch.bool
    assert not m[0] and not m[-1]
    assert 0.3 <= float(m.float().mean()) < 0.3 + 15 / 200
    edges = torch.diff(torch.cat([torch.zeros(1), m.float(), torch.zeros(1)]))
    lengths = (edges == -1).nonzero().flatten() - (edges == 1).nonzero().flatten()
    assert int(lengths.min()) >= 5  # gaps may merge into longer ones, never shorter


def test_gap_mask_exception() -> None:
    with pytest.raises(ConfigError):
        gap_mask(10, 5, 15, 0.3, torch.Generator())
    with pytest.raises(ConfigError):
        Condition("x", 6.0, 5, 3)


def test_corrupt_noise_and_missing(seed: int) -> None:
    truth = torch.zeros(400, 2, 4)
    obs, miss = corrupt(truth, Condition("c", 6.0, 2, 4), torch.Generator().manual_seed(seed))
    assert torch.isnan(obs[miss]).all() and not torch.isnan(obs[~miss]).any()
    std = float(obs[~miss].std())
    assert abs(std - math.radians(6.0)) < 0.1 * math.radians(6.0)


def test_hash_seed_is_stable() -> None:
    assert hash_seed("05_02", 1, 0) == (502 * 1000 + 1) * 1000
    assert (
        len({hash_seed(t, c, r) for t in ("05_02", "86_01") for c in (0, 1) for r in (0, 1)}) == 8
    )


def test_conditions_cover_the_issue_setting_and_a_second_long_gaps() -> None:
    assert CONDITIONS[0] == Condition("6deg_gaps5-15", 6.0, 5, 15, 0.3)
    assert max(c.gap_max for c in CONDITIONS) == 25  # one second at 25 fps
