import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.body.projection import LIMB_NAMES, limb_radii, project_limbs, torso_lines
from torchballet.errors import ConfigError, ShapeError

BODY = ArmBody()
CAM = Camera.fit_to_image(BODY, 240, 320)


def test_smoke_shapes():
    proj = project_limbs(
        torch.zeros(3, 7, 2, 4),
        BODY,
        CAM,
        blocks_along=2,
        blocks_across=3,
        samples_along=2,
        samples_across=1,
    )
    assert proj.axes.shape == (3, 7, 4, 2, 2)
    assert proj.boundaries.shape == (3, 7, 4, 2, 2, 2)
    assert proj.length_ratio.shape == (3, 7, 4)
    assert proj.samples.shape == (3, 7, 4, 6, 2, 2)
    assert len(LIMB_NAMES) == 4


def test_exception():
    with pytest.raises(ShapeError):
        project_limbs(torch.zeros(3, 2, 3), BODY, CAM)
    with pytest.raises(ConfigError):
        project_limbs(torch.zeros(2, 4), BODY, CAM, blocks_along=0)


def test_axes_match_keypoints(seed):
    g = torch.Generator().manual_seed(seed)
    angles = torch.randn(5, 2, 4, generator=g)
    proj = project_limbs(angles, BODY, CAM)
    kp = keypoints_2d(angles, BODY, CAM)  # (5, 2, 3, 2)
    torch.testing.assert_close(proj.axes[:, 0, 0], kp[:, 0, 0])
    torch.testing.assert_close(proj.axes[:, 1, 1], kp[:, 0, 2])
    torch.testing.assert_close(proj.axes[:, 3, 0], kp[:, 1, 1])


def test_boundaries_offset_by_radius(seed):
    g = torch.Generator().manual_seed(seed)
    angles = torch.randn(6, 2, 4, generator=g, dtype=torch.float64)
    proj = project_limbs(angles, BODY, CAM)
    radii = limb_radii(BODY, torch.float64) * CAM.scale  # (4, 2)
    axis_dir = proj.axes[..., 1, :] - proj.axes[..., 0, :]
    axis_dir = axis_dir / axis_dir.norm(dim=-1, keepdim=True)
    for side in range(2):
        off = proj.boundaries[:, :, side] - proj.axes  # (6, 4, 2, 2)
        torch.testing.assert_close(off.norm(dim=-1), radii.expand(6, 4, 2))
        # perpendicular to the axis
        dots = (off * axis_dir[:, :, None]).sum(-1)
        torch.testing.assert_close(dots, torch.zeros_like(dots), atol=1e-9, rtol=0)
    # the two sides lie on opposite sides
    a = proj.boundaries[:, :, 0] - proj.axes
    b = proj.boundaries[:, :, 1] - proj.axes
    assert bool(((a * b).sum(-1) < 0).all())


def test_length_ratio_foreshortening():
    angles = torch.zeros(2, 2, 4)
    proj = project_limbs(angles, BODY, CAM)
    # T-pose in a frontal view: all limbs parallel to the image plane.
    torch.testing.assert_close(proj.length_ratio[0], torch.ones(4))
    # Turn the camera by 90 degrees: arms stretched sideways point at the camera.
    side = Camera(scale=CAM.scale, center=CAM.center, yaw=math.pi / 2)
    proj = project_limbs(angles, BODY, side)
    assert float(proj.length_ratio.max()) < 0.05


def test_samples_inside_limb(seed):
    g = torch.Generator().manual_seed(seed)
    angles = torch.randn(4, 2, 4, generator=g, dtype=torch.float64)
    proj = project_limbs(angles, BODY, CAM)
    a, b = proj.axes[..., 0, :], proj.axes[..., 1, :]
    d = b - a
    length = d.norm(dim=-1)
    rel = proj.samples - a[:, :, None, None]
    along = (rel * d[:, :, None, None]).sum(-1) / (length**2)[:, :, None, None]
    assert bool(((along > 0) & (along < 1)).all())
    perp = (rel[..., 0] * d[:, :, None, None, 1] - rel[..., 1] * d[:, :, None, None, 0]).abs()
    perp = perp / length[:, :, None, None]
    assert float(perp.max()) <= float(limb_radii(BODY).max()) * CAM.scale + 1e-6


def test_torso_lines_closed():
    lines = torso_lines(BODY, CAM)
    assert lines.shape == (4, 2, 2)
    torch.testing.assert_close(lines[:, 1], lines.roll(-1, dims=0)[:, 0])
    width = (lines[:, 1] - lines[:, 0]).norm(dim=-1)
    torch.testing.assert_close(
        width.sort().values,
        torch.tensor([2 * BODY.torso_half_width] * 2 + [BODY.torso_height] * 2) * CAM.scale,
    )


def test_gradcheck():
    angles = (torch.rand(1, 2, 2, 4, dtype=torch.float64) - 0.5).requires_grad_()

    def f(x):
        p = project_limbs(x, BODY, CAM, blocks_along=1, blocks_across=1)
        return p.boundaries, p.length_ratio, p.samples

    assert torch.autograd.gradcheck(f, (angles,))
