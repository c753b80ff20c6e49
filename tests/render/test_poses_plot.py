from __future__ import annotations

import torch

from torchballet.body.kinematics import ArmBody
from torchballet.data import MotionClip, synthetic_ballet_clip
from torchballet.report.poses import head_center, plot_clip_segments, plot_standard_poses

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(path) -> bool:
    return path.is_file() and path.stat().st_size > 5000 and path.read_bytes()[:8] == PNG_MAGIC


def test_smoke_standard_poses_png(tmp_path):
    out = plot_standard_poses(tmp_path / "sub" / "poses.png")
    assert out == tmp_path / "sub" / "poses.png"
    assert _is_png(out)


def test_standard_poses_custom_body(tmp_path):
    body = ArmBody(upper_arm_length=0.33, forearm_length=0.28)
    assert _is_png(plot_standard_poses(str(tmp_path / "poses.png"), body=body))


def test_smoke_clip_segments_png(tmp_path):
    clip = synthetic_ballet_clip(120, seed=0)
    assert _is_png(plot_clip_segments(clip, tmp_path / "clip.png"))


def test_clip_without_segments(tmp_path):
    clip = MotionClip(angles=torch.zeros(40, 2, 4), fps=25.0, name="still")
    assert _is_png(plot_clip_segments(clip, tmp_path / "still.png"))


def test_head_center_above_neck():
    body = ArmBody()
    c = head_center(body)
    assert c.shape == (3,) and float(c[1]) > body.head_radius
