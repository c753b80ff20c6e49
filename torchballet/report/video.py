"""The tracked overlay video of a report: model on the frames, a top view, a caption.

Each frame of the video is the input frame with the body model drawn at the tracked
pose (:func:`~torchballet.render.overlay.draw_overlay`) beside a top view of the arms
(:func:`~torchballet.render.overlay.top_view`), under a black caption strip (on top,
where a browser's video controls do not cover it) with the frame number, each arm's
current primitive (its readable name) and confidence, and a legend
(:func:`annotate_frame`).

Browsers play VP8/VP9 in WebM and H.264 in MP4; OpenCV's ``VideoWriter`` offers
whichever its FFmpeg build has, so :func:`browser_video_format` probes at run time,
in the order of :data:`VIDEO_FORMATS`: VP8 WebM, H.264 MP4, then Motion JPEG AVI
(OpenCV's own writer, present in every build, but no browser plays it: a report then
shows key frames as a PNG and links the file). When no writer opens at all, the
overlay is only those key frames.
"""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import torch

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError, ShapeError

__all__ = [
    "VideoFormat",
    "VIDEO_FORMATS",
    "OverlayVideo",
    "browser_video_format",
    "annotate_frame",
    "caption_height",
    "write_overlay_video",
    "KEY_FRAMES_FILE",
]

ARM_NAMES = ("right arm", "left arm")
#: The overlay's red right arm and blue left arm, OpenCV's BGR order.
ARM_BGR = ((38, 64, 242), (242, 115, 38))
#: The same, lighter, for text on the black caption strip.
_TEXT_BGR = ((100, 120, 255), (255, 170, 90))
#: The PNG of key frames written when the video does not play in browsers.
KEY_FRAMES_FILE = "overlay_frames.png"
#: Frames drawn at a time (one ``draw_overlay`` call).
CHUNK = 16
_N_KEY_FRAMES = 5
#: Bit rate of FFmpeg's codecs per pixel and frame: at 0.5 the background's texture
#: stays sharp in VP8, at about 0.2 it blurs (``docs/results/report.md``).
BITS_PER_PIXEL = 0.5
_CAPTION_LINES = 4


class VideoFormat(NamedTuple):
    """A container and codec OpenCV's ``VideoWriter`` may write.

    Attributes:
        suffix: the file suffix, e.g. ``".webm"``.
        fourcc: OpenCV's four-character codec code, e.g. ``"VP80"``.
        mime: the ``type`` of the HTML ``<source>``.
        plays_in_browser: whether web browsers play it.
        codec: a readable name, e.g. ``"VP8 in WebM"``.
    """

    suffix: str
    fourcc: str
    mime: str
    plays_in_browser: bool
    codec: str


#: Formats tried, best first.
VIDEO_FORMATS = (
    VideoFormat(".webm", "VP80", "video/webm", True, "VP8 in WebM"),
    VideoFormat(".mp4", "avc1", "video/mp4", True, "H.264 in MP4"),
    VideoFormat(".avi", "MJPG", "video/x-msvideo", False, "Motion JPEG in AVI"),
)


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence the C-level stderr while a writer opens.

    OpenCV's FFmpeg backend prints a line for every VP8 WebM writer (the codec tag it
    then replaces) and several for each codec it fails to open, straight to file
    descriptor 2: on the command line they would bury the one line that matters.
    """
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
    finally:
        os.close(saved)


def _open_writer(path: Path, fmt: VideoFormat, fps: float, size: tuple[int, int]) -> Any:
    """An opened ``cv2.VideoWriter`` of ``size = (W, H)``, or ``None``.

    FFmpeg's codecs get a bit rate of :data:`BITS_PER_PIXEL` per pixel and frame, at
    least 1 Mbit/s (OpenCV's default is 2.5 times as large; ``docs/results/report.md``);
    other backends their default.
    """
    fourcc = cv2.VideoWriter.fourcc(*fmt.fourcc)
    rate = int(min(max(BITS_PER_PIXEL * size[0] * size[1] * fps, 1e6), 2e7))
    tries: list[tuple[int, list[int]]] = [(cv2.CAP_ANY, [])]
    if fmt.suffix != ".avi":
        tries.insert(0, (cv2.CAP_FFMPEG, [cv2.VIDEOWRITER_PROP_BITRATE, rate]))
    for api, params in tries:
        with _quiet_stderr():
            writer = cv2.VideoWriter(str(path), api, fourcc, float(fps), size, params)
        if writer.isOpened():
            return writer
        writer.release()
    return None


@functools.lru_cache(maxsize=1)
def browser_video_format() -> VideoFormat | None:
    """The first of :data:`VIDEO_FORMATS` this OpenCV writes, probed once per process.

    Returns:
        the format, e.g. ``VideoFormat(".webm", "VP80", "video/webm", True, "VP8 in
        WebM")``, or ``None`` when no writer opens (the overlay is then key frames only).
    """
    frame = np.zeros((32, 32, 3), np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in VIDEO_FORMATS:
            path = Path(tmp) / ("probe" + fmt.suffix)
            writer = _open_writer(path, fmt, 25.0, (32, 32))
            if writer is None:
                continue
            with _quiet_stderr():
                writer.write(frame)
                writer.release()
            if path.stat().st_size > 0:
                return fmt
    return None


def caption_height(width: int) -> int:
    """Height in pixels of the caption strip under a composite ``width`` pixels wide."""
    return _CAPTION_LINES * _line_height(width) + 6


def _font_scale(width: int) -> float:
    # about 11 px capitals on a 560 px wide composite (320 x 240 video and its top view)
    return max(0.3, min(0.55, width / 1200.0))


def _line_height(width: int) -> int:
    (_, h), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, _font_scale(width), 1)
    return int(h + base + 4)


def _fit(text: str, width: int, scale: float) -> str:
    """``text`` cut (with ``...``) to fit ``width`` pixels."""
    if cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] <= width:
        return text
    while len(text) > 1:
        text = text[:-1]
        if cv2.getTextSize(text + "...", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] <= width:
            break
    return text + "..."


def annotate_frame(
    image: np.ndarray, frame: int, names: Sequence[str], confidence: Sequence[float] | None
) -> np.ndarray:
    """Write the frame number, each arm's primitive and the legend into a caption strip.

    Args:
        image: uint8 BGR ``(h, w, 3)``: the caption strip (black, at least
            :func:`caption_height` ``(w)`` high), written in place and returned.
        frame: the frame number shown.
        names: per arm the current primitive's readable name (``A`` strings).
        confidence: per arm the confidence in ``[0, 1]``, or ``None``.

    Returns:
        ``image``.
    """
    h, w = image.shape[:2]
    scale = _font_scale(w)
    step = _line_height(w)
    font = cv2.FONT_HERSHEY_SIMPLEX

    def text(s: str, row: int, colour: tuple[int, int, int]) -> None:
        y = step * (row + 1) - 3
        cv2.putText(image, _fit(s, w - 10, scale), (5, y), font, scale, colour, 1, cv2.LINE_AA)

    text(f"frame {frame}", 0, (255, 255, 255))
    for a, name in enumerate(names):
        conf = "" if confidence is None else f", confidence {100 * float(confidence[a]):.0f}%"
        text(f"{ARM_NAMES[a]}{conf}: {name}", 1 + a, _TEXT_BGR[a])
    text("green: body model; red: right arm, blue: left arm; right panel: seen from above",
         3, (150, 230, 150))
    return image


def _frames_of(frames: Any) -> Iterable[torch.Tensor]:
    if isinstance(frames, torch.Tensor):
        if frames.dim() != 4 or frames.shape[1] != 3:
            raise ShapeError(f"frames must be (T, 3, H, W), got {tuple(frames.shape)}")
        return (frames[t] for t in range(frames.shape[0]))
    return frames


def _chunks(frames: Any, size: int) -> Iterator[torch.Tensor]:
    """Frames stacked ``size`` at a time, float in ``[0, 1]``, :math:`(N, 3, H, W)`."""
    buf: list[torch.Tensor] = []
    for frame in _frames_of(frames):
        if frame.dim() != 3 or frame.shape[0] != 3:
            raise ShapeError(f"each frame must be (3, H, W), got {tuple(frame.shape)}")
        buf.append(frame.float() / 255.0 if frame.dtype == torch.uint8 else frame.float())
        if len(buf) == size:
            yield torch.stack(buf).clamp(0, 1)
            buf = []
    if buf:
        yield torch.stack(buf).clamp(0, 1)


class OverlayVideo(NamedTuple):
    """What :func:`write_overlay_video` wrote.

    Attributes:
        path: the video file, or ``None`` when no writer opened.
        format: its format, or ``None``.
        frames: frames written (or drawn, without a video).
        key_frames: the PNG of up to 5 key frames, two a row, written when the video
            does not play in browsers (or there is none); else ``None``.
        width: the video's width in pixels (frame and top view).
    """

    path: Path | None
    format: VideoFormat | None
    frames: int
    key_frames: Path | None
    width: int


def _grid(images: list[np.ndarray], columns: int) -> np.ndarray:
    """Equal-size images in rows of ``columns`` (the last row padded with white)."""
    cols = min(columns, len(images))
    pad = [np.full_like(images[0], 255)] * (-len(images) % cols)
    tiles = images + pad
    return np.concatenate([np.concatenate(tiles[r : r + cols], axis=1)
                           for r in range(0, len(tiles), cols)], axis=0)


class _VideoFile:
    """A video file opened on its first frame (when the frame size is known)."""

    def __init__(self, path: Path, fmt: VideoFormat, fps: float) -> None:
        self.path, self.fmt, self.fps = path, fmt, fps
        self._writer: Any = None

    def write(self, image: np.ndarray) -> None:
        """Append one uint8 BGR frame ``(H, W, 3)``."""
        if self._writer is None:
            self._writer = _open_writer(self.path, self.fmt, self.fps,
                                        (image.shape[1], image.shape[0]))
            if self._writer is None:
                raise ConfigError(f"{self.path}: OpenCV could not open a {self.fmt.codec} writer")
        self._writer.write(image)

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            with _quiet_stderr():
                self._writer.release()
            self._writer = None


def write_overlay_video(
    folder: str | os.PathLike[str],
    frames: Any,
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    fps: float,
    labels: Sequence[Sequence[str]],
    confidence: torch.Tensor | None = None,
    video_format: VideoFormat | None | str = "auto",
    source: str = "the video",
) -> OverlayVideo:
    """Write ``overlay<suffix>``: the model on each frame, a top view and a caption.

    Frames are read once, :data:`CHUNK` at a time, so memory does not grow with the
    video's length.

    Args:
        folder: where to write (an existing folder).
        frames: :math:`(T, 3, H, W)` float in ``[0, 1]`` or uint8, or an iterable of
            :math:`(3, H, W)` frames.
        angles: tracked angles, radians, :math:`(T, A, J)`.
        body: the body model.
        camera: the video's camera.
        fps: frame rate of the file.
        labels: per arm, per frame the current primitive's name (``A`` lists of ``T``).
        confidence: per frame and arm, in ``[0, 1]``, :math:`(T, A)`, or ``None``.
        video_format: ``"auto"`` (:func:`browser_video_format`), a format, or
            ``None`` for key frames only.
        source: how to name the frames in an error message (a file name).

    Returns:
        what was written.

    Raises:
        ShapeError: the frames are not ``(3, H, W)``, or there are more or fewer of them
            than ``T``.
        ConfigError: ``fps`` not positive, or the writer fails after opening.
    """
    from torchballet.render.overlay import draw_overlay, top_view

    if not (fps > 0 and np.isfinite(fps)):
        raise ConfigError(f"fps must be a positive number, got {fps}")
    fmt = browser_video_format() if video_format == "auto" else video_format
    assert not isinstance(fmt, str)
    t_len = int(angles.shape[0])
    folder = Path(folder)
    keep = set(np.linspace(0, t_len - 1, min(_N_KEY_FRAMES, t_len)).round().astype(int).tolist())
    kept: list[np.ndarray] = []
    video = None if fmt is None else _VideoFile(folder / ("overlay" + fmt.suffix), fmt, fps)
    t0 = width = 0
    try:
        for chunk in _chunks(frames, CHUNK):
            n, h = chunk.shape[0], chunk.shape[-2]
            if t0 + n > t_len:
                raise ShapeError(f"{source} has more frames ({t0 + n}+) than the result ({t_len})")
            a = angles[t0 : t0 + n].detach().float()
            side = torch.cat([draw_overlay(chunk, a, body, camera),
                              top_view(a, body, size=(h, h), camera_yaw=camera.yaw)], dim=-1)
            u8 = (side.clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(0, 2, 3, 1).numpy()
            width = u8.shape[2]
            cap = caption_height(width)
            for i in range(n):
                t = t0 + i
                img = np.zeros((cap + h, width, 3), np.uint8)
                img[cap:] = u8[i, :, :, ::-1]
                conf = None if confidence is None else confidence[t].tolist()
                annotate_frame(img[:cap], t, [labels[arm][t] for arm in range(len(labels))], conf)
                if video is not None:
                    video.write(img)
                if t in keep and (fmt is None or not fmt.plays_in_browser):
                    kept.append(img)
            t0 += n
    finally:
        if video is not None:
            video.close()
    if t0 != t_len:
        raise ShapeError(f"{source} has {t0} frames but the result {t_len}")
    key_path = None
    if kept:
        key_path = folder / KEY_FRAMES_FILE
        if not cv2.imwrite(str(key_path), _grid(kept, columns=2)):
            raise OSError(f"{key_path}: OpenCV could not write the image")
    return OverlayVideo(None if video is None else video.path, fmt, t0, key_path, width)
