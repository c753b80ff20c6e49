"""Tests of the soft silhouettes and the segmentation score of the initialisation."""

from __future__ import annotations

import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.data.synthetic import STANDARD_POSES
from torchballet.initialize import _silhouette as init_mod
from torchballet.initialize import foreground_logit
from torchballet.render import render_video

H, W = 120, 160
BODY = ArmBody()


def test_foreground_logit_marks_the_figure() -> None:
    frame = torch.zeros(3, 60, 80)
    frame[2] = 0.8
    frame[:, 20:50, 30:45] = torch.tensor([0.1, 0.1, 0.1]).view(3, 1, 1)
    lo = foreground_logit(frame)
    assert float(lo[30:40, 33:42].mean()) > 1.0
    assert float(lo[:10].mean()) < -1.0


def test_silhouette_score_gradient_matches_finite_difference() -> None:
    cam = Camera.fit_to_image(BODY, H, W)
    pose = STANDARD_POSES["2nd"].expand(1, 2, 4)
    frame = render_video(pose, BODY, cam, height=H, width=W, seed=0)[0]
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
