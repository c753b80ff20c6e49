"""Tests of initialisation from 2-D keypoints (inverse kinematics)."""

from __future__ import annotations

import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.data.synthetic import STANDARD_POSES
from torchballet.errors import InitializationError, ShapeError, ValueRangeError
from torchballet.initialize import initialize_from_keypoints
from torchballet.learn.model import MotionModel

BODY = ArmBody()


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
