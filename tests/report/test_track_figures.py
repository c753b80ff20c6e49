"""Figures of a tracking result and the names they (and the overlay) give primitives."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import torch

from tests.report.test_html import _model
from torchballet.learn.model import MotionModel
from torchballet.report.track_figures import (
    FREE_NAME,
    display_names,
    frame_labels,
    plot_confidence,
    plot_primitive_probs,
    plot_segments,
)
from torchballet.track import TrackResult

T, K = 6, 2


def _result(free: torch.Tensor | None) -> TrackResult:
    probs = torch.zeros(1, T, 2, K)
    probs[0, :3, :, 0] = 0.6
    probs[0, 3:, :, 1] = 0.6
    return TrackResult(
        angles=torch.zeros(1, T, 2, 4), keypoints=None, primitive_probs=probs,
        segments=[[[(0, 3, 0), (3, T, 1)]] * 2], ess=torch.full((1, T), 5.0),
        log_evidence=torch.zeros(1), degenerate=torch.zeros(1, T, dtype=torch.bool),
        free_probs=free, confidence=torch.full((1, T, 2), 0.8))


def test_frame_labels_feature_free_mode() -> None:
    free = torch.zeros(1, T, 2)
    free[0, 4, 1] = 0.7  # more than the best primitive's 0.6
    labels = frame_labels(_result(free), ["a", "b"])
    assert labels[0] == ["a", "a", "a", "b", "b", "b"]
    assert labels[1] == ["a", "a", "a", "b", FREE_NAME, "b"]
    assert frame_labels(_result(None), ["a", "b"])[1][4] == "b"


def test_frame_labels_constant_velocity() -> None:
    res = _result(None)
    res.primitive_probs = None
    labels = frame_labels(res, ["a", "b"])
    assert len(labels) == 2 and all(len(arm) == T and "constant velocity" in arm[0]
                                    for arm in labels)


def test_display_names_replace_symbols_keep_readable() -> None:
    model = _model()  # symbol names "static:a", "move:a->b"
    names = display_names(model)
    assert len(names) == 2 and not any(n.startswith(("static:", "move:")) for n in names)
    prims = [replace(p, name=n) for p, n in zip(model.primitives, ["my hold", "my move"])]
    own = MotionModel(prims, model.transitions, model.initial, fps=model.fps)
    assert display_names(own) == ["my hold", "my move"]


def test_plots_write_images(tmp_path: Path) -> None:
    free = torch.full((1, T, 2), 0.1)
    res = _result(free)
    truth = [[(0, 2, "hold:prep"), (2, T, "move:prep->1st")]] * 2
    paths = [
        plot_primitive_probs(tmp_path / "p.png", res.primitive_probs[0], ["a", "b"],
                             free_probs=free[0], true_segments=truth, fps=25.0),
        plot_segments(tmp_path / "s.png", res.segments[0], ["a", "b"], T, true_segments=truth),
    ]
    what = plot_confidence(tmp_path / "c.png", res.confidence[0], free_probs=free[0],
                           degenerate=torch.tensor([False, True] + [False] * (T - 2)))
    assert "confidence" in what and "free" in what and "no particle" in what
    assert "ESS" in plot_confidence(tmp_path / "e.png", None, ess=res.ess[0], n_particles=8)
    for p in [*paths, tmp_path / "c.png", tmp_path / "e.png"]:
        assert cv2.imread(str(p)) is not None
