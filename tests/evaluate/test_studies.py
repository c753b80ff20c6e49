"""Smoke tests of the learning, word and likelihood-peak studies (tiny settings)."""

from __future__ import annotations

import torch

from torchballet.evaluate.learning import eval_synthetic, learning_table, pooled_boundaries
from torchballet.evaluate.likelihood_peak import Condition, peak_study, run_condition, summarise
from torchballet.evaluate.words import study_seed, summarise_words


def test_learning_study_smoke() -> None:
    r = eval_synthetic(1000, 2, {"n_clusters": 12, "n_symbols": 8}, None)
    assert r["primitives"] >= 1 and 0 <= r["frame_accuracy"] <= 1
    pooled = pooled_boundaries([r, r])
    assert pooled["n_true"] == 2 * r["boundary"]["n_true"]
    assert pooled["recall"] == r["boundary"]["recall"]
    assert "synthetic seed 1000" in learning_table({"synthetic": [r]})


def test_word_study_smoke() -> None:
    r = study_seed(1000, 2, {}, mdl=False)
    assert r["moves"]["instances"] > 0 and 0 <= r["moves"]["modal_share"] <= 1
    s = summarise_words([r], mdl=False)
    assert s["moves_modal_share"] == r["moves"]["modal_share"]


def test_likelihood_peak_smoke() -> None:
    poses = torch.zeros(2, 2, 4)
    poses[:, :, 2] = 0.8
    poses[:, :, 3] = 0.6
    deltas = torch.tensor([-20.0, -10.0, 0.0, 10.0, 20.0])
    res = run_condition(Condition("sketch", 0.0), poses, deltas, height=96, width=128, seed=0)
    assert res.diff["combined"].shape == (2, 8, 5)
    assert bool((res.diff["combined"][:, :, 2] == 0).all())  # delta 0 is the truth itself
    s = summarise(res, magnitudes=(10.0, 20.0))
    assert s["world"] == "sketch" and s["n_cases"] == 2 * 8 * 4
    rep = peak_study(worlds=["studio"], yaws_deg=[0.0], n_frames=2, clip_frames=20,
                     height=64, width=80, step_deg=10.0)
    (cond,) = rep["conditions"]  # type: ignore[misc]
    assert 0 <= cond["combined"]["share"] <= 1
