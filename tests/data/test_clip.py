from __future__ import annotations

import pytest
import torch

from tests.data.mocap_texts import cached_clip
from torchballet.data import LabeledClip, MotionClip
from torchballet.errors import ConfigError, ShapeError, ValueRangeError


def ramp_clip(t: int, fps: float = 120.0) -> MotionClip:
    # angles linear in time: resampling must reproduce the line exactly.
    time = torch.arange(t, dtype=torch.float64) / fps
    slope = torch.arange(8, dtype=torch.float64).reshape(2, 4) - 3.0
    return MotionClip(angles=(time.view(-1, 1, 1) * slope + 0.5).float(), fps=fps, name="ramp")


def test_smoke():
    clip = MotionClip(angles=torch.zeros(10, 2, 4), fps=30.0)
    assert clip.n_frames == 10
    assert clip.name == "clip"
    assert clip.skeleton is None


def test_exception():
    with pytest.raises(ShapeError, match="angles"):
        MotionClip(angles=torch.zeros(10, 4), fps=30.0)
    with pytest.raises(ShapeError):
        MotionClip(angles=torch.zeros(10, 2, 3), fps=30.0)
    with pytest.raises(ConfigError, match="fps"):
        MotionClip(angles=torch.zeros(10, 2, 4), fps=0.0)
    clip = ramp_clip(10)
    with pytest.raises(ConfigError, match="fps"):
        clip.resample(-1.0)
    bad = torch.zeros(10, 2, 4)
    bad[3, 1, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 3"):
        MotionClip(angles=bad, fps=30.0).resample(15.0)


@pytest.mark.parametrize(
    "t, fps, want", [(4579, 30.0, 1145), (1123, 30.0, 281), (9, 30.0, 3), (1, 30.0, 1)]
)
def test_resample_cardinality(t, fps, want):
    # Frame i at time i / fps, the last at or before the clip's last time.
    out = ramp_clip(t).resample(fps)
    assert out.n_frames == want
    assert out.fps == fps
    assert (out.n_frames - 1) / fps <= (t - 1) / 120.0


@pytest.mark.parametrize("fps", [30.0, 50.0, 200.0])
def test_resample_linear(fps):
    clip = ramp_clip(241)
    out = clip.resample(fps)
    torch.testing.assert_close(out.angles, ramp_clip(out.n_frames, fps).angles, atol=1e-5, rtol=0)
    assert out.name == "ramp"


def test_resample_shared_times():
    gen = torch.Generator().manual_seed(0)
    clip = MotionClip(angles=torch.randn(121, 2, 4, generator=gen), fps=120.0)
    out = clip.resample(30.0)
    assert out.n_frames == 31
    torch.testing.assert_close(out.angles, clip.angles[::4])


def test_resample_real(cmu_dir):
    clip = cached_clip(cmu_dir / "05.asf", cmu_dir / "05_03.amc")
    assert clip.n_frames == 434
    out = clip.resample(30.0)
    assert out.n_frames == (434 - 1) // 4 + 1
    torch.testing.assert_close(out.angles, clip.angles[::4])
    assert out.skeleton is None  # the full skeleton is dropped


def test_labeled_clip_labels():
    clip = LabeledClip(
        angles=torch.zeros(6, 2, 4),
        fps=30.0,
        segments=[[(0, 2, "hold:1st"), (2, 6, "move:1st->2nd")], [(0, 6, "hold:1st")]],
    )
    assert clip.labels(0) == ["hold:1st"] * 2 + ["move:1st->2nd"] * 4
    assert clip.labels(1) == ["hold:1st"] * 6
    assert isinstance(clip, MotionClip)
