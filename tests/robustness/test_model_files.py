"""Crafted model files: every malformed one is refused at load (a typed error naming the
file); every one that loads works (sampling and tracking give finite results)."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch

from tests.robustness.conftest import OWNER_MODEL, tiny_model
from torchballet.errors import TorchballetError

xfail_model = pytest.mark.xfail(strict=True, reason=f"owner: {OWNER_MODEL}")

Mutation = Callable[[dict[str, Any]], None]


def _set(*args: Any) -> Mutation:
    """``_set(key, ..., value)``: replace the entry at the key path."""
    path, value = args[:-1], args[-1]

    def mutate(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return mutate


def _delete(*path: Any) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return mutate


def _prim(key: str, value: Any) -> Mutation:
    return _set("primitives", 0, key, value)


NAN = float("nan")
BAD: list[tuple[str, Mutation]] = [
    ("not_a_dict", lambda d: d.clear()),
    ("format_missing", _delete("format")),
    ("format_wrong", _set("format", "other")),
    ("version_future", _set("version", 999)),
    ("version_str", _set("version", "1")),
    ("fps_zero", _set("fps", 0.0)),
    ("fps_negative", _set("fps", -25.0)),
    ("fps_nan", _set("fps", NAN)),
    ("fps_inf", _set("fps", math.inf)),
    ("fps_str", _set("fps", "25")),
    ("primitives_empty", _set("primitives", [])),
    ("primitives_not_list", _set("primitives", "abc")),
    ("primitive_not_dict", _set("primitives", 0, [1, 2])),
    ("primitive_key_missing", _delete("primitives", 0, "mean")),
    ("kind_unknown", _prim("kind", "wobbly")),
    ("kind_not_str", _prim("kind", 3)),
    ("name_not_str", _prim("name", ["x"])),
    ("mean_nan", _prim("mean", torch.full((6, 4), NAN))),
    ("mean_wrong_joints", _prim("mean", torch.zeros(6, 3))),
    ("mean_empty", _prim("mean", torch.zeros(0, 4))),
    ("mean_1d", _prim("mean", torch.zeros(4))),
    ("mean_str", _prim("mean", "zeros")),
    ("A_wrong_shape", _prim("A", torch.eye(3))),
    ("A_nan", _prim("A", torch.full((4, 4), NAN))),
    ("D_wrong_shape", _prim("D", torch.zeros(5))),
    ("D_inf", _prim("D", torch.full((4,), math.inf))),
    ("B_wrong_shape", _prim("B", torch.eye(2))),
    ("B_nan", _prim("B", torch.full((4, 4), NAN))),
    ("duration_mean_negative", _prim("duration_mean", -3.0)),
    ("duration_mean_nan", _prim("duration_mean", NAN)),
    ("duration_std_negative", _prim("duration_std", -1.0)),
    ("speed_std_inf", _prim("speed_std", math.inf)),
    ("duration_min_negative", _prim("duration_min", -2)),
    (
        "duration_min_above_max",
        lambda d: (_prim("duration_min", 50)(d), _prim("duration_max", 3)(d)),
    ),
    ("duration_max_str", _prim("duration_max", "ten")),
    ("transitions_wrong_shape", _set("transitions", torch.full((3, 3), 1 / 3))),
    ("transitions_nan", _set("transitions", torch.full((2, 2), NAN))),
    ("transitions_negative", _set("transitions", torch.tensor([[1.5, -0.5], [0.5, 0.5]]))),
    ("transitions_rows_not_one", _set("transitions", torch.full((2, 2), 0.2))),
    ("transitions_list", _set("transitions", [[0.5, "a"], [0.5, 0.5]])),
    ("initial_wrong_shape", _set("initial", torch.full((3,), 1 / 3))),
    ("initial_nan", _set("initial", torch.full((2,), NAN))),
    ("initial_not_one", _set("initial", torch.zeros(2))),
    ("segments_not_list", _set("segments", 5)),
    ("segment_bad_primitive", _set("segments", [[[0, 6, 7]]])),
    ("segment_end_before_start", _set("segments", [[[6, 0, 0]]])),
    ("vocabulary_not_list", _set("vocabulary", 3)),
    ("noise_var_nan", _set("noise_var", NAN)),
    ("noise_var_negative", _set("noise_var", -1.0)),
    ("segment_penalty_inf", _set("segment_penalty", math.inf)),
    ("behaviour_segments_not_list", _set("behaviour_segments", 3)),
    ("free_mode_garbage", _set("free_mode", {"x": 1})),
    ("free_mode_str", _set("free_mode", "on")),
    ("sentences_not_list", _set("sentences", 7)),
    ("energies_nan", _set("energies", [NAN])),
    pytest.param(
        "symbol_centers_nan", _set("symbol_centers", torch.full((3, 4), NAN))
    ),
]


def _roundtrip(tmp_path: Path, mutate: Mutation) -> Path:
    d = tiny_model().to_dict()
    d = copy.deepcopy(d)
    mutate(d)
    p = tmp_path / "crafted.pt"
    torch.save(d, p)
    return p


@pytest.mark.parametrize(
    ("name", "mutate"), BAD, ids=[str(getattr(c, "values", c)[0]) for c in BAD]
)
def test_crafted_model_refused_or_works(tmp_path: Path, name: str, mutate: Mutation) -> None:
    from torchballet.learn.model import MotionModel

    p = _roundtrip(tmp_path, mutate)
    with pytest.raises(TorchballetError, match="crafted.pt"):
        model = MotionModel.load(p)
        # Loaded anyway: it must then be usable; a crash or a NaN later is the defect.
        _exercise(model)
        raise AssertionError("malformed model loaded and worked: the load must refuse it")


def _exercise(model: Any) -> None:
    from torchballet.likelihood.angles import AngleLikelihood
    from torchballet.track import Tracker

    x = model.sample(30, generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(x).all()
    res = Tracker(model, AngleLikelihood(0.1), n_particles=16).track(
        torch.zeros(5, 2, 4), torch.zeros(2, 4)
    )
    assert torch.isfinite(res.angles).all()


GOOD: list[tuple[str, Mutation]] = [
    ("unchanged", lambda d: None),
    ("float64_tensors", lambda d: d.update(transitions=d["transitions"].double())),
    ("int_fps", _set("fps", 25)),
]


@pytest.mark.parametrize(("name", "mutate"), GOOD, ids=[n for n, _ in GOOD])
def test_valid_variants_load_and_work(tmp_path: Path, name: str, mutate: Mutation) -> None:
    from torchballet.learn.model import MotionModel

    model = MotionModel.load(_roundtrip(tmp_path, mutate))
    assert model.n_primitives == 2 and model.fps == 25.0
    _exercise(model)


def test_save_load_round_trip_exact(tmp_path: Path) -> None:
    from torchballet.learn.model import MotionModel

    m = tiny_model()
    m.save(tmp_path / "m.pt")
    back = MotionModel.load(tmp_path / "m.pt")
    torch.testing.assert_close(back.transitions, m.transitions, rtol=0, atol=0)
    for a, b in zip(back.primitives, m.primitives):
        torch.testing.assert_close(a.mean, b.mean, rtol=0, atol=0)
