"""Frame-by-frame video for the CLI: a re-readable source and a streaming mp4 sink.

``torchballet track`` reads its video twice, once to track and once to draw the
overlay, and never holds more than a chunk of frames, so its memory does not grow with
the video's length. Reading goes through :func:`torchballet.data.video.iter_frames`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import cv2
import torch

from torchballet.data.video import DEFAULT_FOLDER_FPS
from torchballet.errors import ParseError

__all__ = ["VideoSource", "open_video"]

#: Frame rate of folders of images, single images and files that store none.
DEFAULT_FPS = DEFAULT_FOLDER_FPS


class VideoSource:
    """A video file, folder of images or single image, iterable any number of times.

    Opening reads the first frame (so an unreadable source fails before any work) and
    the frame rate; each iteration decodes the frames again, one at a time.

    Attributes:
        path: the source.
        fps: its frame rate (``DEFAULT_FPS`` for images and files that store none).
        height: ``H`` of every frame.
        width: ``W`` of every frame.
    """

    def __init__(self, path: Path) -> None:
        from torchballet.data.video import iter_frames

        self.path = path
        frames = iter_frames(path)
        try:
            first = next(frames)
        except StopIteration:
            raise ParseError("no frame could be decoded", path=str(path)) from None
        finally:
            close = getattr(frames, "close", None)
            if callable(close):
                close()
        self.height, self.width = int(first.shape[-2]), int(first.shape[-1])
        self.fps = _fps(path)

    def __iter__(self) -> Iterator[torch.Tensor]:
        """Frames, float32 RGB in [0, 1], each :math:`(3, H, W)`."""
        from torchballet.data.video import iter_frames

        for t, frame in enumerate(iter_frames(self.path)):
            if tuple(frame.shape[-2:]) != (self.height, self.width):
                raise ParseError(
                    f"frame {t} is {frame.shape[-2]}x{frame.shape[-1]} (HxW) but frame 0 is "
                    f"{self.height}x{self.width}; every frame must have one size",
                    path=str(self.path),
                )
            yield frame

    def chunks(self, size: int) -> Iterator[torch.Tensor]:
        """Consecutive frames stacked ``size`` at a time, each :math:`(N, 3, H, W)`, N <= size."""
        buf: list[torch.Tensor] = []
        for frame in self:
            buf.append(frame)
            if len(buf) == size:
                yield torch.stack(buf)
                buf = []
        if buf:
            yield torch.stack(buf)


class _SizedVideoSource(VideoSource):
    """A source whose frame count is known (for the progress bar's total)."""

    def __init__(self, path: Path, n_frames: int) -> None:
        super().__init__(path)
        self._n = n_frames

    def __len__(self) -> int:
        return self._n


def _fps(path: Path) -> float:
    from torchballet.data.video import IMAGE_SUFFIXES

    if path.is_dir() or path.suffix.lower() in IMAGE_SUFFIXES:
        return DEFAULT_FPS
    cap = cv2.VideoCapture(str(path))
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return fps if math.isfinite(fps) and fps > 0 else DEFAULT_FPS


def _frame_count(path: Path) -> int | None:
    from torchballet.data.video import IMAGE_SUFFIXES

    if path.is_dir():
        return sum(1 for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return 1
    cap = cv2.VideoCapture(str(path))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    return n if n > 0 else None


def open_video(path: Path) -> VideoSource:
    """Open a video for repeated frame-by-frame reading (checks its first frame now).

    Raises:
        ParseError: a missing, unreadable or empty source (names the file).
    """
    n = _frame_count(path)
    return _SizedVideoSource(path, n) if n is not None else VideoSource(path)
