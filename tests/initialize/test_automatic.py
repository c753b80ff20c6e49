"""Tests of automatic initialisation: camera and first pose from one frame."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.data.synthetic import STANDARD_POSES
from torchballet.errors import InitializationError, ShapeError, ValueRangeError
from torchballet.initialize import (
    InitConfig,
    Initialization,
    candidate_poses,
    initialize,
)
from torchballet.initialize.pose_search import _EdgeTerm
from torchballet.learn.model import MotionModel
from torchballet.likelihood import ImageLikelihoodConfig
from torchballet.render import render_background, render_video

H, W = 120, 160
BODY = ArmBody()
#: A quick configuration for tests: coarser grids, fewer steps.
FAST = InitConfig(grid_size=80, refine_grid_size=160, n_scales=12, n_cameras=3, n_poses=64,
                  refine_steps=20, n_refine=2)


def _frame(pose: torch.Tensor, camera: Camera, seed: int = 0) -> torch.Tensor:
    return render_video(pose.expand(1, 2, 4), BODY, camera, height=H, width=W, seed=seed)[0]


def _error_pct(init: Initialization, pose: torch.Tensor, camera: Camera) -> float:
    truth = keypoints_2d(pose.expand(2, 4), BODY, camera)
    err = (init.keypoints[:, 1:] - truth[:, 1:]).norm(dim=-1)
    return float(100 * err.max() / (BODY.arm_length * camera.scale))


# ------------------------------------------------------------------------- smoke
def test_smoke(ballet_model: MotionModel) -> None:
    cam = Camera.fit_to_image(BODY, H, W)
    init = initialize(_frame(STANDARD_POSES["prep"], cam), ballet_model, BODY, config=FAST)
    assert init.angles.shape == (2, 4)
    assert init.keypoints.shape == (2, 3, 2)
    assert isinstance(init.camera, Camera)
    assert 0.0 <= init.score <= 1.0
    assert init.foreground is not None and init.foreground.shape == (H, W)
    doc = init.to_dict()
    assert doc["units"] == "rad" and len(doc["angles"]) == 2


def test_uint8_frame_accepted(ballet_model: MotionModel) -> None:
    cam = Camera.fit_to_image(BODY, H, W)
    frame = (_frame(STANDARD_POSES["2nd"], cam) * 255).to(torch.uint8)
    init = initialize(frame, ballet_model, BODY, config=FAST)
    assert _error_pct(init, STANDARD_POSES["2nd"], cam) < 10.0


# ------------------------------------------------------------------- behaviour
@pytest.mark.parametrize(
    ("pose", "scale", "dx", "dy"),
    [("prep", 0.9, -10.0, 8.0), ("2nd", 1.15, 12.0, -6.0), ("3rd", 1.0, 0.0, 12.0)],
)
def test_finds_camera_and_pose(ballet_model: MotionModel, pose: str, scale: float, dx: float,
                               dy: float) -> None:
    base = Camera.fit_to_image(BODY, H, W)
    cam = Camera(scale=base.scale * scale, center=(base.center[0] + dx, base.center[1] + dy))
    init = initialize(_frame(STANDARD_POSES[pose], cam), ballet_model, BODY, config=FAST)
    # a 160x120 frame: the arm is 35-45 pixels long, 10% is 4 pixels
    assert _error_pct(init, STANDARD_POSES[pose], cam) < 10.0
    assert abs(init.camera.scale / cam.scale - 1) < 0.08
    assert not init.low_score


def test_known_camera_searches_pose_only(ballet_model: MotionModel) -> None:
    base = Camera.fit_to_image(BODY, H, W)
    cam = Camera(scale=base.scale * 1.1, center=(base.center[0] - 8, base.center[1] + 5))
    init = initialize(_frame(STANDARD_POSES["1st"], cam), ballet_model, BODY, camera=cam,
                      config=FAST)
    assert init.camera == cam
    assert _error_pct(init, STANDARD_POSES["1st"], cam) < 10.0


def test_background_only_is_flagged(ballet_model: MotionModel) -> None:
    frame = render_background(H, W, seed=3)
    frame = (frame + 0.02 * torch.randn(frame.shape, generator=torch.Generator().manual_seed(0)))
    try:
        init = initialize(frame.clamp(0, 1), ballet_model, BODY, config=FAST)
    except InitializationError:
        return
    assert init.low_score and init.score < FAST.min_score


def test_edge_term_never_fits_widths_at_the_zero_pose(ballet_model: MotionModel) -> None:
    # The edge term learns its frame at the zero pose, not the dancer's: limb widths
    # fitted there would be fitted to the wrong lines, whatever the configuration says.
    cam = Camera.fit_to_image(BODY, H, W)
    frame = _frame(STANDARD_POSES["2nd"], cam)
    wide = replace(FAST, likelihood=ImageLikelihoodConfig(texture_model="kl",
                                                          edge_contrast=False))
    assert wide.likelihood.fit_widths
    assert _EdgeTerm(frame, BODY, cam, wide).lik.radius_scale_ is None
    a = initialize(frame, ballet_model, BODY, camera=cam, config=FAST)
    b = initialize(frame, ballet_model, BODY, camera=cam, config=wide)
    torch.testing.assert_close(a.angles, b.angles, rtol=0, atol=0)
    assert a.score == b.score


def test_dancer_scores_above_background(ballet_model: MotionModel) -> None:
    cam = Camera.fit_to_image(BODY, H, W)
    person = initialize(_frame(STANDARD_POSES["2nd"], cam, seed=3), ballet_model, BODY,
                        config=FAST)
    empty = initialize(render_background(H, W, seed=3), ballet_model, BODY, config=FAST)
    assert person.score > empty.score


# -------------------------------------------------------------------- bad input
@pytest.mark.parametrize("value", [0.0, 1.0, 0.5])
def test_constant_frame_raises(ballet_model: MotionModel, value: float) -> None:
    with pytest.raises(InitializationError, match="constant"):
        initialize(torch.full((3, H, W), value), ballet_model, BODY, config=FAST)


def test_too_small_frame_raises(ballet_model: MotionModel) -> None:
    with pytest.raises(ShapeError, match="at least"):
        initialize(torch.rand(3, 20, 30), ballet_model, BODY, config=FAST)


def test_bad_shapes_and_values_raise(ballet_model: MotionModel) -> None:
    with pytest.raises(ShapeError):
        initialize(torch.rand(H, W), ballet_model, BODY, config=FAST)
    bad = torch.rand(3, H, W)
    bad[0, 5, 5] = float("nan")
    with pytest.raises(ValueRangeError):
        initialize(bad, ballet_model, BODY, config=FAST)


def test_uniform_colour_frame_finds_no_person(ballet_model: MotionModel) -> None:
    g = torch.Generator().manual_seed(0)
    frame = torch.zeros(3, H, W)
    frame[2] = 0.7
    frame = (frame + 0.03 * torch.randn(frame.shape, generator=g)).clamp(0, 1)
    with pytest.raises(InitializationError, match="no person"):
        initialize(frame, ballet_model, BODY, config=FAST)


def test_config_checks() -> None:
    with pytest.raises(Exception, match="grid_size"):
        InitConfig(grid_size=4)
    with pytest.raises(Exception, match="scale_range"):
        InitConfig(scale_range=(1.2, 0.8))


# ------------------------------------------------------------------ pieces
def test_candidate_poses(ballet_model: MotionModel) -> None:
    all_poses = candidate_poses(ballet_model, 1000)
    assert all_poses.shape == (4 * 3 + 3 * 8, 4)
    few = candidate_poses(ballet_model, 5)
    assert few.shape == (5, 4)
    # farthest-point subset: its members are learned poses
    d = torch.cdist(few, all_poses).min(dim=1).values
    assert float(d.max()) < 1e-6
