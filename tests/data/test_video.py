from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from torchballet.data import iter_frames, read_video
from torchballet.errors import ParseError
from torchballet.render import write_video

H, W = 48, 64


@pytest.fixture(scope="module")
def clip() -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return torch.rand(6, 3, H, W, generator=g)


def test_iter_frames_yields_one_frame_at_a_time(tmp_path: Path, clip: torch.Tensor) -> None:
    p = write_video(tmp_path / "v.mp4", clip)
    it = iter_frames(p)
    assert isinstance(it, Iterator)
    first = next(it)
    assert first.shape == (3, H, W)
    assert 1 + sum(1 for _ in it) == clip.shape[0]


def test_single_image_and_grey_images(tmp_path: Path) -> None:
    img = (np.arange(H * W, dtype=np.uint8).reshape(H, W) % 200).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), img)
    frames, _ = read_video(tmp_path / "g.png")
    assert frames.shape == (1, 3, H, W)
    assert torch.allclose(frames[0, 0], frames[0, 2])


def test_folder_sorted_and_ignores_other_files(tmp_path: Path) -> None:
    for i, v in enumerate([30, 10, 20]):
        cv2.imwrite(str(tmp_path / f"b{i}.png"), np.full((H, W, 3), v, np.uint8))
    cv2.imwrite(str(tmp_path / "a.jpg"), np.full((H, W, 3), 250, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    frames, _ = read_video(tmp_path)
    assert frames.shape[0] == 4
    assert float(frames[0].mean()) > 0.9  # a.jpg first
    assert frames[1:, 0, 0, 0].mul(255).round().tolist() == [30, 10, 20]


def test_read_errors(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        read_video(tmp_path / "nope.mp4")
    garbage = tmp_path / "junk.mp4"
    garbage.write_bytes(b"this is not a video" * 10)
    with pytest.raises(ParseError, match="junk.mp4"):
        read_video(garbage)
    bad_png = tmp_path / "bad.png"
    bad_png.write_bytes(b"nope")
    with pytest.raises(ParseError, match="bad.png"):
        read_video(bad_png)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ParseError, match="no images"):
        read_video(empty)


def test_mixed_sizes_name_the_file(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "0.png"), np.zeros((H, W, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "1.png"), np.zeros((H, W, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "2.png"), np.zeros((H + 2, W, 3), np.uint8))
    with pytest.raises(ParseError, match="2.png"):
        read_video(tmp_path)
    # iterating yields the good frames before failing at the bad one
    it = iter_frames(tmp_path)
    assert next(it).shape == (3, H, W)
    assert next(it).shape == (3, H, W)
    with pytest.raises(ParseError, match="first image 0.png"):
        next(it)


def test_iter_frames_checks_the_source_at_the_call(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        iter_frames(tmp_path / "nope")
    (tmp_path / "e").mkdir()
    with pytest.raises(ParseError, match="no images"):
        iter_frames(tmp_path / "e")
