import math

import pytest
import torch

from torchballet.errors import ParseError, ShapeError, ValueRangeError
from torchballet.learn import MotionModel, Primitive


def _ramp(a, b, n):
    u = (0.5 - 0.5 * torch.cos(math.pi * torch.linspace(0, 1, n))).unsqueeze(1)
    return a * (1 - u) + b * u


def make_model() -> MotionModel:
    p0 = torch.tensor([0.0, 0.0, 0.0, 0.0])
    p1 = torch.tensor([1.0, 0.6, -0.4, 1.2])
    eye = torch.eye(4)
    prims = [
        Primitive(
            "move:0->1",
            "dynamic",
            _ramp(p0, p1, 20),
            eye,
            torch.zeros(4),
            0.01 * eye,
            20.0,
            2.0,
            0.1,
            12,
            30,
        ),
        Primitive(
            "move:1->0",
            "dynamic",
            _ramp(p1, p0, 20),
            eye,
            torch.zeros(4),
            0.01 * eye,
            20.0,
            2.0,
            0.1,
            12,
            30,
        ),
        Primitive(
            "static:a",
            "static",
            p0.expand(15, 4).clone(),
            0.9 * eye,
            0.1 * p0,
            0.01 * eye,
            15.0,
            3.0,
            0.1,
            8,
            30,
        ),
        Primitive(
            "static:b",
            "static",
            p1.expand(15, 4).clone(),
            0.9 * eye,
            0.1 * p1,
            0.01 * eye,
            15.0,
            3.0,
            0.1,
            8,
            30,
        ),
    ]
    trans = torch.tensor(
        [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
    )
    return MotionModel(
        primitives=prims,
        transitions=trans,
        initial=torch.tensor([0.0, 0.0, 1.0, 0.0]),
        fps=25.0,
        segments=[[(0, 15, 2), (15, 35, 0)]],
        symbol_centers=torch.zeros(3, 4),
        vocabulary=["ab", "c"],
        sentences=["abc"],
        energies=[3.0, 2.0],
        noise_var=1e-3,
    )


def _sequence(seed):
    """hold a (17) move (22) hold b (12) move (18) hold a (14), noisy."""
    m = make_model()
    g = torch.Generator().manual_seed(seed)
    p0, p1 = m.primitives[2].mean[0], m.primitives[3].mean[0]
    parts = [
        p0.expand(17, 4),
        _ramp(p0, p1, 22),
        p1.expand(12, 4),
        _ramp(p1, p0, 18),
        p0.expand(14, 4),
    ]
    x = torch.cat(parts) + 0.01 * torch.randn(83, 4, generator=g)
    return x, [(0, 17, 2), (17, 39, 0), (39, 51, 3), (51, 69, 1), (69, 83, 2)]


def test_stacked_cardinality():
    st = make_model().stacked()
    assert st["means"].shape == (4, 20, 4) and st["lengths"].tolist() == [20, 20, 15, 15]
    assert st["is_static"].tolist() == [False, False, True, True]
    assert st["A"].shape == (4, 4, 4) and st["transitions"].shape == (4, 4)


def test_save_load_round_trip_exact(tmp_path):
    m = make_model()
    m.save(tmp_path / "m.pt")
    m2 = MotionModel.load(tmp_path / "m.pt")
    assert (
        m2.vocabulary == m.vocabulary and m2.segments == m.segments and m2.sentences == m.sentences
    )
    assert m2.energies == m.energies and m2.noise_var == m.noise_var and m2.fps == m.fps
    assert torch.equal(m2.transitions, m.transitions) and torch.equal(m2.initial, m.initial)
    assert torch.equal(m2.symbol_centers, m.symbol_centers)
    for a, b in zip(m.primitives, m2.primitives):
        assert (a.name, a.kind, a.duration_mean, a.duration_std, a.speed_std) == (
            b.name,
            b.kind,
            b.duration_mean,
            b.duration_std,
            b.speed_std,
        )
        assert (a.duration_min, a.duration_max) == (b.duration_min, b.duration_max)
        for f in ("mean", "A", "D", "B"):
            assert torch.equal(getattr(a, f), getattr(b, f))
    # weights_only loadable plain data with a version key
    d = torch.load(tmp_path / "m.pt", weights_only=True)
    assert d["version"] == 1 and d["format"] == "torchballet.MotionModel"


def test_load_exceptions(tmp_path):
    with pytest.raises(ParseError, match="no such"):
        MotionModel.load(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file at all")
    with pytest.raises(ParseError, match="bad.pt"):
        MotionModel.load(bad)
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(ParseError, match="not a torchballet"):
        MotionModel.load(tmp_path / "other.pt")
    d = make_model().to_dict()
    d["version"] = 99
    torch.save(d, tmp_path / "v99.pt")
    with pytest.raises(ParseError, match="version"):
        MotionModel.load(tmp_path / "v99.pt")
    d = make_model().to_dict()
    del d["primitives"][0]["mean"]
    torch.save(d, tmp_path / "corrupt.pt")
    with pytest.raises(ParseError, match="corrupt"):
        MotionModel.load(tmp_path / "corrupt.pt")


def test_sample_shape_and_determinism():
    m = make_model()
    a = m.sample(200, torch.Generator().manual_seed(3))
    b = m.sample(200, torch.Generator().manual_seed(3))
    c = m.sample(200, torch.Generator().manual_seed(4))
    assert a.shape == (200, 4) and a.dtype == torch.float32
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert bool(torch.isfinite(a).all())
    # continuous: no jump larger than a few noise steps plus the fastest move step
    assert float((a[1:] - a[:-1]).abs().max()) < 0.3
    # visits both poses
    assert float(a[:, 3].max()) > 1.0 and float(a[:, 3].min()) < 0.2
    with pytest.raises(ValueRangeError):
        m.sample(0)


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


def test_summary_and_repr():
    m = make_model()
    text = m.summary()
    assert "K=4" in text and "static:a" in text and "move:0->1" in text and "vocabulary" in text
    assert "MotionModel(K=4" in repr(m)
