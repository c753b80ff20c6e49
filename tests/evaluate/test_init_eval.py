"""Tests of the initialisation study (small frames, few particles: seconds)."""

from __future__ import annotations

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.data.synthetic import STANDARD_POSES
from torchballet.errors import ConfigError
from torchballet.evaluate.init_eval import (
    InitEvalConfig,
    baseline_pose,
    evaluate_init,
    keypoint_error_pct,
    perturbed_camera,
    summarise,
)
from torchballet.initialize import InitConfig
from torchballet.learn.model import MotionModel, Primitive

BODY = ArmBody()
FAST_INIT = InitConfig(grid_size=80, refine_grid_size=160, n_scales=10, n_cameras=2,
                       n_poses=32, refine_steps=10, n_refine=1)


def _model() -> MotionModel:
    eye = torch.eye(4)
    prims = [Primitive(f"static:{n}", "static", STANDARD_POSES[n].expand(3, 4).clone(), eye,
                       torch.zeros(4), 0.01 * eye, 10.0, 2.0) for n in ("prep", "2nd")]
    return MotionModel(prims, torch.full((2, 2), 0.5), torch.tensor([0.2, 0.8]), fps=25.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_perturbed_camera_in_range(seed: int) -> None:
    cfg = InitEvalConfig()
    base = Camera.fit_to_image(BODY, cfg.height, cfg.width)
    cam, rel, (dx, dy) = perturbed_camera(BODY, cfg, torch.Generator().manual_seed(seed))
    assert cfg.scale_range[0] <= rel <= cfg.scale_range[1]
    assert abs(dx) <= cfg.max_shift and abs(dy) <= cfg.max_shift
    assert cam.scale == pytest.approx(base.scale * rel)
    assert cam.center == pytest.approx((base.center[0] + dx, base.center[1] + dy))


def test_keypoint_error_pct() -> None:
    cam = Camera.fit_to_image(BODY, 240, 320)
    kp = keypoints_2d(torch.zeros(5, 2, 4), BODY, cam)
    assert keypoint_error_pct(kp, kp, 100.0).abs().max() == 0
    moved = kp.clone()
    moved[..., 2, 0] += 10.0  # wrists 10 px off
    err = keypoint_error_pct(moved, kp, 100.0)
    assert err.shape == (5, 2, 2)
    assert torch.allclose(err[..., 1], torch.full((5, 2), 10.0))
    assert torch.allclose(err[..., 0], torch.zeros(5, 2))


def test_baseline_pose_is_the_most_likely_first_pose() -> None:
    pose = baseline_pose(_model())
    assert pose.shape == (2, 4)
    assert torch.allclose(pose[0], STANDARD_POSES["2nd"])


def test_evaluate_first_frame_only_and_summary() -> None:
    cfg = InitEvalConfig(height=120, width=160, frames=2, track=False, init=FAST_INIT)
    clips = [STANDARD_POSES["2nd"].expand(2, 2, 4).clone(),
             STANDARD_POSES["prep"].expand(2, 2, 4).clone()]
    rows = evaluate_init(_model(), clips, cfg, seed=0, names=["a", "b"])
    assert [r["clip"] for r in rows] == ["a", "b"]
    for r in rows:
        assert r["auto_first_pct"] >= 0 and r["baseline_first_pct"] >= 0
        assert "auto_track_pct" not in r
    # the initialisation beats the fixed baseline where the pose differs from it
    assert rows[1]["auto_first_pct"] < rows[1]["baseline_first_pct"]
    summary = summarise(rows, cfg)
    assert summary["cases"] == 2
    assert 0.0 <= summary["auto_first_within_target"] <= 1.0


def test_evaluate_with_tracking() -> None:
    cfg = InitEvalConfig(height=120, width=160, frames=3, particles=8, init=FAST_INIT,
                         methods=("auto", "oracle"))
    rows = evaluate_init(_model(), [STANDARD_POSES["2nd"].expand(3, 2, 4).clone()], cfg)
    assert {"auto_track_pct", "oracle_track_pct", "auto_lost_pct"} <= set(rows[0])
    assert "baseline_track_pct" not in rows[0]


def test_config_checks() -> None:
    with pytest.raises(ConfigError):
        InitEvalConfig(scale_range=(1.2, 0.8))
    with pytest.raises(ConfigError, match="methods"):
        InitEvalConfig(methods=("magic",))
