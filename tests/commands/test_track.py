"""``torchballet track``: streams the video, gives the API's result, writes a unit folder."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import torch

from tests.robustness.conftest import Cli, Inputs, tiny_model


def test_cli_result_equals_api_result(cli: Cli, inputs: Inputs) -> None:
    from torchballet.body import ArmBody, Camera
    from torchballet.data.video import read_video
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.track import Tracker

    res = cli(inputs.track("--seed", "4"))
    assert res.code == 0, res.err
    doc = json.loads((inputs.root / "out" / "track.json").read_text())
    frames, fps = read_video(inputs.video)
    body = ArmBody()
    lik = ImageLikelihood(body, Camera.fit_to_image(body, frames.shape[-2], frames.shape[-1]))
    init = torch.tensor(json.loads(inputs.init.read_text()))
    api = Tracker(tiny_model(), lik, n_particles=8, seed=4).track(frames, init)
    torch.testing.assert_close(torch.tensor(doc["angles"]), api.angles[0], rtol=0, atol=1e-6)
    assert doc["frames"] == 5 and doc["fps"] == fps and doc["seed"] == 4
    npz = np.load(inputs.root / "out" / "track.npz")
    np.testing.assert_allclose(npz["angles"], api.angles[0].numpy(), atol=1e-6)


def test_cli_never_reads_the_whole_video(
    cli: Cli,
    inputs: Inputs,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def whole(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("track must stream frames, not read the whole video")

    monkeypatch.setattr("torchballet.data.video.read_video", whole)
    argv = inputs.track()
    argv[1] = str(inputs.mp4)
    res = cli(argv)
    assert res.code == 0, res.err


def overlay_of(out: Path) -> Path:
    """The overlay video ``track`` wrote into ``out`` (its suffix depends on OpenCV)."""
    videos = [p for p in out.iterdir() if p.name.startswith("overlay.")]
    assert len(videos) == 1, videos
    return videos[0]


@pytest.mark.parametrize("fps", [None, "12.5"])
def test_overlay_has_every_frame_side_by_side(cli: Cli, inputs: Inputs, fps: str | None) -> None:
    from torchballet.report.video import browser_video_format, caption_height

    argv = inputs.track(*(["--fps", fps] if fps else []))
    argv[1] = str(inputs.mp4)
    assert cli(argv).code == 0
    video = overlay_of(inputs.root / "out")
    fmt = browser_video_format()
    assert fmt is not None and video.name == "overlay" + fmt.suffix
    cap = cv2.VideoCapture(str(video))
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    rate = cap.get(cv2.CAP_PROP_FPS)
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    # the frame beside a square top view, under the caption strip
    assert n == 5 and (h, w) == (caption_height(64 + 48) + 48, 64 + 48)
    assert rate == pytest.approx(float(fps) if fps else 25.0)


def test_track_output_is_complete_unit(cli: Cli, inputs: Inputs) -> None:
    from torchballet.commands.track import OUTPUT_FILES

    assert cli(inputs.track()).code == 0
    out: Path = inputs.root / "out"
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(
        ["track.npz", "track.json", overlay_of(out).name, "primitive_probs.png", "report.html",
         "confidence.png", "segments.png", "primitives.png"]
    )
    assert set(written) <= set(OUTPUT_FILES)
    assert [p.name for p in inputs.root.iterdir() if p.name.startswith(".")] == []
