"""The image likelihood peaks at the true pose on synthetic dancer video.

A small, fast version of scripts/study_likelihood_peak.py (whose functions it uses).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch

import torchballet.evaluate.likelihood_peak as study

DELTAS = torch.tensor([-20.0, -10.0, 0.0, 10.0, 20.0])


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    # Small tensors on a shared 2-core machine: intra-op threads only add overhead.
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize(
    "style,yaw", [("studio", 0.0), ("studio", 45.0)]
)
def test_truth_beats_one_angle_perturbations(style: str, yaw: float, seed: int) -> None:
    poses, source = study.study_poses(3, seed, clip_frames=300)
    assert source == "synthetic_ballet_clip"
    res = study.run_condition(
        study.Condition(style, yaw), poses, DELTAS, height=240, width=320, seed=seed
    )
    summary = study.summarise(res)
    assert summary["n_cases"] == 3 * 8 * 4
    share = summary["combined"]["share_observable"]
    assert share >= 0.95, summary["combined"]


def test_perturbations_change_one_angle_only() -> None:
    truth = torch.arange(8, dtype=torch.float32).reshape(2, 4) * 0.1
    pert = study.perturbations(truth, DELTAS)
    assert pert.shape == (8, 5, 2, 4)
    diff = (pert - truth).reshape(8, 5, 8)
    for j in range(8):
        others = torch.cat([diff[j, :, :j], diff[j, :, j + 1 :]], dim=-1)
        assert float(others.abs().max()) == 0.0
        assert torch.allclose(diff[j, :, j], torch.deg2rad(DELTAS))


def test_summary_counts_a_losing_truth() -> None:
    deltas = torch.tensor([-10.0, 0.0, 10.0])
    res = study.StudyResult(study.Condition("x", 0.0), deltas)
    d = torch.full((2, 8, 3), -1.0)
    d[:, :, 1] = 0.0
    d[0, 3, 2] = 0.5  # one perturbation scores above the truth
    res.diff = {t: d for t in study.TERMS}
    res.moved = torch.full((2, 8, 3), 5.0)
    res.moved[1, 1, :] = 0.0  # an unobservable angle on frame 1
    s = study.summarise(res, magnitudes=(10.0,))
    assert s["n_cases"] == 32 and s["n_unobservable"] == 2
    assert s["combined"]["share"] == pytest.approx(31 / 32, abs=1e-4)
    assert s["combined"]["share_observable"] == pytest.approx(29 / 30, abs=1e-4)
