"""Video files in and out: mp4/avi through OpenCV, and folders of images.

Frames are float RGB in [0, 1] with shape ``(T, 3, H, W)`` (one frame ``(3, H, W)``);
on disk they are 8-bit. :func:`iter_frames` reads one frame at a time so long videos
need not fit in memory; :func:`read_video` stacks them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError, ParseError, ShapeError

__all__ = ["write_video", "read_video", "iter_frames", "VIDEO_SUFFIXES", "IMAGE_SUFFIXES"]

#: File suffixes read and written as video containers, with the writer's codec.
VIDEO_SUFFIXES: dict[str, str] = {".mp4": "mp4v", ".avi": "MJPG"}
#: File suffixes read as single images (and written by :func:`write_video` to folders).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
#: Frame rate returned for folders of images and single images, which store none.
DEFAULT_FOLDER_FPS = 25.0


def _to_bgr_u8(frame: torch.Tensor) -> np.ndarray:
    """``(3, H, W)`` float RGB in [0, 1] -> ``(H, W, 3)`` uint8 BGR (rounded)."""
    arr = (frame.detach().cpu().float().clamp(0, 1) * 255.0 + 0.5).to(torch.uint8)
    return np.ascontiguousarray(arr.permute(1, 2, 0).numpy()[:, :, ::-1])


def _from_bgr_u8(img: np.ndarray) -> torch.Tensor:
    """``(H, W, 3)`` uint8 BGR (or ``(H, W)`` grey) -> ``(3, H, W)`` float32 RGB in [0, 1]."""
    if img.ndim == 2:
        img = np.stack([img, img, img], axis=-1)
    if img.shape[2] == 4:
        img = img[:, :, :3]
    if img.dtype == np.uint16:
        scale = 65535.0
    else:
        scale = 255.0
    rgb = np.ascontiguousarray(img[:, :, ::-1])
    return torch.from_numpy(rgb.astype(np.float32) / scale).permute(2, 0, 1).contiguous()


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
    existing = _image_files(path)
    if existing and not overwrite:
        raise ConfigError(
            f"{path} already holds {len(existing)} image(s); pass overwrite=True to replace them"
        )
    for f in existing:
        f.unlink()
    for t in range(frames.shape[0]):
        f = path / f"frame_{t:05d}.png"
        if not cv2.imwrite(str(f), _to_bgr_u8(frames[t])):
            raise ConfigError(f"{f}: OpenCV could not write the image")
    return path


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def _frames_from_folder(files: list[Path]) -> Iterator[torch.Tensor]:
    size: tuple[int, int] | None = None
    first = files[0]
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ParseError("OpenCV could not read this image", path=str(f))
        frame = _from_bgr_u8(img)
        hw = (int(frame.shape[1]), int(frame.shape[2]))
        if size is None:
            size = hw
        elif hw != size:
            raise ParseError(
                f"image is {hw[0]}x{hw[1]} (HxW) but the first image {first.name} is "
                f"{size[0]}x{size[1]}; all frames of a folder must have one size",
                path=str(f),
            )
        yield frame


def _frames_from_video(cap: cv2.VideoCapture, path: Path) -> Iterator[torch.Tensor]:
    try:
        n = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            n += 1
            yield _from_bgr_u8(img)
        if n == 0:
            raise ParseError("no frame could be decoded from this video", path=str(path))
    finally:
        cap.release()


def _open(path: str | Path) -> tuple[Iterator[torch.Tensor], float]:
    """Check the source eagerly, then return a lazy frame iterator and the fps."""
    path = Path(path)
    if not path.exists():
        raise ParseError("no such file or folder", path=str(path))
    if path.is_dir():
        files = _image_files(path)
        if not files:
            raise ParseError(
                f"the folder holds no images (looked for {', '.join(IMAGE_SUFFIXES)})",
                path=str(path),
            )
        return _frames_from_folder(files), DEFAULT_FOLDER_FPS
    if path.suffix.lower() in IMAGE_SUFFIXES:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ParseError("OpenCV could not read this image", path=str(path))
        return iter([_from_bgr_u8(img)]), DEFAULT_FOLDER_FPS
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise ParseError(
            "OpenCV could not open this video (not a video, or an unknown codec)", path=str(path)
        )
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    if not (math.isfinite(fps) and fps > 0):
        fps = DEFAULT_FOLDER_FPS
    return _frames_from_video(cap, path), fps


def iter_frames(path: str | Path) -> Iterator[torch.Tensor]:
    """Iterate over the frames of a video file, a folder of images or one image, one at a time.

    Args:
        path: an ``.mp4``/``.avi`` (or other OpenCV-readable) video, a folder of
            ``png``/``jpg`` images read in sorted name order, or a single image.

    Returns:
        an iterator of float32 RGB frames in [0, 1], each of shape :math:`(3, H, W)`.

    Raises:
        ParseError: at the call for a missing path, an unopenable file or an empty
            folder; while iterating for a video with no decodable frame or a folder
            image that is unreadable or differs in size from the first (names the file).
    """
    frames, _ = _open(path)
    return frames


def read_video(path: str | Path) -> tuple[torch.Tensor, float]:
    """Read a whole video file, folder of images or single image.

    Args:
        path: see :func:`iter_frames`.

    Returns:
        ``(frames, fps)``: float32 RGB in [0, 1] with shape :math:`(T, 3, H, W)`, and
        the file's frame rate (``DEFAULT_FOLDER_FPS`` for folders, images, and files
        that store none).

    Raises:
        ParseError: as :func:`iter_frames`.
    """
    frames, fps = _open(path)
    out = list(frames)
    if not out:  # pragma: no cover - the readers raise before this
        raise ParseError("no frames", path=str(path))
    return torch.stack(out), fps

