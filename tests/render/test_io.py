from __future__ import annotations

from pathlib import Path

import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.data import read_video
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.render import render_video, write_video
from torchballet.render.io import write_image

H, W = 48, 64


@pytest.fixture(scope="module")
def clip() -> torch.Tensor:
    body = ArmBody()
    angles = torch.zeros(6, 2, 4)
    angles[:, :, 3] = torch.linspace(0.0, 1.2, 6)[:, None]
    return render_video(
        angles, body, Camera.fit_to_image(body, H, W), height=H, width=W, noise_std=0.0
    )


def test_folder_round_trip_is_lossless_to_8_bits(tmp_path: Path, clip: torch.Tensor) -> None:
    out = write_video(tmp_path / "frames", clip)
    assert sorted(p.name for p in out.iterdir())[0] == "frame_00000.png"
    back, fps = read_video(out)
    assert back.shape == clip.shape and back.dtype == torch.float32
    assert float((back - clip).abs().max()) <= 0.5 / 255 + 1e-6
    assert fps == 25.0


def test_write_image(tmp_path: Path, clip: torch.Tensor) -> None:
    p = write_image(tmp_path / "one.png", clip[3])
    back, _ = read_video(p)
    assert float((back[0] - clip[3]).abs().max()) <= 0.5 / 255 + 1e-6
    with pytest.raises(ConfigError, match="could not write"):
        write_image(tmp_path / "missing" / "one.png", clip[3])


@pytest.mark.parametrize("name", ["v.mp4", "v.avi"])
def test_video_round_trip(tmp_path: Path, clip: torch.Tensor, name: str) -> None:
    p = write_video(tmp_path / name, clip, fps=12.0)
    back, fps = read_video(p)
    assert back.shape == clip.shape
    assert fps == pytest.approx(12.0)
    assert float((back - clip).abs().mean()) < 0.04  # lossy codec, smooth content


def test_refuses_to_overwrite(tmp_path: Path, clip: torch.Tensor) -> None:
    p = write_video(tmp_path / "v.mp4", clip)
    with pytest.raises(ConfigError, match="overwrite=True"):
        write_video(p, clip)
    write_video(p, clip[:2], overwrite=True)
    assert read_video(p)[0].shape[0] == 2
    d = write_video(tmp_path / "f", clip)
    with pytest.raises(ConfigError, match="overwrite=True"):
        write_video(d, clip)
    write_video(d, clip[:3], overwrite=True)
    assert read_video(d)[0].shape[0] == 3


def test_write_errors(tmp_path: Path, clip: torch.Tensor) -> None:
    with pytest.raises(ShapeError):
        write_video(tmp_path / "v.mp4", clip[:, :2])
    with pytest.raises(ShapeError):
        write_video(tmp_path / "v.mp4", clip[0])
    with pytest.raises(ShapeError):
        write_video(tmp_path / "v.mp4", clip[:0])
    bad = clip.clone()
    bad[3, 0, 1, 1] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 3"):
        write_video(tmp_path / "v.mp4", bad)
    with pytest.raises(ConfigError):
        write_video(tmp_path / "v.mp4", clip, fps=0)
    with pytest.raises(ConfigError, match="mkv"):
        write_video(tmp_path / "v.mkv", clip)
    with pytest.raises(ConfigError, match="does not exist"):
        write_video(tmp_path / "missing" / "v.mp4", clip)


def test_writer_that_cannot_open(tmp_path: Path, clip: torch.Tensor) -> None:
    # A folder where the file should go: OpenCV's writer cannot open it.
    target = tmp_path / "v.avi"
    target.mkdir()
    with pytest.raises(ConfigError):
        write_video(target, clip, overwrite=True)


def test_reading_lives_only_in_data_video() -> None:
    import torchballet.render.io as io

    # render/ draws and writes; reading is torchballet.data.video alone.
    for name in ("iter_frames", "read_video", "IMAGE_SUFFIXES", "DEFAULT_FOLDER_FPS"):
        assert not hasattr(io, name), name
