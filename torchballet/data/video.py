"""Reading video: mp4/avi through OpenCV, folders of images, single images.

Frames are float RGB in [0, 1] with shape ``(T, 3, H, W)`` (one frame ``(3, H, W)``);
on disk they are 8-bit (16-bit images are scaled by 65535). :func:`iter_frames`
reads one frame at a time so long videos need not fit in memory; :func:`read_video`
stacks them.  Writing is :func:`torchballet.render.write_video`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

from torchballet.errors import ParseError

__all__ = ["read_video", "iter_frames", "image_files", "IMAGE_SUFFIXES", "DEFAULT_FOLDER_FPS"]

#: File suffixes read as single images (and written by ``write_video`` to folders).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
#: Frame rate returned for folders of images and single images, which store none.
DEFAULT_FOLDER_FPS = 25.0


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


def image_files(folder: Path) -> list[Path]:
    """The image files of ``folder`` in sorted name order."""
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
        files = image_files(path)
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
