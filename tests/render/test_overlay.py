from __future__ import annotations

import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.render import draw_overlay, limb_outlines, side_by_side, top_view

H, W = 96, 128
BODY = ArmBody()
CAM = Camera.fit_to_image(BODY, H, W)


def random_angles(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    a = (torch.rand(n, 2, 4, generator=g) - 0.5) * torch.tensor([1.6, 0.6, 2.0, 0.0])
    a[..., 3] = torch.rand(n, 2, generator=g) * 1.5
    return a


def test_smoke_and_input_not_modified(seed: int) -> None:
    frames = torch.zeros(3, 3, H, W)
    a = random_angles(3, seed)
    out = draw_overlay(frames, a, BODY, CAM)
    assert out.shape == (3, 3, H, W) and out.dtype == torch.float32
    assert float(frames.abs().max()) == 0.0
    assert float(out.max()) > 0.5
    assert float(out.min()) >= 0.0 and float(out.max()) <= 1.0


def test_single_pose_broadcasts() -> None:
    out = draw_overlay(torch.zeros(2, 3, H, W), torch.zeros(2, 4), BODY, CAM)
    assert torch.equal(out[0], out[1])


def test_stick_figure_marks_the_keypoints(seed: int) -> None:
    a = random_angles(2, seed)
    out = draw_overlay(
        torch.zeros(2, 3, H, W), a, BODY, CAM, outlines=False, stick_color=(1.0, 0.0, 0.0)
    )
    kp = keypoints_2d(a, BODY, CAM)
    for t in range(2):
        for arm in range(2):
            for k in range(3):
                u, v = (int(round(float(x))) for x in kp[t, arm, k])
                if 0 <= u < W and 0 <= v < H:
                    assert out[t, 0, v, u] > 0.5 and out[t, 1, v, u] < 0.1


def test_outlines_lie_radius_away_from_the_axis() -> None:
    # T-pose: the right forearm is horizontal; its outline lines are +-r*scale above
    # and below the axis, and nothing is drawn on the axis itself mid-limb.
    a = torch.zeros(1, 2, 4)
    out = draw_overlay(torch.zeros(1, 3, H, W), a, BODY, CAM, stick=False)
    axes, lines, radii = limb_outlines(a, BODY, CAM)
    mid = axes[0, 1].mean(0)  # right forearm midpoint
    u, v = int(round(float(mid[0]))), float(mid[1])
    column = out[0, 1, :, u]
    rows = torch.nonzero(column > 0.3).flatten().float()
    r_mid = float(radii[1].mean())
    assert rows.numel() >= 2
    assert float(rows.min()) == pytest.approx(v - r_mid, abs=1.0)
    assert float(rows.max()) == pytest.approx(v + r_mid, abs=1.0)
    assert float(column[int(round(v))]) < 0.1


def test_limb_outlines_shapes_and_offsets() -> None:
    a = random_angles(5, 0)
    axes, lines, radii = limb_outlines(a, BODY, CAM, thickness_scale=1.2)
    assert axes.shape == (5, 4, 2, 2) and lines.shape == (5, 4, 2, 2, 2) and radii.shape == (4, 2)
    assert radii[0, 0] == pytest.approx(BODY.upper_arm_radius * CAM.scale * 1.2)
    gap = (lines[:, :, 0] - lines[:, :, 1]).norm(dim=-1)  # (5, 4, 2)
    assert torch.allclose(gap, 2 * radii.expand_as(gap), atol=1e-4)
    kp = keypoints_2d(a, BODY, CAM)
    assert torch.allclose(axes[:, 0, 0], kp[:, 0, 0]) and torch.allclose(axes[:, 3, 1], kp[:, 1, 2])


def test_overlay_errors() -> None:
    frames = torch.zeros(2, 3, H, W)
    with pytest.raises(ShapeError, match="match"):
        draw_overlay(frames, torch.zeros(3, 2, 4), BODY, CAM)
    with pytest.raises(ShapeError):
        draw_overlay(frames[:, :2], torch.zeros(2, 2, 4), BODY, CAM)
    with pytest.raises(ShapeError):
        draw_overlay(frames, torch.zeros(2, 2, 3), BODY, CAM)
    bad = torch.zeros(2, 2, 4)
    bad[1, 0, 0] = float("inf")
    with pytest.raises(ValueRangeError, match="frame 1"):
        draw_overlay(frames, bad, BODY, CAM)
    with pytest.raises(ConfigError):
        draw_overlay(frames, torch.zeros(2, 2, 4), BODY, CAM, color=(2.0, 0.0, 0.0))
    with pytest.raises(ConfigError):
        draw_overlay(frames, torch.zeros(2, 2, 4), BODY, CAM, line_width=0)


def test_top_view(seed: int) -> None:
    a = random_angles(3, seed)
    tv = top_view(a, BODY, size=(80, 100), camera_yaw=math.pi / 4)
    assert tv.shape == (3, 3, 80, 100)
    assert float(tv.min()) >= 0 and float(tv.max()) <= 1
    # different poses, different pictures; same pose, same picture
    assert not torch.equal(tv[0], tv[1])
    same = top_view(a[:1].expand(2, 2, 4), BODY, size=(80, 100))
    assert torch.equal(same[0], same[1])


def test_top_view_arm_forward_points_down_the_image() -> None:
    # Pick, among a few candidates, the pose whose right wrist is farthest forward.
    cands = torch.zeros(7, 2, 4)
    cands[:, :, 2] = torch.linspace(-1.5, 1.5, 7)[:, None]
    cands[:, :, 0] = 1.5
    from torchballet.body import forward_kinematics

    z = forward_kinematics(cands, BODY)[:, 0, 2, 2]
    fwd = cands[int(z.argmax())].unsqueeze(0)
    assert float(z.max()) > 0.3
    tv = top_view(fwd, BODY, size=(100, 100), background=(0.0, 0.0, 0.0))
    ink = tv[0].amax(0) > 0.2
    rows = torch.nonzero(ink)[:, 0].float()
    assert float(rows.max()) > 50 + 0.2 * 100  # drawn well below the centre (the front)


def test_top_view_errors() -> None:
    with pytest.raises(ConfigError):
        top_view(torch.zeros(1, 2, 4), BODY, size=(8, 8))
    with pytest.raises(ShapeError):
        top_view(torch.zeros(2, 4), BODY)


def test_side_by_side() -> None:
    a = torch.zeros(2, 3, 10, 20)
    b = torch.ones(2, 3, 16, 8) * 0.5
    s = side_by_side(a, b, gap=2, fill=1.0)
    assert s.shape == (2, 3, 16, 30)
    assert torch.equal(s[:, :, :10, :20], a)
    assert torch.equal(s[:, :, :, 22:], b)
    assert float(s[0, 0, 12, 5]) == 1.0  # padding below the shorter video
    with pytest.raises(ShapeError):
        side_by_side(a, torch.zeros(3, 3, 10, 20))
    with pytest.raises(ConfigError):
        side_by_side()


def test_limb_outlines_agree_with_the_likelihoods_projection() -> None:
    # The overlay draws the same silhouette lines the image likelihood scores.
    from torchballet.body.projection import project_limbs

    a = random_angles(4, 3)
    axes, lines, _ = limb_outlines(a, BODY, CAM)
    proj = project_limbs(a, BODY, CAM)
    assert torch.allclose(axes, proj.axes, atol=1e-4)
    # same pair of lines per limb, side order aside
    same = torch.allclose(lines, proj.boundaries, atol=1e-3)
    swapped = torch.allclose(lines.flip(-3), proj.boundaries, atol=1e-3)
    assert same or swapped
