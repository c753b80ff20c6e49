"""Tests of automatic initialisation: camera and first pose from one frame, or from keypoints."""

from __future__ import annotations

import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.data.synthetic import POSE_NAMES, STANDARD_POSES
from torchballet.errors import InitializationError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.render import render_background, render_video
from torchballet.track import _silhouette as init_mod
from torchballet.track.initialize import (
    InitConfig,
    Initialization,
    candidate_poses,
    foreground_logit,
    initialize,
    initialize_from_keypoints,
)

H, W = 120, 160
BODY = ArmBody()
#: A quick configuration for tests: coarser grids, fewer steps.
FAST = InitConfig(grid_size=80, refine_grid_size=160, n_scales=12, n_cameras=3, n_poses=64,
                  refine_steps=20, n_refine=2)


def _move(a: torch.Tensor, b: torch.Tensor, n: int = 8) -> torch.Tensor:
    t = torch.linspace(0, 1, n).unsqueeze(1)
    return a + t * (b - a)


@pytest.fixture(scope="module")
def ballet_model() -> MotionModel:
    """Static primitives at the standard poses and moves between them."""
    eye = torch.eye(4)
    prims = [Primitive(f"static:{n}", "static", STANDARD_POSES[n].expand(3, 4).clone(), eye,
                       torch.zeros(4), 0.01 * eye, 10.0, 2.0) for n in POSE_NAMES]
    for a, b in zip(POSE_NAMES, POSE_NAMES[1:]):
        m = _move(STANDARD_POSES[a], STANDARD_POSES[b])
        prims.append(Primitive(f"move:{a}->{b}", "dynamic", m, eye, m[1] - m[0], 0.01 * eye,
                               8.0, 1.0))
    k = len(prims)
    return MotionModel(prims, torch.full((k, k), 1.0 / k), torch.full((k,), 1.0 / k), fps=25.0)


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


def test_foreground_logit_marks_the_figure() -> None:
    frame = torch.zeros(3, 60, 80)
    frame[2] = 0.8
    frame[:, 20:50, 30:45] = torch.tensor([0.1, 0.1, 0.1]).view(3, 1, 1)
    lo = foreground_logit(frame)
    assert float(lo[30:40, 33:42].mean()) > 1.0
    assert float(lo[:10].mean()) < -1.0


def test_silhouette_score_gradient_matches_finite_difference() -> None:
    cam = Camera.fit_to_image(BODY, H, W)
    frame = _frame(STANDARD_POSES["2nd"], cam)
    grid = init_mod._Grid(foreground_logit(frame), frame, 160)
    fig = init_mod._figure(BODY, True)
    angles = STANDARD_POSES["2nd"].expand(1, 2, 4).clone().requires_grad_(True)
    scale = torch.tensor([cam.scale * 1.05], requires_grad=True)
    center = torch.tensor([cam.center])
    norm = (0.1 * cam.scale) ** 2
    score = init_mod._fit_score(angles, scale, center, fig, 0.0, grid, norm, 0.5)
    g_angles, g_scale = torch.autograd.grad(score.sum(), [angles, scale])
    assert torch.isfinite(g_angles).all() and float(g_angles.abs().sum()) > 0
    h = 0.5
    with torch.no_grad():
        up = init_mod._fit_score(angles, scale + h, center, fig, 0.0, grid, norm, 0.5)
        down = init_mod._fit_score(angles, scale - h, center, fig, 0.0, grid, norm, 0.5)
    fd = float((up - down) / (2 * h))
    assert fd == pytest.approx(float(g_scale), rel=0.2, abs=0.02)


# ---------------------------------------------------------------- keypoints
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_keypoints_recovers_camera_and_keypoints(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    truth = (torch.rand(2, 4, generator=g) - 0.5) * 2.0
    cam = Camera(scale=170.0 + 30 * float(torch.rand(1, generator=g)), center=(150.0, 100.0))
    kp = keypoints_2d(truth, BODY, cam)
    init = initialize_from_keypoints(kp, BODY, (240, 320), steps=120)
    assert float((init.keypoints - kp).norm(dim=-1).max()) < 2.0
    assert init.camera.scale == pytest.approx(cam.scale, rel=0.03)
    assert not init.low_score


def test_keypoints_with_model_and_known_camera(ballet_model: MotionModel) -> None:
    cam = Camera.fit_to_image(BODY, 240, 320)
    pose = STANDARD_POSES["3rd"].expand(2, 4)
    kp = keypoints_2d(pose, BODY, cam)
    init = initialize_from_keypoints(kp, BODY, (240, 320), model=ballet_model, camera=cam,
                                     steps=100)
    assert init.camera == cam
    assert float((init.keypoints - kp).norm(dim=-1).max()) < 1.5


def test_keypoints_noisy_input_gives_lower_score() -> None:
    cam = Camera.fit_to_image(BODY, 240, 320)
    kp = keypoints_2d(torch.zeros(2, 4), BODY, cam)
    clean = initialize_from_keypoints(kp, BODY, (240, 320), steps=80)
    jumbled = kp.clone()
    jumbled[0, 2] = jumbled[0, 0] + torch.tensor([0.0, -2.0 * BODY.arm_length * cam.scale])
    bad = initialize_from_keypoints(jumbled, BODY, (240, 320), steps=80)
    assert bad.score < clean.score
    assert bad.low_score


def test_keypoints_bad_input() -> None:
    with pytest.raises(ShapeError):
        initialize_from_keypoints(torch.zeros(2, 2, 2), BODY, (240, 320))
    with pytest.raises(ValueRangeError):
        initialize_from_keypoints(torch.full((2, 3, 2), math.nan), BODY, (240, 320))
    with pytest.raises(InitializationError, match="coincide"):
        initialize_from_keypoints(torch.full((2, 3, 2), 50.0), BODY, (240, 320))
    kp = keypoints_2d(torch.zeros(2, 4), BODY, Camera.fit_to_image(BODY, 240, 320))
    with pytest.raises(InitializationError, match="outside"):
        initialize_from_keypoints(kp * 10, BODY, (240, 320))
