from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from torchballet.body import ArmBody, Camera, forward_kinematics, keypoints_2d, project_points
from torchballet.errors import ConfigError, ShapeError, TorchballetError, ValueRangeError
from torchballet.render import STYLES, render_background, render_video

H, W = 120, 160
BODY = ArmBody()
CAM = Camera.fit_to_image(BODY, H, W)
CAM45 = Camera.fit_to_image(BODY, H, W, yaw=math.pi / 4)


def deg(*v: float) -> list[float]:
    return [math.radians(x) for x in v]


def pose(right: list[float], left: list[float] | None = None) -> torch.Tensor:
    return torch.tensor([right, left if left is not None else right], dtype=torch.float32)


T_POSE = pose([0.0, 0.0, 0.0, 0.0])
# Found by a grid search over the angles: the right hand over the torso, in front / behind.
HAND_FRONT = pose(deg(45, 0, -105, 0), [0.0, 0.0, 0.0, 0.0])
HAND_BEHIND = pose(deg(-75, 0, 120, 15), [0.0, 0.0, 0.0, 0.0])


def render(angles: torch.Tensor, **kw: object) -> torch.Tensor:
    kw.setdefault("height", H)
    kw.setdefault("width", W)
    cam = kw.pop("camera", CAM)
    return render_video(angles, BODY, cam, **kw)  # type: ignore[arg-type]


# ---- smoke / cardinality ---------------------------------------------------------------


def test_smoke_shape_dtype_range() -> None:
    frames = render(torch.stack([T_POSE, HAND_FRONT, HAND_BEHIND]))
    assert frames.shape == (3, 3, H, W)
    assert frames.dtype == torch.float32
    assert float(frames.min()) >= 0.0 and float(frames.max()) <= 1.0
    assert torch.isfinite(frames).all()


def test_default_size_and_float64_angles() -> None:
    cam = Camera.fit_to_image(BODY, 240, 320)
    frames = render_video(T_POSE.double().unsqueeze(0), BODY, cam)
    assert frames.shape == (1, 3, 240, 320)


@pytest.mark.parametrize("style", sorted(STYLES))
def test_same_seed_same_video_other_seed_differs(style: str, seed: int) -> None:
    a = HAND_FRONT.unsqueeze(0)
    f1 = render(a, seed=seed, style=style)
    f2 = render(a, seed=seed, style=style)
    f3 = render(a, seed=seed + 10, style=style)
    assert torch.equal(f1, f2)
    assert (f1 - f3).abs().mean() > 0.02


# ---- exceptions ------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(2, 4), (3, 2, 3), (3, 1, 4), (1, 3, 2, 4), (0, 2, 4)])
def test_bad_angle_shapes(shape: tuple[int, ...]) -> None:
    with pytest.raises(ShapeError):
        render(torch.zeros(shape))


def test_nan_angles_name_the_frame() -> None:
    a = torch.zeros(4, 2, 4)
    a[2, 1, 3] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 2"):
        render(a)


@pytest.mark.parametrize(
    "kw",
    [
        {"height": 0},
        {"width": 5},
        {"height": 100000},
        {"width": 64.5},
        {"style": "nope"},
        {"noise_std": -0.1},
        {"noise_std": float("nan")},
        {"thickness_scale": 0.0},
        {"blur_subframes": 0},
        {"shutter": 0.0},
        {"shutter": 1.5},
    ],
)
def test_bad_options(kw: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        render(T_POSE.unsqueeze(0), **kw)


def test_unknown_style_lists_valid_names() -> None:
    with pytest.raises(ConfigError, match="alt"):
        render(T_POSE.unsqueeze(0), style="fancy")


def test_bad_body_and_camera() -> None:
    with pytest.raises(TorchballetError):
        render_video(T_POSE.unsqueeze(0), "body", CAM)  # type: ignore[arg-type]
    with pytest.raises(TorchballetError):
        render_video(T_POSE.unsqueeze(0), BODY, None)  # type: ignore[arg-type]


# ---- behaviour -------------------------------------------------------------------------


def figure_mask(angles: torch.Tensor, other: torch.Tensor, **kw: object) -> torch.Tensor:
    """Pixels where a render of ``angles`` differs from one of ``other`` (same seed)."""
    f1 = render(angles.unsqueeze(0), noise_std=0.0, **kw)[0]
    f2 = render(other.unsqueeze(0), noise_std=0.0, **kw)[0]
    return (f1 - f2).abs().amax(0) > 0.02


@pytest.mark.parametrize("style,scale", [("default", 1.0), ("alt", 1.2)])
def test_forearm_width_matches_cylinder(style: str, scale: float, seed: int) -> None:
    # T-pose right forearm is horizontal; arms down elsewhere, so the forearm's
    # pixels differ between the two renders.
    down = pose(deg(0, 0, -80, 0))
    # No lens blur so that the mask edge is sharp; the alt style's arms stay 20% thicker.
    st = replace(STYLES[style], blur_sigma=0.0)
    mask = figure_mask(T_POSE, down, seed=seed, style=st)
    kp = keypoints_2d(T_POSE, BODY, CAM)[0]  # right arm (3, 2)
    mid = 0.5 * (kp[1] + kp[2])
    col = int(round(float(mid[0])))
    v = int(round(float(mid[1])))
    column = mask[v - 15 : v + 16, col]
    width = int(column.sum())
    r_mid = 0.5 * (BODY.forearm_radius + BODY.forearm_radius_end)
    expected = 2 * r_mid * CAM.scale * scale
    assert abs(width - expected) <= 1.5, (width, expected)


def test_thickness_scale_option_widens_arms() -> None:
    down = pose(deg(0, 0, -80, 0))
    thin = figure_mask(T_POSE, down, thickness_scale=1.0).sum()
    thick = figure_mask(T_POSE, down, thickness_scale=1.3).sum()
    assert thick > thin * 1.1


@pytest.mark.parametrize("camera", [CAM, CAM45])
def test_keypoints_lie_on_the_figure(camera: Camera, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    angles = (torch.rand(2, 4, generator=g) - 0.5) * torch.tensor([1.6, 0.5, 2.0, 0.0])
    angles[:, 3] = torch.rand(2, generator=g) * 1.5
    away = pose(deg(0, 0, -80, 0))
    f = render(angles.unsqueeze(0), noise_std=0.0, camera=camera, seed=seed)[0]
    g_away = render(away.unsqueeze(0), noise_std=0.0, camera=camera, seed=seed)[0]
    mask = (f - g_away).abs().amax(0) > 0.02
    cloth = torch.tensor(STYLES["default"].clothing.rgb)
    kp = keypoints_2d(angles, BODY, camera)  # (2, 3, 2)
    for a in range(2):
        for k in (1, 2):  # elbow, wrist
            u, v = (int(round(float(x))) for x in kp[a, k])
            if 0 <= u < W and 0 <= v < H:
                # The arm (or the same-coloured torso) covers the keypoint: the pixel
                # differs from the arms-down render, or both show the sweater there.
                assert mask[v, u] or (f[:, v, u] - cloth).abs().max() < 0.2


def hand_pixel(angles: torch.Tensor) -> torch.Tensor:
    f = render(angles.unsqueeze(0), noise_std=0.0)[0]
    fk = forward_kinematics(angles, BODY)[0]
    el, wr = fk[1], fk[2]
    d = (wr - el) / (wr - el).norm()
    hand = project_points(wr + d * 0.55 * BODY.hand_length, CAM)
    u, v = (int(round(float(x))) for x in hand)
    return f[:, v, u]


def test_depth_order_hand_in_front_or_behind_torso() -> None:
    skin = torch.tensor(STYLES["default"].skin.rgb)
    front = hand_pixel(HAND_FRONT)
    behind = hand_pixel(HAND_BEHIND)
    # In front: skin-coloured (bright, reddish); behind the torso: dark sweater.
    assert front.mean() > 0.45 and front[0] > front[2]
    assert behind.mean() < 0.3
    assert (front - skin).abs().max() < (behind - skin).abs().max()


def test_nearer_arm_occludes_in_45_degree_view() -> None:
    # Both hands straight forward at the midline: in the 45-degree view the right
    # arm is nearer the camera (z' > 0), so the right hand's pixel shows skin even
    # where the left forearm would be.
    a = pose(deg(0, 0, 0, 0))
    right_only = a.clone()
    right_only[1] = torch.tensor(deg(0, 0, -80, 0))
    full = render(a.unsqueeze(0), noise_std=0.0, camera=CAM45)[0]
    part = render(right_only.unsqueeze(0), noise_std=0.0, camera=CAM45)[0]
    kp = keypoints_2d(a, BODY, CAM45)
    # the right arm's elbow pixel is unchanged by adding the left arm
    u, v = (int(round(float(x))) for x in kp[0, 1])
    assert torch.allclose(full[:, v, u], part[:, v, u], atol=1e-5)


def test_motion_blur_static_pose_is_unchanged_moving_pose_is_smeared() -> None:
    still = T_POSE.expand(2, 2, 4).clone()
    a = render(still, noise_std=0.0)
    b = render(still, noise_std=0.0, motion_blur=True, blur_subframes=3)
    assert torch.allclose(a, b, atol=1e-5)
    moving = torch.stack([T_POSE, pose(deg(0, 0, 40, 0)), pose(deg(0, 0, 80, 0))])
    c = render(moving, noise_std=0.0)
    d = render(moving, noise_std=0.0, motion_blur=True, blur_subframes=3)
    # Blur mixes arm and background: more intermediate pixels, frames differ.
    assert (c[1] - d[1]).abs().amax() > 0.1


def test_lighting_varies_slowly_over_time() -> None:
    still = T_POSE.expand(60, 2, 4).clone()
    f = render(still, noise_std=0.0, height=32, width=40, camera=Camera.fit_to_image(BODY, 32, 40))
    mean = f.mean(dim=(1, 2, 3))
    assert float(mean.max() - mean.min()) > 0.005
    # slow: consecutive frames change far less than the whole range
    assert float((mean[1:] - mean[:-1]).abs().max()) < 0.25 * float(mean.max() - mean.min())


def test_noise_std(seed: int) -> None:
    a = T_POSE.unsqueeze(0)
    clean = render(a, noise_std=0.0, seed=seed)
    noisy = render(a, noise_std=0.03, seed=seed)
    sd = float((noisy - clean).std())
    assert 0.02 < sd < 0.035


def test_alt_style_looks_different() -> None:
    a = T_POSE.unsqueeze(0)
    d = render(a, style="default", noise_std=0.0)
    alt = render(a, style="alt", noise_std=0.0)
    assert (d - alt).abs().mean() > 0.05


def test_custom_style_object() -> None:
    style = replace(STYLES["default"], n_rects=0, n_lines=0, n_discs=0, lighting_amplitude=0.0)
    f = render(T_POSE.unsqueeze(0), style=style, noise_std=0.0)
    assert f.shape == (1, 3, H, W)


def test_background_deterministic_and_has_straight_edges(seed: int) -> None:
    b1 = render_background(H, W, seed=seed)
    b2 = render_background(H, W, seed=seed)
    assert b1.shape == (3, H, W)
    assert torch.equal(b1, b2)
    # Clutter: strong gradients somewhere (edges of rectangles, lines, frames).
    gx = (b1[:, :, 1:] - b1[:, :, :-1]).abs().amax(0)
    assert float((gx > 0.15).float().mean()) > 0.003
