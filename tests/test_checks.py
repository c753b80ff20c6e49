import pytest
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.errors import ParseError, ShapeError, TorchballetError, ValueRangeError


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
