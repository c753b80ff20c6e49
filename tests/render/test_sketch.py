from __future__ import annotations

import doctest
import math
from dataclasses import replace

import pytest
import torch

import torchballet.render.sketch as sketch_module
from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.render.sketch import SKETCH_STYLES, SketchStyle, get_sketch_style, render_sketch

H, W = 120, 160


def test_doctests() -> None:
    res = doctest.testmod(sketch_module)
    assert res.failed == 0 and res.attempted > 0


def test_smoke_shape_range_and_determinism() -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    angles = torch.zeros(4, 2, 4)
    a = render_sketch(angles, body, cam, height=H, width=W, seed=3)
    assert a.shape == (4, 3, H, W) and a.dtype == torch.float32
    assert 0 <= float(a.min()) and float(a.max()) <= 1
    assert torch.equal(a, render_sketch(angles, body, cam, height=H, width=W, seed=3))
    assert not torch.equal(a, render_sketch(angles, body, cam, height=H, width=W, seed=4))


def test_bad_input() -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    with pytest.raises(ShapeError):
        render_sketch(torch.zeros(2, 3, 4), body, cam)
    with pytest.raises(ShapeError):
        render_sketch(torch.zeros(0, 2, 4), body, cam)
    bad = torch.zeros(3, 2, 4)
    bad[2, 0, 1] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 2"):
        render_sketch(bad, body, cam)
    with pytest.raises(ConfigError, match="valid sketch styles: sketch"):
        render_sketch(torch.zeros(1, 2, 4), body, cam, style="nope")
    with pytest.raises(ConfigError):
        render_sketch(torch.zeros(1, 2, 4), body, cam, height=8, width=8)
    with pytest.raises(ConfigError, match="pattern"):
        SketchStyle(pattern="tartan")
    with pytest.raises(ConfigError, match="hands"):
        SketchStyle(hands="claws")


def _clean(style: str) -> SketchStyle:
    """The style without noise, drift, blur or compression: only the drawing."""
    return replace(get_sketch_style(style), noise_std=0.0, blur_sigma=0.0, jpeg_quality=None,
                   lighting_drift=0.0, tint_drift=0.0, side_light=0.0)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 4])
@pytest.mark.parametrize("style", list(SKETCH_STYLES))
def test_the_arm_is_drawn_where_the_keypoints_project(style: str, yaw: float) -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W, yaw=yaw)
    up = torch.zeros(1, 2, 4)
    up[0, :, 2] = 1.2  # both arms raised
    down = torch.zeros(1, 2, 4)
    down[0, :, 2] = -1.2
    st = _clean(style)
    img_up = render_sketch(up, body, cam, height=H, width=W, style=st)[0]
    img_down = render_sketch(down, body, cam, height=H, width=W, style=st)[0]
    diff = (img_up - img_down).abs().sum(0)  # (H, W)
    kp = keypoints_2d(up[0], body, cam)  # (2, 3, 2)
    for arm in range(2):
        mid = (0.5 * (kp[arm, 1] + kp[arm, 2])).round().long()  # mid forearm
        x, y = int(mid[0]), int(mid[1])
        assert float(diff[y, x]) > 0.2, (arm, x, y)
    # far from both poses' arms (image corner) nothing changed
    assert float(diff[:5, :5].max()) < 1e-6


def test_limb_width_follows_the_style() -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    up = torch.zeros(1, 2, 4)
    up[0, :, 2] = 1.2
    base = _clean("sketch")
    thin = render_sketch(up, body, cam, height=H, width=W, style=replace(
        base, upper_arm_width=0.1, elbow_width=0.08, wrist_width=0.06))[0]
    thick = render_sketch(up, body, cam, height=H, width=W, style=replace(
        base, upper_arm_width=0.3, elbow_width=0.26, wrist_width=0.2))[0]
    bg = render_sketch(up, body, cam, height=H, width=W, style=replace(
        base, upper_arm_width=0.01, elbow_width=0.01, wrist_width=0.01, hands="none",
        cuff_rgb=None))[0]
    covered = [float(((x - bg).abs().sum(0) > 0.1).float().sum()) for x in (thin, thick)]
    assert covered[1] > 1.8 * covered[0]
