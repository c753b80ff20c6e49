"""Tests of the HTML report: every file it references exists and opens."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path

import cv2
import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood import ImageLikelihood
from torchballet.render import render_video
from torchballet.report.html import (
    REPORT_FILES,
    annotate_frame,
    browser_video_format,
    write_html_report,
)
from torchballet.track import Tracker, TrackResult

H, W, T = 72, 96, 12
BODY = ArmBody()


class _Links(HTMLParser):
    """Every ``src`` and ``href`` of a page, and its tags."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[tuple[str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        for key, value in attrs:
            if key in ("src", "href") and value:
                self.links.append((tag, value))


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


def _check_page(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    assert parser.links, "the page references no files"
    for tag, link in parser.links:
        assert "://" not in link and not link.startswith("/"), f"{link} is not a local file"
        f = page.parent / link
        assert f.is_file(), f"{link} ({tag}) does not exist"
        if f.suffix == ".png":
            assert cv2.imread(str(f)) is not None, f"{link} does not open as an image"
        elif f.suffix in (".webm", ".mp4"):
            cap = cv2.VideoCapture(str(f))
            n = 0
            while cap.read()[0]:
                n += 1
            cap.release()
            assert n == T, f"{link} has {n} frames, expected {T}"
    return parser


def test_report_files_exist_and_open(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    truth = [[(0, 6, "hold"), (6, T, "move")]] * 2
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam, fps=25.0,
                             true_segments=truth, n_particles=16)
    parser = _check_page(page)
    assert "video" in parser.tags
    shown = {link for _, link in parser.links}
    for name in ("primitive_probs.png", "confidence.png", "segments.png", "primitives.png"):
        assert name in shown
    assert {p.name for p in page.parent.iterdir()} <= set(REPORT_FILES)


def test_report_from_frame_iterator_and_no_truth(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    page = write_html_report(tmp_path / "rep", (f for f in frames), res, model, BODY, cam)
    _check_page(page)
    # a second report into the same folder replaces the first
    page = write_html_report(tmp_path / "rep", frames, res, model, BODY, cam, title="again")
    assert "again" in page.read_text(encoding="utf-8")


def test_video_format_is_one_the_report_knows() -> None:
    suffix, fourcc, mime, plays = browser_video_format()
    assert suffix in (".webm", ".mp4") and len(fourcc) == 4 and mime.startswith("video/")
    assert isinstance(plays, bool)


def test_annotate_frame_draws() -> None:
    import numpy as np

    img = np.zeros((60, 200, 3), np.uint8)
    annotate_frame(img, 7, ["hold arm down", "arm down -> arm up"], [0.9, 0.4])
    assert img.any()


def test_bad_arguments(tracked, tmp_path: Path) -> None:
    frames, res, model, cam = tracked
    with pytest.raises(ConfigError, match="fps"):
        write_html_report(tmp_path / "r", frames, res, model, BODY, cam, fps=0.0)
    with pytest.raises(ConfigError, match="names"):
        write_html_report(tmp_path / "r", frames, res, model, BODY, cam, names=["one"])
