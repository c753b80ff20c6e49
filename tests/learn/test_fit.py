import functools

import numpy as np
import pytest
import torch

import torchballet
from torchballet.data.synthetic import synthetic_ballet
from torchballet.errors import (
    ConfigError,
    NotFittedError,
    ShapeError,
    TorchballetError,
    ValueRangeError,
)
from torchballet.evaluate.boundaries import (
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
)
from torchballet.learn import FitConfig, MotionModel, MotionModelEstimator, fit, fit_clips

SMALL = {"n_clusters": 16, "n_symbols": 12}


@functools.cache
def fitted(seed: int = 11):
    clips = synthetic_ballet(1, seed=seed, n_moves=8)
    return clips, fit_clips(clips, **SMALL)


def _pooled_f1(pairs):
    tot = np.zeros(3)
    for pred, true in pairs:
        sc = boundary_scores(boundaries_of(pred), boundaries_of(true), tolerance=4)
        tot += [sc["matched"], sc["n_pred"], sc["n_true"]]
    p, r = tot[0] / tot[1], tot[0] / tot[2]
    return 2 * p * r / (p + r)


def test_fit_smoke_model_contract():
    clips, model = fitted()
    assert isinstance(model, MotionModel) and model.n_joints == 4 and model.fps == 25.0
    k = model.n_primitives
    assert model.transitions.shape == (k, k) and model.initial.shape == (k,)
    assert torch.allclose(model.transitions.sum(1), torch.ones(k), atol=1e-5)
    assert len(model.segments) == 2 and model.vocabulary and len(model.sentences) == 2
    kinds = {p.kind for p in model.primitives}
    assert kinds == {"static", "dynamic"}
    for segs, t in zip(model.segments, [clips[0].n_frames] * 2):
        assert segs[0][0] == 0 and segs[-1][1] == t
        assert all(a[1] == b[0] for a, b in zip(segs, segs[1:]))
    st = model.stacked()
    assert st["means"].shape[0] == k and bool(torch.isfinite(st["B"]).all())


def test_fit_boundary_f1_synthetic_ballet():
    clips, model = fitted()
    f1 = _pooled_f1([(model.segments[a], clips[0].segments[a]) for a in range(2)])
    assert f1 >= 0.9


def test_fit_energy_non_increasing():
    _, model = fitted()
    e = model.energies
    assert len(e) >= 1 and all(b <= a + 1e-9 for a, b in zip(e, e[1:]))


def test_segment_on_training_data_consistent():
    clips, model = fitted()
    for a in range(2):
        segs = model.segment(clips[0].angles[:, a])
        f1 = _pooled_f1([(segs, model.segments[a])])
        assert f1 >= 0.9
        acc = np.mean(
            np.array(frame_labels(segs, clips[0].n_frames))
            == np.array(frame_labels(model.segments[a], clips[0].n_frames))
        )
        assert acc >= 0.9


def test_fit_deterministic_and_top_level_export():
    clips, model = fitted()
    again = torchballet.fit([clips[0].angles[:, 0], clips[0].angles[:, 1]], 25.0, **SMALL)
    assert again.segments == model.segments
    assert torch.equal(again.transitions, model.transitions)


def test_fit_exceptions():
    x = torch.zeros(50, 4)
    with pytest.raises(ConfigError, match="no sequences"):
        fit([])
    with pytest.raises(ShapeError, match="same J"):
        fit([x, torch.zeros(50, 3)])
    bad = torch.zeros(50, 4)
    bad[13, 1] = float("inf")
    with pytest.raises(ValueRangeError, match=r"sequences\[1\].*frame 13"):
        fit([x, bad])
    with pytest.raises(ValueRangeError, match="frames"):
        fit([torch.zeros(3, 4)])
    with pytest.raises(ConfigError, match="unknown fit option"):
        fit([x], n_symbolz=3)
    with pytest.raises(ShapeError):
        fit([torch.zeros(10, 4, 2)])
    with pytest.raises(ConfigError):
        fit([x], fps=0.0)
    with pytest.raises(ConfigError):
        fit_clips([])
    assert issubclass(ValueRangeError, TorchballetError)
    assert FitConfig().n_symbols == 21


def test_estimator_fit_predict():
    clips, model = fitted()
    X = [clips[0].angles[:, 0].numpy(), clips[0].angles[:, 1].numpy()]
    est = MotionModelEstimator(n_clusters=16, n_symbols=12, random_state=0)
    assert est.get_params()["n_symbols"] == 12
    with pytest.raises(NotFittedError):
        est.predict(X)
    assert est.fit(X) is est
    assert est.n_primitives_ == model.n_primitives and est.vocabulary_ == model.vocabulary
    pred = est.predict(X[:1])
    assert len(pred) == 1 and pred[0][-1][1] == X[0].shape[0]


def test_scores():
    sc = boundary_scores([10, 20, 31], [11, 30, 50], tolerance=2)
    assert sc["matched"] == 2 and sc["precision"] == pytest.approx(2 / 3)
    # one-to-one: two predictions near one true boundary count once
    assert boundary_scores([10, 11], [10], tolerance=4)["matched"] == 1
    assert boundary_scores([15], [10], windows=[(12, 16)])["matched"] == 1
    assert boundary_scores([], [10])["f1"] == 0.0
    acc = frame_accuracy([[0, 0, 1, 1]], [["x", "x", "y", "x"]])
    assert acc == pytest.approx(0.75)


def test_symbol_refine_iter_reaches_symbolize():
    # fit's symbol_refine_iter is symbolize's refine_iter: the model's symbol centres
    # are exactly those of symbolize with the same seed and option.
    from torchballet.learn.quantize import symbolize

    clips = synthetic_ballet(1, seed=3, n_moves=6)
    seqs = [c.angles[:, arm] for c in clips for arm in range(2)]
    centers = {}
    for r in (0, 20):
        model = fit_clips(clips, symbol_refine_iter=r, merge=False, **SMALL)
        sym = symbolize(
            seqs, refine_iter=r, min_dwell=3, generator=torch.Generator().manual_seed(0), **SMALL
        )
        assert torch.allclose(model.symbol_centers, sym.centers.float(), atol=1e-6)
        centers[r] = model.symbol_centers
    assert not torch.allclose(centers[0], centers[20], atol=1e-3)
