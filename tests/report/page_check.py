"""Check a written HTML report: parse it, open every file (or data URI) it references."""

from __future__ import annotations

import base64
import binascii
import json
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np

VIDEO_SUFFIXES = (".webm", ".mp4", ".avi")


class Links(HTMLParser):
    """Every ``src``, ``href`` and ``poster`` of a page, its tags and its text."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[tuple[str, str]] = []
        self.tags: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        for key, value in attrs:
            if key in ("src", "href", "poster") and value:
                self.links.append((tag, value))

    def handle_data(self, data: str) -> None:
        self.text.append(data)


@dataclass
class Page:
    """What :func:`check_page` found."""

    links: list[tuple[str, str]]
    tags: list[str]
    text: str
    files: set[str] = field(default_factory=set)
    videos: dict[str, int] = field(default_factory=dict)
    images: dict[str, tuple[int, int]] = field(default_factory=dict)


def count_frames(path: Path) -> int:
    """Frames OpenCV decodes from a video file (read to the end, not the header's count)."""
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), f"{path} does not open as a video"
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def _decode_image(data: bytes, what: str) -> tuple[int, int]:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None, f"{what} does not decode as an image"
    return int(img.shape[0]), int(img.shape[1])


def check_page(page: Path, n_frames: int) -> Page:
    """Parse ``page``; every local file it references exists and opens.

    Images must decode (OpenCV), videos must open and hold ``n_frames`` frames, JSON
    and ``.npz`` files must load, ``data:`` URIs must decode; nothing may come from the
    network or an absolute path.
    """
    parser = Links()
    parser.feed(page.read_text(encoding="utf-8"))
    parser.close()
    assert parser.links, "the page references no files"
    found = Page(parser.links, parser.tags, " ".join(" ".join(parser.text).split()))
    for tag, link in parser.links:
        if link.startswith("data:"):
            head, _, payload = link.partition(",")
            assert head.endswith(";base64"), f"{head}: only base64 data URIs expected"
            try:
                data = base64.b64decode(payload, validate=True)
            except binascii.Error as exc:
                raise AssertionError(f"a {tag} data URI does not decode: {exc}") from None
            if head.startswith("data:image/"):
                _decode_image(data, f"a {tag} data URI")
            continue
        assert "://" not in link and not link.startswith("/"), f"{link} is not a local file"
        f = page.parent / link
        assert f.is_file(), f"{link} ({tag}) does not exist"
        found.files.add(link)
        if f.suffix == ".png":
            found.images[link] = _decode_image(f.read_bytes(), link)
        elif f.suffix == ".json":
            json.loads(f.read_text(encoding="utf-8"))
        elif f.suffix == ".npz":
            with np.load(f) as z:
                assert z.files, f"{link} holds no arrays"
        elif f.suffix in VIDEO_SUFFIXES:
            n = count_frames(f)
            assert n == n_frames, f"{link} has {n} frames, expected {n_frames}"
            found.videos[link] = n
    return found
