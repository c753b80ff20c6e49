import pytest
import torch

from tests.learn.test_model import _sequence, make_model
from torchballet.errors import ShapeError, ValueRangeError
from torchballet.learn.segment import segment_sequence


def test_segment_recovers_boundaries(seed):
    m = make_model()
    x, truth = _sequence(seed)
    segs = m.segment(x)
    assert segs[0][0] == 0 and segs[-1][1] == x.shape[0]
    assert [k for *_, k in segs] == [k for *_, k in truth]
    assert all(abs(a[0] - b[0]) <= 3 for a, b in zip(segs, truth))


def test_segment_exceptions():
    m = make_model()
    with pytest.raises(ShapeError):
        m.segment(torch.zeros(50, 3))
    x = torch.zeros(50, 4)
    x[7, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 7"):
        m.segment(x)
    with pytest.raises(ValueRangeError, match="cannot be segmented"):
        m.segment(torch.zeros(5, 4))


def test_segment_sequence_is_the_model_method(seed):
    m = make_model()
    x, _ = _sequence(seed)
    got = segment_sequence(
        x,
        [p.mean for p in m.primitives],
        [p.duration_bounds() for p in m.primitives],
        m.transitions,
        m.initial,
        noise_var=m.noise_var,
        segment_penalty=m.segment_penalty,
    )
    assert got == m.segment(x)
