"""One self-contained HTML report of a tracked video (issue 12).

:func:`write_html_report` writes into a folder ``report.html`` and the files it
shows, all side by side (relative links, no scripts or styles from the network):

* ``overlay.webm`` (or ``overlay.mp4``): the video with the fitted model drawn on it,
  a legend, the frame number and, per arm, the current primitive's readable name and
  the confidence;
* ``primitive_probs.png``: per arm the share of particles in each primitive over time
  (the paper's Fig. 6) with a colour bar, and the true segments beneath when known;
* ``confidence.png``: per-arm confidence over time;
* ``segments.png``: the segmentation timeline (most probable primitive per frame),
  above the truth when known;
* ``primitives.png``: the learned primitives as rows of stick figures.

Browsers play H.264 in MP4 and VP8/VP9 in WebM; OpenCV's ``VideoWriter`` offers
whichever its FFmpeg build has. :func:`browser_video_format` tries VP8 WebM
(``VP80``), then H.264 MP4 (``avc1``), and falls back to MPEG-4 part 2 (``mp4v``,
which most browsers do not play; the report then says so and links the file).
"""

from __future__ import annotations

import functools
import html
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError, ShapeError
from torchballet.learn.model import MotionModel
from torchballet.track.result import TrackResult

__all__ = ["REPORT_FILES", "browser_video_format", "write_html_report", "annotate_frame"]

#: The files :func:`write_html_report` may write (one of the two videos).
REPORT_FILES = ("report.html", "overlay.webm", "overlay.mp4", "primitive_probs.png",
                "confidence.png", "segments.png", "primitives.png")
_ARM_NAMES = ("right arm", "left arm")
_ARM_BGR = ((38, 64, 242), (242, 115, 38))  # the overlay's red and blue, OpenCV order
_FORMATS = ((".webm", "VP80", "video/webm", True), (".mp4", "avc1", "video/mp4", True),
            (".mp4", "mp4v", "video/mp4", False))


@functools.lru_cache(maxsize=1)
def browser_video_format() -> tuple[str, str, str, bool]:
    """The best video format this OpenCV can write.

    Returns:
        ``(suffix, fourcc, mime type, plays in browsers)``, e.g.
        ``(".webm", "VP80", "video/webm", True)``.
    """
    frame = np.zeros((32, 32, 3), np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        for suffix, fourcc, mime, plays in _FORMATS:
            path = os.path.join(tmp, "probe" + suffix)
            writer = cv2.VideoWriter(path, cv2.VideoWriter.fourcc(*fourcc), 25.0, (32, 32))
            ok = writer.isOpened()
            if ok:
                writer.write(frame)
            writer.release()
            if ok and os.path.getsize(path) > 0:
                return suffix, fourcc, mime, plays
    raise ConfigError("OpenCV can write none of VP8 WebM, H.264 MP4 or MPEG-4 MP4 here")


def _colours(k: int) -> np.ndarray:
    """``k`` distinct RGB colours in [0, 1], ``(k, 3)``."""
    from matplotlib import colormaps

    cmap = colormaps["tab20"] if k > 10 else colormaps["tab10"]
    return np.array([cmap(i % cmap.N)[:3] for i in range(k)])


def annotate_frame(
    image: np.ndarray, frame: int, names: Sequence[str], confidence: Sequence[float] | None
) -> np.ndarray:
    """Draw the legend, the frame number and each arm's primitive on an overlay frame.

    Args:
        image: uint8 BGR ``(H, W, 3)``, modified in place and returned.
        frame: the frame number shown.
        names: per arm the current primitive's readable name (``A`` strings).
        confidence: per arm the confidence in ``[0, 1]``, or ``None``.

    Returns:
        ``image``.
    """
    h, w = image.shape[:2]
    size = max(0.35, min(0.6, w / 900.0))
    thick = 1
    line = int(22 * size / 0.5)

    def text(s: str, x: int, y: int, colour: tuple[int, int, int]) -> None:
        cv2.putText(image, s, (x, y), cv2.FONT_HERSHEY_SIMPLEX, size, (0, 0, 0), thick + 2,
                    cv2.LINE_AA)
        cv2.putText(image, s, (x, y), cv2.FONT_HERSHEY_SIMPLEX, size, colour, thick,
                    cv2.LINE_AA)

    text(f"frame {frame}", 6, line, (255, 255, 255))
    for a, name in enumerate(names):
        conf = "" if confidence is None else f" ({100 * float(confidence[a]):.0f}%)"
        text(f"{_ARM_NAMES[a]}: {name}{conf}", 6, line * (2 + a), _ARM_BGR[a])
    text("green: body model", 6, h - 8, (64, 255, 26))
    return image


def _frames_of(video: Any) -> Iterable[torch.Tensor]:
    if isinstance(video, torch.Tensor):
        if video.dim() != 4 or video.shape[1] != 3:
            raise ShapeError(f"frames must be (T, 3, H, W), got {tuple(video.shape)}")
        return (video[t] for t in range(video.shape[0]))
    return video


def _write_overlay(path: Path, fourcc: str, video: Any, angles: torch.Tensor, body: ArmBody,
                   camera: Camera, fps: float, names: list[list[str]],
                   confidence: torch.Tensor | None) -> int:
    """Write the annotated overlay video; returns the number of frames written."""
    from torchballet.render.overlay import draw_overlay

    writer: cv2.VideoWriter | None = None
    n = 0
    try:
        for t, frame in enumerate(_frames_of(video)):
            if t >= angles.shape[0]:
                break
            if frame.dtype == torch.uint8:
                frame = frame.float() / 255.0
            over = draw_overlay(frame[None].float().clamp(0, 1), angles[t], body, camera)[0]
            img = (over.permute(1, 2, 0).numpy()[:, :, ::-1] * 255.0 + 0.5).astype(np.uint8)
            img = np.ascontiguousarray(img)
            conf = None if confidence is None else confidence[t].tolist()
            annotate_frame(img, t, [names[a][t] for a in range(2)], conf)
            if writer is None:
                h, w = img.shape[:2]
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), float(fps),
                                         (w, h))
                if not writer.isOpened():
                    raise ConfigError(f"{path}: OpenCV could not open a {fourcc} writer")
            writer.write(img)
            n += 1
    finally:
        if writer is not None:
            writer.release()
    return n


def _plot_probs(path: Path, probs: torch.Tensor, names: list[str],
                truth: Sequence[Sequence[tuple[int, int, Any]]] | None, fps: float) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t_len, _, k = probs.shape
    rows = 2 + (2 if truth is not None else 0)
    ratios = [4, 4] + ([0.6, 0.6] if truth is not None else [])
    fig = Figure(figsize=(11, 1.2 + 0.22 * k * 2 + (0.8 if truth is not None else 0)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    im = None
    for a in range(2):
        ax = axes[a]
        im = ax.imshow(probs[:, a].T.numpy(), aspect="auto", origin="lower", cmap="viridis",
                       vmin=0.0, vmax=1.0, interpolation="nearest",
                       extent=(-0.5, t_len - 0.5, -0.5, k - 0.5))
        ax.set_yticks(range(k))
        ax.set_yticklabels(names, fontsize=6)
        ax.set_ylabel(_ARM_NAMES[a], fontsize=8)
    if truth is not None:
        labels = sorted({str(lab) for arm in truth for _, _, lab in arm})
        col = dict(zip(labels, _colours(len(labels))))
        for a in range(2):
            ax = axes[2 + a]
            for s, e, lab in truth[a]:
                ax.axvspan(s - 0.5, e - 0.5, color=col[str(lab)], lw=0)
                if e - s > 0.04 * t_len:
                    ax.text((s + e) / 2, 0.5, str(lab)[:18], ha="center", va="center",
                            fontsize=6, transform=ax.get_xaxis_transform())
            ax.set_yticks([])
            ax.set_ylabel(f"true\n{_ARM_NAMES[a].split()[0]}", fontsize=7)
    axes[-1].set_xlabel(f"frame ({fps:g} frames/s)")
    axes[0].set_title("share of particles in each primitive (Fig. 6)", fontsize=9)
    assert im is not None
    fig.colorbar(im, ax=list(axes[:2]), fraction=0.025, pad=0.01, label="probability")
    fig.savefig(path, dpi=100, bbox_inches="tight")


def _plot_confidence(path: Path, confidence: torch.Tensor | None, ess: torch.Tensor,
                     n_particles: int | None) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 2.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if confidence is not None:
        for a in range(confidence.shape[1]):
            ax.plot(confidence[:, a].numpy(), lw=1, color=np.array(_ARM_BGR[a][::-1]) / 255,
                    label=_ARM_NAMES[a])
        ax.set_ylabel("confidence")
        what = "per-arm confidence (posterior spread of elbow and wrist)"
    else:
        scale = float(n_particles) if n_particles else float(ess.max())
        ax.plot((ess / scale).numpy(), lw=1, color="k", label="ESS / P")
        ax.set_ylabel("ESS / P")
        what = "effective sample size (no confidence in this result)"
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("frame")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(what, fontsize=9)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return what


def _plot_segments(path: Path, segments: Sequence[Sequence[tuple[int, int, int]]],
                   names: list[str], n_frames: int,
                   truth: Sequence[Sequence[tuple[int, int, Any]]] | None) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    cols = _colours(len(names))
    rows = [(f"{_ARM_NAMES[a]}", segments[a], True) for a in range(2)]
    if truth is not None:
        rows += [(f"true {_ARM_NAMES[a]}", truth[a], False) for a in range(2)]
    fig = Figure(figsize=(11, 0.55 * len(rows) + 1.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    truth_labels = sorted({str(lab) for _, segs, ours in rows if not ours for _, _, lab in segs})
    tcol = dict(zip(truth_labels, _colours(len(truth_labels))))
    for r, (_, segs, ours) in enumerate(rows):
        y = len(rows) - 1 - r
        for s, e, lab in segs:
            c = cols[int(lab)] if ours else tcol[str(lab)]
            ax.barh(y, e - s, left=s - 0.5, height=0.8, color=c, lw=0)
            if e - s > 0.06 * n_frames:
                text = names[int(lab)] if ours else str(lab)
                ax.text((s + e) / 2, y, text[:22], ha="center", va="center", fontsize=6)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([name for name, _, _ in reversed(rows)], fontsize=7)
    ax.set_xlim(-0.5, n_frames - 0.5)
    ax.set_xlabel("frame")
    used = sorted({int(lab) for _, segs, ours in rows if ours for _, _, lab in segs})
    ax.legend(handles=[Patch(color=cols[k], label=names[k]) for k in used], fontsize=6,
              loc="upper center", bbox_to_anchor=(0.5, -0.35), ncol=3, frameon=False)
    ax.set_title("segmentation: most probable primitive per frame", fontsize=9)
    fig.savefig(path, dpi=100, bbox_inches="tight")


def _names_per_frame(result: TrackResult, names: list[str], video: int) -> list[list[str]]:
    t_len = result.n_frames
    if result.primitive_probs is None:
        return [["(no primitives: constant velocity)"] * t_len for _ in range(2)]
    best = result.primitive_probs[video].argmax(-1)  # (T, A)
    return [[names[int(k)] for k in best[:, a].tolist()] for a in range(2)]


def write_html_report(
    out: str | os.PathLike[str],
    frames: Any,
    result: TrackResult,
    model: MotionModel,
    body: ArmBody,
    camera: Camera,
    *,
    fps: float = 25.0,
    title: str = "torchballet tracking report",
    true_segments: Sequence[Sequence[tuple[int, int, Any]]] | None = None,
    names: Sequence[str] | None = None,
    video: int = 0,
    n_particles: int | None = None,
    notes: Sequence[str] = (),
) -> Path:
    """Write ``report.html`` and its figures and overlay video into ``out``.

    Args:
        out: the folder (created; existing report files in it are replaced).
        frames: the video's frames, :math:`(T, 3, H, W)` float in ``[0, 1]`` or uint8,
            or an iterable of :math:`(3, H, W)` frames (read once, one at a time).
        result: the tracker's result (video ``video`` of it is reported).
        model: the motion model tracked with.
        body: the body model.
        camera: the video's camera.
        fps: frames per second of the video.
        title: the page's title.
        true_segments: per arm the true ``(start, end, label)`` segments, if known.
        names: readable primitive names; default
            :func:`torchballet.learn.naming.primitive_names` of the model.
        video: which of the result's ``B`` videos.
        n_particles: the tracker's ``P`` (labels the ESS plot when there is no
            confidence).
        notes: extra lines shown under the title (escaped).

    Returns:
        the path of ``report.html``.

    Raises:
        ConfigError: ``fps`` not positive, or ``names`` not one per primitive.
    """
    from torchballet.learn.naming import primitive_names
    from torchballet.report.primitive_figures import plot_primitives

    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"fps must be a positive number, got {fps}")
    prims = model.primitives
    label = list(names) if names is not None else primitive_names(
        [p.mean for p in prims], [p.kind for p in prims], body=body)
    if len(label) != len(prims):
        raise ConfigError(f"{len(label)} names for K={len(prims)} primitives")
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    suffix, fourcc, mime, plays = browser_video_format()
    video_name = "overlay" + suffix
    for other in ("overlay.webm", "overlay.mp4"):
        if other != video_name and (folder / other).exists():
            (folder / other).unlink()
    angles = result.angles[video].detach().float()
    conf = None if result.confidence is None else result.confidence[video].detach().float()
    per_frame = _names_per_frame(result, label, video)
    n_video = _write_overlay(folder / video_name, fourcc, frames, angles, body, camera, fps,
                             per_frame, conf)
    figures: list[tuple[str, str, str]] = []
    if result.primitive_probs is not None:
        _plot_probs(folder / "primitive_probs.png", result.primitive_probs[video].float(), label,
                    true_segments, fps)
        figures.append(("primitive_probs.png", "Primitive probabilities",
                        "Per arm, the share of particles in each learned primitive at each frame "
                        "(the colour bar gives the probability)"
                        + ("; beneath, the true segments." if true_segments else ".")))
    what = _plot_confidence(folder / "confidence.png", conf, result.ess[video].float(),
                            n_particles)
    figures.append(("confidence.png", "Confidence over time", what.capitalize() + "."))
    _plot_segments(folder / "segments.png", result.segments[video], label, result.n_frames,
                   true_segments)
    figures.append(("segments.png", "Segmentation timeline",
                    "The most probable primitive of each arm per frame"
                    + (", above the truth." if true_segments else ".")))
    plot_primitives(model, folder / "primitives.png", names=label, body=body)
    figures.append(("primitives.png", "Learned primitives",
                    "Each primitive's mean trajectory as stick figures (red right arm, "
                    "blue left arm)."))
    summary = {
        "frames": result.n_frames,
        "frames in the video file": n_video,
        "frames per second": fps,
        "primitives": len(prims),
        "camera": f"scale {camera.scale:.1f} px/m, centre ({camera.center[0]:.1f}, "
                  f"{camera.center[1]:.1f}) px, yaw {math.degrees(camera.yaw):.0f} deg",
    }
    if conf is not None:
        summary["mean confidence (right, left)"] = ", ".join(
            f"{float(v):.2f}" for v in conf.mean(0))
        summary["frames with confidence < 0.5"] = int((conf.amin(-1) < 0.5).sum())
    doc = _page(title, notes, video_name, mime, plays, fourcc, summary, figures)
    (folder / "report.html").write_text(doc, encoding="utf-8")
    return folder / "report.html"


def _page(title: str, notes: Sequence[str], video: str, mime: str, plays: bool, fourcc: str,
          summary: dict[str, Any], figures: list[tuple[str, str, str]]) -> str:
    e = html.escape
    rows = "\n".join(f"<tr><th>{e(str(k))}</th><td>{e(str(v))}</td></tr>"
                     for k, v in summary.items())
    codec = ("" if plays else
             f"<p class='warn'>This OpenCV offers no browser codec (VP8 WebM, H.264); the "
             f"video is MPEG-4 part 2 ({e(fourcc)}): download it and play it with a "
             f"desktop player.</p>")
    figs = "\n".join(
        f"<section><h2>{e(name)}</h2><p>{e(text)}</p>"
        f"<img src=\"{e(src)}\" alt=\"{e(name)}\"></section>" for src, name, text in figures)
    note = "".join(f"<p>{e(n)}</p>" for n in notes)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{e(title)}</title>
<style>
body {{ font-family: sans-serif; max-width: 1150px; margin: 1em auto; color: #222; }}
img, video {{ max-width: 100%; }}
table {{ border-collapse: collapse; }} th, td {{ text-align: left; padding: 2px 10px; }}
th {{ color: #555; font-weight: normal; }} .warn {{ color: #a00; }}
</style>
</head>
<body>
<h1>{e(title)}</h1>
{note}
<table>
{rows}
</table>
<section>
<h2>Tracked video</h2>
<p>The body model at the tracked pose on every frame (green outline; red right arm,
blue left arm), with the frame number and each arm's current primitive
(confidence in brackets). Video: {e(fourcc)} ({e(mime)}).
<a href="{e(video)}">Download</a>.</p>
{codec}
<video controls preload="metadata">
<source src="{e(video)}" type="{e(mime)}">
</video>
</section>
{figs}
<p><small>Written by torchballet.</small></p>
</body>
</html>
"""
