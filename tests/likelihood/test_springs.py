import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.springs import (
    explained_by_lines,
    line_log_support,
    spring_force,
    spring_support,
)

LINE = torch.tensor([[10.0, 20.0], [50.0, 20.0]], dtype=torch.float64)


def seg(x1, y1, x2, y2):
    return torch.tensor([[x1, y1, x2, y2]], dtype=torch.float64)


def test_smoke():
    sp = spring_force(torch.zeros(3, 5, 2, 2), torch.rand(3, 1, 7, 4))
    assert sp.force.shape == (3, 5, 7)
    assert spring_support(sp).shape == (3, 5)


def test_exception():
    with pytest.raises(ShapeError):
        spring_force(torch.zeros(5, 3), torch.zeros(4, 4))
    with pytest.raises(ConfigError):
        spring_support(spring_force(LINE, seg(0, 0, 1, 1)), sigma=0.0)
    with pytest.raises(ShapeError):
        line_log_support(torch.zeros(2, 3, 2, 2), torch.zeros(1, 4, 4), torch.ones(1, 4))


def test_segment_on_line_zero_force_full_support():
    sp = spring_force(LINE, seg(10, 20, 50, 20))
    assert float(sp.force) == 0.0
    assert float(sp.orientation) == pytest.approx(1.0)
    support = spring_support(sp)
    assert float(support) == pytest.approx(40 / 41)  # overlap / (length + 1)
    # reversed end points: same
    assert float(spring_support(spring_force(LINE, seg(50, 20, 10, 20)))) == pytest.approx(40 / 41)


def test_force_is_sum_of_end_distances():
    sp = spring_force(LINE, seg(15, 23, 45, 18))
    assert float(sp.force) == pytest.approx(3.0 + 2.0)


def test_far_segment_vanishes():
    near = spring_support(spring_force(LINE, seg(10, 22, 50, 22)))
    far = spring_support(spring_force(LINE, seg(10, 120, 50, 120)))
    assert float(far) < 1e-12
    assert float(near) > 0.2
    # monotone decay with distance
    vals = [
        float(spring_support(spring_force(LINE, seg(10, 20 + d, 50, 20 + d)))) for d in range(6)
    ]
    assert all(a > b for a, b in zip(vals, vals[1:]))


def test_no_overlap_no_support():
    # collinear but beyond the line's extent
    sp = spring_force(LINE, seg(60, 20, 90, 20))
    assert float(sp.force) == 0.0
    assert float(spring_support(sp)) == 0.0


def test_orientation_mismatch_counts_less():
    centre = 30.0
    aligned = spring_support(spring_force(LINE, seg(20, 20, 40, 20)))
    ang = math.radians(30)
    dx, dy = 10 * math.cos(ang), 10 * math.sin(ang)
    tilted = spring_support(spring_force(LINE, seg(centre - dx, 20 - dy, centre + dx, 20 + dy)))
    # a perpendicular segment crossing the line gets nothing
    perp = spring_support(spring_force(LINE, seg(30, 15, 30, 25)))
    assert float(aligned) > float(tilted) > float(perp)
    assert float(perp) == pytest.approx(0.0, abs=1e-12)


def test_fast_path_matches_reference(seed):
    g = torch.Generator().manual_seed(seed)
    lines = torch.rand(2, 40, 2, 2, generator=g, dtype=torch.float64) * 60 + 20
    segments = torch.rand(2, 50, 4, generator=g, dtype=torch.float64) * 300
    weight = (torch.rand(2, 50, generator=g) > 0.2).double()
    sp = spring_force(lines, segments[:, None])
    ref = torch.log(spring_support(sp, weight=weight[:, None]) + 1e-2)
    exact = line_log_support(lines, segments, weight, prune_sigmas=None)
    torch.testing.assert_close(exact, ref)
    pruned = line_log_support(lines, segments, weight, prune_sigmas=8.0)
    # pruning drops only contributions below exp(-8) each
    assert float((pruned - ref).abs().max()) < 50 * math.exp(-8.0) / 1e-2


def test_fast_path_no_segments_floor():
    lines = torch.rand(1, 3, 2, 2, dtype=torch.float64, requires_grad=True)
    empty = torch.zeros(1, 4, 4, dtype=torch.float64)
    out = line_log_support(lines, empty, torch.zeros(1, 4), eps=0.01)
    torch.testing.assert_close(out, torch.full((1, 3), math.log(0.01), dtype=torch.float64))
    out.sum().backward()
    assert lines.grad is not None


def test_gradcheck():
    lines = torch.tensor(
        [[[[10.0, 20.0], [50.0, 21.0]], [[12.0, 30.0], [40.0, 45.0]]]],
        dtype=torch.float64,
        requires_grad=True,
    )
    segments = torch.tensor(
        [[[11.0, 22.0, 45.0, 19.0], [15.0, 33.0, 38.0, 44.0], [0, 0, 5, 90]]], dtype=torch.float64
    )
    w = torch.ones(1, 3, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda x: line_log_support(x, segments, w), (lines,))


def test_explained_by_lines():
    torso = torch.tensor([[[0.0, 0.0], [0.0, 100.0]]])
    segs = torch.tensor([[[0.0, 10.0, 0.0, 60.0], [40.0, 10.0, 40.0, 60.0]]])
    e = explained_by_lines(segs, torso)
    assert float(e[0, 0]) == pytest.approx(1.0)
    assert float(e[0, 1]) < 1e-6
