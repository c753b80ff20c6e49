"""Tests of the HTML report: every file it references exists and opens."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.report.page_check import check_page, count_frames
from torchballet.body import ArmBody, Camera
from torchballet.errors import ConfigError, ShapeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood import ImageLikelihood
from torchballet.render import render_video
from torchballet.report.html import REPORT_FILES, write_html_report
from torchballet.report.video import (
    KEY_FRAMES_FILE,
    VIDEO_FORMATS,
    VideoFormat,
    annotate_frame,
    browser_video_format,
    caption_height,
)
from torchballet.track import Tracker, TrackResult

H, W, T = 72, 96, 12
BODY = ArmBody()
TRUTH = [[(0, 6, "hold"), (6, T, "move")]] * 2


def _model() -> MotionModel:
    eye = torch.eye(4)
    t = torch.linspace(0, 1, 10).unsqueeze(1)
    up = torch.cat([0.6 * t, 0.2 * t, -0.3 * t, 0.9 * t], dim=1)
    prims = [
        Primitive("static:a", "static", torch.zeros(3, 4), eye, torch.zeros(4), 0.01 * eye,
                  6.0, 2.0),
        Primitive("move:a->b", "dynamic", up, eye, up[1] - up[0], 0.01 * eye, 10.0, 1.0),
    ]
    return MotionModel(prims, torch.tensor([[0.5, 0.5], [0.5, 0.5]]), torch.tensor([0.5, 0.5]),
                       fps=25.0)


@pytest.fixture(scope="module")
def tracked() -> tuple[torch.Tensor, TrackResult, MotionModel, Camera]:
    cam = Camera.fit_to_image(BODY, H, W)
    truth = torch.linspace(0, 1, T).view(T, 1, 1) * torch.tensor([0.6, 0.2, -0.3, 0.9])
    truth = truth.expand(T, 2, 4).contiguous()
    frames = render_video(truth, BODY, cam, height=H, width=W, seed=0)
    model = _model()
    res = Tracker(model, ImageLikelihood(BODY, cam), n_particles=16, seed=0).track(
        frames, truth[0], progress=False)
    return frames, res, model, cam


def test_report_files_exist_and_open(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam, fps=25.0,
                             true_segments=TRUTH, n_particles=16)
    found = check_page(page, T)
    fmt = browser_video_format()
    assert fmt is not None and fmt.plays_in_browser, "this machine's OpenCV writes VP8 WebM"
    assert "video" in found.tags and found.videos == {"overlay" + fmt.suffix: T}
    assert fmt.codec in found.text  # the page says which codec the video has
    for name in ("primitive_probs.png", "confidence.png", "segments.png", "primitives.png"):
        assert name in found.files
    assert {p.name for p in page.parent.iterdir()} <= set(REPORT_FILES)
    # the video: frame and top view side by side under the caption strip
    cap = cv2.VideoCapture(str(page.parent / ("overlay" + fmt.suffix)))
    size = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
    ok, first = cap.read()
    cap.release()
    assert ok and size == (caption_height(W + H) + H, W + H)
    assert first[: caption_height(W + H)].max() > 100  # the caption has text
    # the readable names, not the symbols, and the primitives listed by number
    assert "move:a->b" not in found.text and "hold arm sideways" in found.text


def test_report_from_frame_iterator_and_no_truth(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    page = write_html_report(tmp_path / "rep", (f for f in frames), res, model, BODY, cam)
    check_page(page, T)
    # a second report into the same folder replaces the first; other files stay
    (tmp_path / "rep" / "mine.txt").write_text("keep")
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam, title="again")
    assert "again" in page.read_text(encoding="utf-8")
    assert (tmp_path / "rep" / "mine.txt").read_text() == "keep"


def test_report_uint8_frames(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    u8 = (frames * 255).round().to(torch.uint8)
    check_page(write_html_report(tmp_path / "rep", u8, res, model, BODY, cam), T)


@pytest.mark.parametrize("which", ["mjpeg", "none"])
def test_report_fallback_key_frames(tracked, tmp_path: Path, which: str) -> None:
    """Without a browser codec the page shows key frames and links the file it has."""
    frames, res, model, cam = tracked
    fmt = VIDEO_FORMATS[-1] if which == "mjpeg" else None
    assert fmt is None or not fmt.plays_in_browser
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam, video_format=fmt)
    found = check_page(page, T)
    assert "video" not in found.tags
    # five key frames, two a row
    assert found.images[KEY_FRAMES_FILE] == (3 * (caption_height(W + H) + H), 2 * (W + H))
    if fmt is not None:
        assert found.videos == {"overlay.avi": T} and "Motion JPEG" in found.text
    else:
        assert not found.videos and "no video" in found.text
    # a later report with a browser codec removes the fallback's files
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam)
    assert not (tmp_path / "rep" / KEY_FRAMES_FILE).exists()
    assert not (tmp_path / "rep" / "overlay.avi").exists()


def test_report_constant_velocity(tracked, tmp_path: Path) -> None:
    frames, _, model, cam = tracked
    res = Tracker(model, ImageLikelihood(BODY, cam), n_particles=8, seed=0,
                  dynamics="constant_velocity").track(frames, torch.zeros(2, 4), progress=False)
    found = check_page(write_html_report(tmp_path / "rep", frames, res, model, BODY, cam), T)
    assert "primitive_probs.png" not in found.files and "segments.png" not in found.files
    assert "confidence.png" in found.files and "constant-velocity" in found.text


def test_video_formats_and_probe() -> None:
    fmt = browser_video_format()
    assert fmt is None or fmt in VIDEO_FORMATS
    assert [f.suffix for f in VIDEO_FORMATS] == [".webm", ".mp4", ".avi"]
    assert all(isinstance(f, VideoFormat) and len(f.fourcc) == 4 for f in VIDEO_FORMATS)


def test_annotate_frame_draws_within_the_strip() -> None:
    strip = np.zeros((caption_height(200), 200, 3), np.uint8)
    long = "arm down -> arm high sideways, elbow bent -> arm down"
    annotate_frame(strip, 7, [long, "hold arm down"], [0.9, 0.4])
    assert strip.any()
    assert strip[:, -3:].max() == 0  # a long name is cut, not drawn past the edge


def test_frame_count_mismatch_exception(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    with pytest.raises(ShapeError, match="more frames"):
        write_html_report(tmp_path / "r", torch.cat([frames, frames[:1]]), res, model, BODY, cam)
    with pytest.raises(ShapeError, match=f"{T - 1} frames"):
        write_html_report(tmp_path / "r", frames[:-1], res, model, BODY, cam)


def test_bad_arguments(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    with pytest.raises(ConfigError, match="fps"):
        write_html_report(tmp_path / "r", frames, res, model, BODY, cam, fps=0.0)
    with pytest.raises(ConfigError, match="names"):
        write_html_report(tmp_path / "r", frames, res, model, BODY, cam, names=["one"])
    with pytest.raises(ConfigError, match="missing.png"):
        write_html_report(tmp_path / "r", frames, res, model, BODY, cam,
                          extra_figures=[("missing.png", "x", "y")])


def test_video_keeps_every_frame_of_a_long_chunked_video(tracked, tmp_path: Path) -> None:
    """More frames than one drawing chunk (16): all written, in order."""
    frames, _, model, cam = tracked
    long = torch.cat([frames, frames, frames])  # 36 frames
    res = Tracker(model, ImageLikelihood(BODY, cam), n_particles=8, seed=1).track(
        long, torch.zeros(2, 4), progress=False)
    page = write_html_report(tmp_path / "rep", long, res, model, BODY, cam)
    fmt = browser_video_format()
    assert fmt is not None
    assert count_frames(page.parent / ("overlay" + fmt.suffix)) == 3 * T
