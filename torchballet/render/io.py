"""Writing video files: mp4/avi through OpenCV, and folders of PNG images.

Frames are float RGB in [0, 1] with shape ``(T, 3, H, W)``; on disk they are 8-bit.
Reading is :mod:`torchballet.data.video`.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import torch

from torchballet._checks import check_finite, check_shape
from torchballet.data.video import image_files
from torchballet.errors import ConfigError, ShapeError

__all__ = ["write_video", "write_image", "VIDEO_SUFFIXES"]

#: File suffixes written as video containers, with the writer's codec.
VIDEO_SUFFIXES: dict[str, str] = {".mp4": "mp4v", ".avi": "MJPG"}


def _to_bgr_u8(frame: torch.Tensor) -> np.ndarray:
    """``(3, H, W)`` float RGB in [0, 1] -> ``(H, W, 3)`` uint8 BGR (rounded)."""
    arr = (frame.detach().cpu().float().clamp(0, 1) * 255.0 + 0.5).to(torch.uint8)
    return np.ascontiguousarray(arr.permute(1, 2, 0).numpy()[:, :, ::-1])


def write_video(
    path: str | Path, frames: torch.Tensor, fps: float = 25.0, *, overwrite: bool = False
) -> Path:
    """Write frames to an mp4 (codec ``mp4v``) or avi (``MJPG``) file, or a folder of PNGs.

    A path ending in ``.mp4`` or ``.avi`` is a video file; a path with no suffix is a
    folder that receives ``frame_00000.png, frame_00001.png, ...`` (lossless).

    Args:
        path: the output file or folder.
        frames: float RGB in [0, 1] with shape :math:`(T, 3, H, W)`; values outside
            [0, 1] are clipped.
        fps: frames per second (ignored by folders).
        overwrite: replace an existing file or a folder's frames; refused otherwise.

    Returns:
        the path written.

    Raises:
        ShapeError: frames not ``(T, 3, H, W)`` with ``T >= 1``.
        ValueRangeError: NaN or infinite values (names the frame).
        ConfigError: existing output without ``overwrite``, an unknown suffix, a bad
            fps, or a writer that cannot be opened (codec missing, folder not writable).

    Example:
        >>> import tempfile, os
        >>> d = tempfile.mkdtemp()
        >>> p = write_video(os.path.join(d, "x.avi"), torch.rand(3, 3, 32, 48), fps=10)
        >>> from torchballet.data.video import read_video
        >>> read_video(p)[0].shape
        torch.Size([3, 3, 32, 48])
    """
    path = Path(path)
    check_shape(frames, ("T", 3, "H", "W"), "frames")
    if frames.shape[0] == 0 or frames.shape[2] == 0 or frames.shape[3] == 0:
        raise ShapeError(f"frames must be non-empty (T, 3, H, W), got {tuple(frames.shape)}")
    check_finite(frames, "frames", frame_dim=0)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ConfigError(f"fps must be a positive number, got {fps!r}")
    suffix = path.suffix.lower()
    if suffix == "":
        return _write_folder(path, frames, overwrite)
    if suffix not in VIDEO_SUFFIXES:
        raise ConfigError(
            f"{path}: cannot write {suffix!r} files; use one of {sorted(VIDEO_SUFFIXES)} "
            "or a path without suffix for a folder of PNG frames"
        )
    if path.exists() and not overwrite:
        raise ConfigError(f"{path} already exists; pass overwrite=True to replace it")
    if not path.parent.is_dir():
        raise ConfigError(f"{path}: the folder {path.parent} does not exist")
    h, w = int(frames.shape[2]), int(frames.shape[3])
    fourcc = cv2.VideoWriter.fourcc(*VIDEO_SUFFIXES[suffix])
    writer = cv2.VideoWriter(str(path), fourcc, float(fps), (w, h))
    if not writer.isOpened():
        raise ConfigError(
            f"{path}: OpenCV could not open a video writer (codec {VIDEO_SUFFIXES[suffix]!r}, "
            f"{w}x{h} at {fps} fps); check the folder is writable and the codec is available"
        )
    try:
        for t in range(frames.shape[0]):
            writer.write(_to_bgr_u8(frames[t]))
    finally:
        writer.release()
    return path


def _write_folder(path: Path, frames: torch.Tensor, overwrite: bool) -> Path:
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{path} exists and is not a folder")
    path.mkdir(parents=True, exist_ok=True)
    existing = image_files(path)
    if existing and not overwrite:
        raise ConfigError(
            f"{path} already holds {len(existing)} image(s); pass overwrite=True to replace them"
        )
    for f in existing:
        f.unlink()
    for t in range(frames.shape[0]):
        write_image(path / f"frame_{t:05d}.png", frames[t])
    return path


def write_image(path: str | Path, frame: torch.Tensor) -> Path:
    """Write one frame as an image file, its format (PNG, JPEG, ...) from the suffix.

    Args:
        path: the file; an existing one is replaced.
        frame: float RGB in [0, 1] with shape :math:`(3, H, W)`; values outside
            [0, 1] are clipped.

    Returns:
        the path written.

    Raises:
        ConfigError: OpenCV could not write the file (unknown suffix, no folder, ...).
    """
    path = Path(path)
    if not cv2.imwrite(str(path), _to_bgr_u8(frame)):
        raise ConfigError(f"{path}: OpenCV could not write the image")
    return path
