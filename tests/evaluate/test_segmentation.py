"""Tests of torchballet.evaluate.segmentation: scores, HACA labels, ruptures baselines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from torchballet.errors import ConfigError, ParseError, ShapeError
from torchballet.evaluate.segmentation import (
    arm_features,
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
    pool_scores,
    read_haca_labels,
    ruptures_boundaries,
)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "labels.txt"
    p.write_text(text)
    return p


# ------------------------------------------------------------------ boundaries
def test_boundary_scores_smoke() -> None:
    s = boundary_scores([10, 20], [10, 20])
    assert s["precision"] == s["recall"] == s["f1"] == 1.0


def test_boundary_scores_tolerance_edges() -> None:
    assert boundary_scores([15], [10], tolerance=5)["matched"] == 1.0
    assert boundary_scores([16], [10], tolerance=5)["matched"] == 0.0


def test_boundary_scores_one_to_one() -> None:
    # two predictions near one true boundary: only one may match it
    s = boundary_scores([9, 11], [10], tolerance=3)
    assert s["matched"] == 1.0 and s["precision"] == 0.5 and s["recall"] == 1.0


def test_boundary_scores_maximises_matches() -> None:
    # greedy nearest matching would pair 12 with 13 and lose 10 <-> 12's partner
    s = boundary_scores([12, 16], [10, 13], tolerance=3)
    assert s["matched"] == 2.0


def test_boundary_scores_windows() -> None:
    s = boundary_scores([5, 40], [10, 30], windows=[(0, 12), (28, 35)])
    assert s["matched"] == 1.0  # 40 is outside [28, 35]
    s = boundary_scores([5, 34], [10, 30], windows=[(0, 12), (28, 35)])
    assert s["f1"] == 1.0


def test_boundary_scores_empty() -> None:
    s = boundary_scores([], [3])
    assert s["f1"] == 0.0 and s["recall"] == 0.0
    assert boundary_scores([3], [])["precision"] == 0.0


def test_boundary_scores_bad_windows() -> None:
    with pytest.raises(ShapeError, match="one"):
        boundary_scores([1], [1, 2], windows=[(0, 3)])


def test_pool_scores_micro_average() -> None:
    a = boundary_scores([1, 5], [1])
    b = boundary_scores([9], [9, 20])
    p = pool_scores([a, b])
    assert p["matched"] == 2 and p["n_pred"] == 3 and p["n_true"] == 3
    assert p["f1"] == pytest.approx(2 / 3)


def test_boundaries_and_frame_labels() -> None:
    segs = [(0, 3, "a"), (3, 5, "b")]
    assert boundaries_of(segs) == [3]
    assert frame_labels(segs, 6) == ["a", "a", "a", "b", "b", None]


# ------------------------------------------------------------- frame accuracy
def test_frame_accuracy_permutation_invariant() -> None:
    true = [["w"] * 4 + ["j"] * 4]
    assert frame_accuracy([[7] * 4 + [3] * 4], true) == 1.0
    assert frame_accuracy([[3] * 4 + [7] * 4], true) == 1.0


def test_frame_accuracy_extra_clusters_count_wrong() -> None:
    true = [["w"] * 4 + ["j"] * 4]
    acc = frame_accuracy([[0, 0, 1, 1, 2, 2, 3, 3]], true)
    assert acc == pytest.approx(0.5)


def test_frame_accuracy_pooled_over_sequences() -> None:
    acc = frame_accuracy([[0, 0], [0, 1]], [["a", "a"], ["b", "b"]])
    assert acc == pytest.approx(0.75)  # 0 -> a (2 frames), 1 -> b (1 frame)


def test_frame_accuracy_bad_lengths() -> None:
    with pytest.raises(ShapeError, match="sequence 0"):
        frame_accuracy([[0, 1]], [["a"]])
    with pytest.raises(ShapeError):
        frame_accuracy([[0]], [])


# ---------------------------------------------------------------- HACA labels
def test_read_haca_labels_converts(tmp_path: Path) -> None:
    p = _write(tmp_path, "86 01\nwalk 500 550 600\njump 1100 1150 1200\npunch 1200 1200 1200\n")
    lab = read_haca_labels(p, fps=30.0)
    # b = 550 (1-based last frame) -> next segment starts at 0-based 550 at 120 fps
    assert lab.segments == [(0, 138, "walk"), (138, 288, "jump"), (288, 300, "punch")]
    assert lab.boundaries == [138, 288]
    assert lab.windows == [(125, 150), (275, 300)]
    assert lab.n_frames == 300 and len(lab.labels()) == 300


def test_read_haca_labels_native_rate(tmp_path: Path) -> None:
    p = _write(tmp_path, "86 01\nwalk 5 10 15\nrun 20 20 20\n")
    lab = read_haca_labels(p)
    assert lab.segments == [(0, 10, "walk"), (10, 20, "run")]
    assert lab.windows == [(5, 15)]


def test_read_haca_labels_n_frames(tmp_path: Path) -> None:
    p = _write(tmp_path, "86 01\nwalk 5 10 15\nrun 20 20 20\n")
    lab = read_haca_labels(p, n_frames=25)
    assert lab.segments[-1] == (10, 25, "run")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("86 01\nwalk 5 10\n", "label a b c"),
        ("86 01\nwalk 5 x 15\n", "integer"),
        ("86 01\nwalk 15 10 5\n", "a <= b <= c"),
        ("86 01\nwalk 5 10 15\nrun 5 8 9\n", "not after"),
        ("86 01\n", "no segment"),
    ],
)
def test_read_haca_labels_errors(tmp_path: Path, text: str, match: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(ParseError, match=match) as info:
        read_haca_labels(p)
    assert str(p) in str(info.value)


def test_read_haca_labels_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="cannot read"):
        read_haca_labels(tmp_path / "nope.txt")
    with pytest.raises(ConfigError):
        read_haca_labels(tmp_path / "nope.txt", fps=0.0)


def test_read_real_86_01_labels(cmu_dir: Path) -> None:
    lab = read_haca_labels(cmu_dir / "86_01_labels.txt", fps=30.0)
    assert len(lab.boundaries) == 6
    assert [s[2] for s in lab.segments][:3] == ["walk", "jump", "walk"]
    assert all(lo <= b <= hi for b, (lo, hi) in zip(lab.boundaries, lab.windows))


# ---------------------------------------------------------------- features
def test_arm_features_shape_and_values() -> None:
    x = torch.full((3, 2, 4), 0.5)
    f = arm_features(x)
    assert f.shape == (3, 16)
    np.testing.assert_allclose(f[:, :8], np.sin(0.5))
    np.testing.assert_allclose(f[:, 8:], np.cos(0.5))


def test_arm_features_wrap_is_continuous() -> None:
    a = torch.tensor([np.pi - 1e-3, -np.pi + 1e-3]).view(2, 1, 1).expand(2, 2, 4)
    f = arm_features(a)
    assert np.abs(f[0] - f[1]).max() < 1e-2


def test_arm_features_bad_input() -> None:
    with pytest.raises(ShapeError):
        arm_features(torch.zeros(5))
    bad = torch.zeros(4, 2, 4)
    bad[2, 0, 1] = float("nan")
    with pytest.raises(Exception, match="frame 2|2"):
        arm_features(bad)


# ---------------------------------------------------------------- ruptures
def _steps(seed: int) -> tuple[np.ndarray, list[int]]:
    g = np.random.default_rng(seed)
    x = np.concatenate([np.zeros((60, 2)), 3 * np.ones((50, 2)), -2 * np.ones((70, 2))])
    return x + 0.2 * g.standard_normal(x.shape), [60, 110]


def test_ruptures_finds_steps(seed: int) -> None:
    pytest.importorskip("ruptures")
    x, true = _steps(seed)
    for b in (
        ruptures_boundaries(x, "pelt"),
        ruptures_boundaries(x, "kernelcpd", n_boundaries=2),
    ):
        assert boundary_scores(b, true, tolerance=2)["f1"] == 1.0


def test_ruptures_errors() -> None:
    pytest.importorskip("ruptures")
    x, _ = _steps(0)
    with pytest.raises(ConfigError, match="valid"):
        ruptures_boundaries(x, "binseg")
    with pytest.raises(ConfigError, match="n_boundaries"):
        ruptures_boundaries(x, "kernelcpd")
    with pytest.raises(ShapeError):
        ruptures_boundaries(x[:, 0], "pelt")
    assert ruptures_boundaries(x, "kernelcpd", n_boundaries=0) == []


# ---------------------------------------------------------------- studies
def test_evaluate_exercises_smoke() -> None:
    pytest.importorskip("ruptures")
    from torchballet.evaluate.segmentation import evaluate_exercises

    res = evaluate_exercises(7, 1, options={"n_clusters": 12, "n_symbols": 8})
    assert res["clips"] == 1 and res["frames"] > 0 and res["primitives"] >= 2
    for key in ("primitive_boundaries", "behaviours", "ruptures_pelt_rbf"):
        assert 0.0 <= res[key]["f1"] <= 1.0
    assert res["ruptures_kernelcpd_true_count"]["n_pred"] == res["behaviours"]["n_true"]
    assert 0.0 < res["behaviour_frame_accuracy"] <= 1.0
    assert len(res["behaviour_counts"]) == 1


@pytest.mark.slow
def test_evaluate_cmu86_smoke(cmu_dir: Path) -> None:
    pytest.importorskip("ruptures")
    from torchballet.evaluate.segmentation import evaluate_cmu86

    res = evaluate_cmu86(cmu_dir, fps=15.0, options={"n_clusters": 12, "n_symbols": 8})
    assert res["true_boundaries"] == 6
    assert res["behaviour_segments"][0][0] == 0
    assert res["behaviour_segments"][-1][1] == res["frames"]
    assert 0.0 <= res["behaviours"]["frame_accuracy"] <= 1.0
