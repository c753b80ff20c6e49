import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn import MotionModel, Primitive
from torchballet.learn.model import PrimitiveTable, TrainingReport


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
        training=TrainingReport(
            segments=[[(0, 15, 2), (15, 35, 0)]],
            sentences=["abc"],
            vocabulary=["ab", "c"],
            symbol_centers=torch.zeros(3, 4),
            energies=[3.0, 2.0],
        ),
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


def test_summary_and_repr():
    m = make_model()
    text = m.summary()
    assert "K=4" in text and "static:a" in text and "move:0->1" in text and "vocabulary" in text
    assert "MotionModel(K=4" in repr(m)


def test_primitive_table_is_stacked():
    m = make_model()
    table = m.primitive_table()
    assert isinstance(table, PrimitiveTable)
    st = m.stacked()
    assert list(st) == list(PrimitiveTable._fields)
    for name in PrimitiveTable._fields:
        assert torch.equal(st[name], getattr(table, name)), name
    # padding repeats the last row of the shorter (static) means
    assert torch.equal(table.means[2, 15:], m.primitives[2].mean[-1].expand(5, 4))
    t64 = m.primitive_table(torch.float64)
    assert t64.means.dtype == torch.float64 and t64.lengths.dtype == torch.long
    assert t64.is_static.dtype == torch.bool


def test_model_is_frozen():
    m = make_model()
    with pytest.raises(AttributeError):
        m.fps = 30.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        m.primitives[0].duration_mean = 3.0  # type: ignore[misc]
    assert isinstance(m.primitives, tuple)
    assert m.segments is m.training.segments and m.vocabulary == ["ab", "c"]


def _prim(**kw):
    eye = torch.eye(4)
    args = dict(
        name="p",
        kind="dynamic",
        mean=torch.zeros(5, 4),
        A=eye,
        D=torch.zeros(4),
        B=0.01 * eye,
        duration_mean=5.0,
        duration_std=1.0,
    )
    args.update(kw)
    return Primitive(**args)


@pytest.mark.parametrize(
    ("kw", "err", "match"),
    [
        ({"kind": "wobbly"}, ConfigError, "kind"),
        ({"name": ""}, ConfigError, "name"),
        ({"mean": torch.zeros(5)}, ShapeError, "mean"),
        ({"A": torch.eye(3)}, ShapeError, "A"),
        ({"D": torch.zeros(5)}, ShapeError, "D"),
        ({"B": torch.zeros(4, 3)}, ShapeError, "B"),
        ({"mean": torch.full((5, 4), float("nan"))}, ValueRangeError, "mean"),
        ({"A": torch.eye(4) * float("inf")}, ValueRangeError, "A"),
        ({"duration_mean": 0.0}, ValueRangeError, "duration_mean"),
        ({"duration_mean": -3.0}, ValueRangeError, "duration_mean"),
        ({"duration_std": -1.0}, ValueRangeError, "duration_std"),
        ({"speed_std": float("nan")}, ValueRangeError, "speed_std"),
        ({"duration_min": -1}, ValueRangeError, "duration_min"),
        ({"duration_min": 9, "duration_max": 4}, ValueRangeError, "duration_min"),
    ],
)
def test_primitive_exception(kw, err, match):
    with pytest.raises(err, match=match):
        _prim(**kw)


@pytest.mark.parametrize(
    ("kw", "err", "match"),
    [
        ({"primitives": []}, ConfigError, "at least one"),
        ({"primitives": ["p"]}, ConfigError, "Primitive"),
        ({"transitions": torch.ones(2, 2) / 2}, ShapeError, "transitions"),
        ({"transitions": torch.tensor([[0.5]])}, ValueRangeError, "row 0"),
        ({"transitions": torch.tensor([[float("nan")]])}, ValueRangeError, "transitions"),
        ({"transitions": torch.tensor([[-1.0]])}, ValueRangeError, "negative"),
        ({"initial": torch.tensor([2.0])}, ValueRangeError, "initial"),
        ({"initial": torch.ones(2)}, ShapeError, "initial"),
        ({"fps": 0.0}, ValueRangeError, "fps"),
        ({"noise_var": -1.0}, ValueRangeError, "noise_var"),
        ({"training": TrainingReport(segments=[[(0, 5, 3)]])}, ValueRangeError, "segment"),
    ],
)
def test_model_exception(kw, err, match):
    args = dict(primitives=[_prim()], transitions=torch.ones(1, 1), initial=torch.ones(1), fps=25.0)
    args.update(kw)
    with pytest.raises(err, match=match):
        MotionModel(**args)


def test_model_mixed_joint_counts_rejected():
    other = _prim(
        name="q", mean=torch.zeros(5, 3), A=torch.eye(3), D=torch.zeros(3), B=torch.eye(3)
    )
    with pytest.raises(ShapeError, match="same J"):
        MotionModel([_prim(), other], torch.ones(2, 2) / 2, torch.ones(2) / 2, fps=25.0)
