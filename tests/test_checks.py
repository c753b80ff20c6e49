import pytest
import torch

from torchballet._checks import (
    as_float_tensor,
    check_angle_frames,
    check_finite,
    check_sequences,
    check_shape,
    lookup,
)
from torchballet.errors import (
    ConfigError,
    ParseError,
    ShapeError,
    TorchballetError,
    ValueRangeError,
)


def test_check_shape_accepts_leading_dims():
    check_shape(torch.zeros(3, 5, 2, 4), ("...", 2, 4), "angles")
    check_shape(torch.zeros(2, 4), ("...", 2, 4), "angles")


@pytest.mark.parametrize("shape", [(2, 3), (4,), (3, 2, 5)])
def test_check_shape_rejects(shape):
    with pytest.raises(ShapeError, match=r"angles must have shape \(\.\.\., 2, 4\), got"):
        check_shape(torch.zeros(shape), ("...", 2, 4), "angles")


def test_check_shape_exact_rank():
    with pytest.raises(ShapeError):
        check_shape(torch.zeros(2, 4), ("T", 2, 4), "x")
    check_shape(torch.zeros(7, 2, 4), ("T", 2, 4), "x")
    with pytest.raises(ShapeError, match="torch.Tensor"):
        check_shape([1, 2], ("T",), "x")  # type: ignore[arg-type]


def test_check_finite_names_frame():
    x = torch.zeros(10, 2, 4)
    x[7, 1, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="at frame 7"):
        check_finite(x, "angles", frame_dim=0)
    check_finite(torch.zeros(3), "ok")


@pytest.mark.parametrize("bad", [float("inf"), float("-inf"), float("nan")])
def test_check_finite_fast_path_catches_every_kind(bad: float) -> None:
    # +inf and -inf together sum to NaN; a lone value of each kind must be found.
    x = torch.zeros(4, 3)
    x[2, 1] = bad
    with pytest.raises(ValueRangeError, match=r"at frame 2 \(index \(2, 1\)\)"):
        check_finite(x, "x", frame_dim=0)
    y = torch.zeros(4)
    y[0], y[3] = float("inf"), float("-inf")
    with pytest.raises(ValueRangeError, match=r"index \(0,\)"):
        check_finite(y, "y")


def test_check_finite_accepts_finite_values_whose_sum_overflows() -> None:
    # float32 max is about 3.4e38: the sum overflows to inf, the values are finite.
    check_finite(torch.full((10,), 3e38), "big")
    with pytest.raises(ValueRangeError, match=r"index \(9,\)"):
        check_finite(torch.cat([torch.full((9,), 3e38), torch.tensor([float("nan")])]), "big")
    check_finite(torch.arange(5), "ints")  # integer tensors are always finite


def test_errors_hierarchy_and_location():
    e = ParseError("bad number 'x'", path="a.amc", line=12)
    assert isinstance(e, TorchballetError) and isinstance(e, ValueError)
    assert str(e).startswith("a.amc:12: ")


def test_as_float_tensor():
    assert as_float_tensor([1, 2], "x").dtype == torch.float32
    t = torch.zeros(2, dtype=torch.float64)
    assert as_float_tensor(t, "x") is t
    with pytest.raises(ShapeError):
        as_float_tensor([[1], [1, 2]], "x")


def test_check_sequences_accepts_and_converts():
    x64 = torch.zeros(5, 4, dtype=torch.float64)
    out = check_sequences([x64, [[0.0] * 4] * 6], 3)
    assert [o.shape for o in out] == [(5, 4), (6, 4)] and out[0].dtype == torch.float64
    assert check_sequences(x64, 1, dtype=torch.float32)[0].dtype == torch.float32


def test_check_sequences_exceptions():
    good = torch.zeros(5, 4)
    with pytest.raises(ConfigError, match="no sequences"):
        check_sequences([], 1)
    with pytest.raises(ShapeError, match="list of"):
        check_sequences(3, 1)
    with pytest.raises(ShapeError, match=r"sequences\[1\].*\(T, J\)"):
        check_sequences([good, torch.zeros(5)], 1)
    with pytest.raises(ShapeError, match="same J"):
        check_sequences([good, torch.zeros(5, 3)], 1)
    with pytest.raises(ValueRangeError, match="at least 6"):
        check_sequences([good], 6)
    bad = good.clone()
    bad[3, 1] = float("inf")
    with pytest.raises(ValueRangeError, match=r"sequences\[1\].*frame 3"):
        check_sequences([good, bad], 1)


def test_check_angle_frames_smoke_and_exceptions() -> None:
    a = check_angle_frames([[[0, 0, 0, 0], [0, 0, 0, 0]]])
    assert a.shape == (1, 2, 4) and a.dtype == torch.float32
    assert check_angle_frames(torch.zeros(3, 2, 4, dtype=torch.float64)).dtype == torch.float64
    with pytest.raises(ShapeError, match=r"poses must have at least one frame"):
        check_angle_frames(torch.zeros(0, 2, 4), "poses")
    with pytest.raises(ShapeError):
        check_angle_frames(torch.zeros(3, 2, 3))
    bad = torch.zeros(4, 2, 4)
    bad[3, 1, 2] = float("inf")
    with pytest.raises(ValueRangeError, match="frame 3"):
        check_angle_frames(bad)


def test_lookup_names_the_valid_entries_in_registry_order() -> None:
    reg = {"b": 1, "a": 2}
    assert lookup(reg, "a", "letter", "letters") == 2
    with pytest.raises(ConfigError, match=r"unknown letter 'c'; valid letters: b, a$"):
        lookup(reg, "c", "letter", "letters")
    with pytest.raises(ConfigError, match="valid letters"):
        lookup(reg, ["unhashable"], "letter", "letters")


def test_lookup_passes_an_entry_of_the_type_through() -> None:
    entry = 3.5
    assert lookup({"a": 1.0}, entry, "number", "numbers", float) is entry
    with pytest.raises(ConfigError, match="unknown number 3.5"):
        lookup({"a": 1.0}, entry, "number", "numbers")
