import pytest
import torch

from tests.learn.test_model import make_model
from torchballet.errors import ParseError
from torchballet.learn import MotionModel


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


def _corrupt(path, edit):
    d = make_model().to_dict()
    edit(d)
    torch.save(d, path)
    return path


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda d: d["primitives"][1].__setitem__("mean", torch.full((20, 4), float("nan"))),
            r"primitives\[1\].*mean.*NaN",
        ),
        (
            lambda d: d["primitives"][0].__setitem__("duration_mean", -2.0),
            r"primitives\[0\].*duration_mean",
        ),
        (lambda d: d["primitives"][0].__setitem__("kind", "wobbly"), r"primitives\[0\].*kind"),
        (lambda d: d["primitives"][0].__setitem__("A", torch.eye(3)), r"primitives\[0\].*A"),
        (
            lambda d: d["primitives"][0].__setitem__("mean", [[0.0] * 4] * 3),
            r"primitives\[0\]\.mean must be a floating tensor",
        ),
        (
            lambda d: d["primitives"][0].__setitem__("duration_min", 1.5),
            r"duration_min must be an int",
        ),
        (lambda d: d["primitives"][0].__setitem__("name", 7), r"name must be a str"),
        (lambda d: d.__setitem__("transitions", torch.ones(4, 4)), "transitions.*sum to 1"),
        (lambda d: d.__setitem__("initial", torch.ones(3)), "initial"),
        (lambda d: d.__setitem__("fps", "25"), "fps must be a number"),
        (lambda d: d.__setitem__("noise_var", float("nan")), "noise_var"),
        (lambda d: d.__setitem__("segments", [[[0, 5]]]), "segments"),
        (lambda d: d.__setitem__("segments", [[[0, 5, 9]]]), "segment"),
        (lambda d: d.__setitem__("vocabulary", ["ab", 3]), "vocabulary"),
        (lambda d: d.__setitem__("energies", ["x"]), "energies"),
        (lambda d: d.pop("sentences"), "sentences is missing"),
        (lambda d: d.__setitem__("primitives", "abc"), "primitives must be a list"),
    ],
)
def test_load_validates_every_field(tmp_path, edit, match):
    path = _corrupt(tmp_path / "m.pt", edit)
    with pytest.raises(ParseError, match=match) as info:
        MotionModel.load(path)
    assert str(path) in str(info.value)
