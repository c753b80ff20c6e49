from __future__ import annotations

import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, forward_kinematics, keypoints_2d, project_points
from torchballet.errors import ConfigError, ShapeError


def random_angles(gen: torch.Generator, *shape: int, dtype=torch.float32) -> torch.Tensor:
    return ((torch.rand(*shape, 2, 4, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi).to(
        dtype
    )


def test_smoke():
    cam = Camera.fit_to_image(ArmBody(), 240, 320)
    out = keypoints_2d(torch.zeros(7, 2, 4), ArmBody(), cam)
    assert out.shape == (7, 2, 3, 2)
    assert out.dtype == torch.float32


def test_exception():
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320)
    with pytest.raises(ShapeError, match="angles"):
        keypoints_2d(torch.zeros(7, 4), body, cam)
    with pytest.raises(ShapeError, match="angles"):
        keypoints_2d(torch.zeros(7, 2, 3), body, cam)
    with pytest.raises(ShapeError, match="points"):
        project_points(torch.zeros(5, 2), cam)
    with pytest.raises(ShapeError, match="torch.Tensor"):
        project_points([0.0, 0.0, 0.0], cam)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="scale"):
        Camera(scale=0.0, center=(0.0, 0.0))
    with pytest.raises(ConfigError, match="scale"):
        Camera(scale=float("nan"), center=(0.0, 0.0))
    with pytest.raises(ConfigError, match="image size"):
        Camera.fit_to_image(body, 0, 320)
    with pytest.raises(ConfigError, match="margin"):
        Camera.fit_to_image(body, 240, 320, margin=0.5)


@pytest.mark.parametrize("shape", [(), (4,), (3, 5), (2, 3, 4)])
def test_cardinality(shape):
    gen = torch.Generator().manual_seed(0)
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320, yaw=0.3)
    ang = random_angles(gen, *shape)
    out = keypoints_2d(ang, body, cam)
    assert out.shape == (*shape, 2, 3, 2)
    flat = ang.reshape(-1, 2, 4)
    per_item = torch.stack([keypoints_2d(a, body, cam) for a in flat]).reshape(out.shape)
    torch.testing.assert_close(out, per_item)


def test_gradcheck():
    gen = torch.Generator().manual_seed(0)
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320, yaw=math.pi / 4)
    ang = random_angles(gen, 3, dtype=torch.float64).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: keypoints_2d(a, body, cam), (ang,))
    pts = torch.randn(4, 3, generator=gen, dtype=torch.float64).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda p: project_points(p, cam), (pts,))


def test_frontal_projection():
    cam = Camera(scale=100.0, center=(160.0, 50.0))
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]])
    uv = project_points(pts, cam)
    want = torch.tensor([[160.0, 50.0], [210.0, 50.0], [160.0, 0.0], [160.0, 50.0]])
    torch.testing.assert_close(uv, want)  # v grows downwards; depth is dropped


def test_side_view():
    # yaw = pi/4: the paper's 45-degree view; yaw = pi/2: a pure side view.
    body = ArmBody()
    zero = torch.zeros(2, 4)
    sx = 2 * body.shoulder_half_width
    cam45 = Camera(scale=100.0, center=(0.0, 0.0), yaw=math.pi / 4)
    kp = keypoints_2d(zero, body, cam45)
    # Shoulders: x-separation foreshortened by cos(45 deg), same height.
    assert (kp[1, 0, 0] - kp[0, 0, 0]).item() == pytest.approx(
        100 * sx * math.cos(math.pi / 4), rel=1e-5
    )
    assert kp[1, 0, 1].item() == pytest.approx(kp[0, 0, 1].item())
    # A point ahead of the body (towards a frontal camera) moves sideways.
    uv = project_points(torch.tensor([0.0, 0.0, 1.0]), cam45)
    assert uv[0].item() == pytest.approx(100 * math.sin(math.pi / 4), rel=1e-5)
    cam90 = Camera(scale=100.0, center=(0.0, 0.0), yaw=math.pi / 2)
    kp = keypoints_2d(zero, body, cam90)
    # Arms stretched sideways along x: all keypoints fall on one image point.
    torch.testing.assert_close(kp[..., 0], torch.zeros(2, 3), atol=1e-4, rtol=0)
    # Keypoints under yaw equal the frontal projection of turned 3-D points.
    gen = torch.Generator().manual_seed(1)
    ang = random_angles(gen, 8, dtype=torch.float64)
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    turn = torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=torch.float64)
    pts = forward_kinematics(ang, body) @ turn.T
    front = project_points(pts, Camera(scale=100.0, center=(0.0, 0.0)))
    torch.testing.assert_close(keypoints_2d(ang, body, cam45), front)


def test_rotation_matrix():
    r = Camera(scale=1.0, center=(0.0, 0.0), yaw=0.7).rotation(torch.float64)
    torch.testing.assert_close(r @ r.T, torch.eye(3, dtype=torch.float64))
    assert torch.linalg.det(r).item() == pytest.approx(1.0)


@pytest.mark.parametrize("size", [(240, 320), (48, 64)])
@pytest.mark.parametrize("yaw", [0.0, math.pi / 4, math.pi / 2, -2.0])
def test_fit_to_image_keeps_keypoints_inside(size, yaw, seed):
    h, w = size
    gen = torch.Generator().manual_seed(seed)
    for body in (ArmBody(), ArmBody(upper_arm_length=0.36, forearm_length=0.30, torso_height=0.45)):
        cam = Camera.fit_to_image(body, h, w, yaw=yaw)
        ang = random_angles(gen, 1000)
        kp = keypoints_2d(ang, body, cam)
        assert bool((kp[..., 0] >= 0).all() and (kp[..., 0] <= w).all())
        assert bool((kp[..., 1] >= 0).all() and (kp[..., 1] <= h).all())
        # Also the finger tips: any point within arm + hand of a shoulder.
        d = torch.randn(1000, 3, generator=gen)
        d = d / d.norm(dim=-1, keepdim=True) * (body.arm_length + body.hand_length)
        tips = body.shoulders().unsqueeze(1) + d
        uv = project_points(tips, cam)
        assert bool((uv >= 0).all() and (uv[..., 0] <= w).all() and (uv[..., 1] <= h).all())


def test_fit_to_image_poses():
    # Arms stretched sideways (rest pose) and raised overhead stay in the frame, and
    # the stretched arms use most of the width.
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320)
    side = keypoints_2d(torch.zeros(2, 4), body, cam)
    span = (side[1, 2, 0] - side[0, 2, 0]).item()
    assert 0.5 * 320 < span < 320
    # Search the sampled poses for the highest wrist (arms raised).
    gen = torch.Generator().manual_seed(0)
    ang = random_angles(gen, 4000)
    kp = keypoints_2d(ang, body, cam)
    top = kp[..., 2, 1].min().item()
    assert 0 <= top < cam.center[1] - 0.9 * body.arm_length * cam.scale


@pytest.mark.parametrize(
    "device",
    [
        "cpu",
        pytest.param(
            "cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
        ),
    ],
)
def test_device(device):
    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320)
    out = keypoints_2d(torch.zeros(3, 2, 4, device=device), body, cam)
    assert out.device.type == device
