"""One self-contained HTML report of a tracked video (issue 12).

:func:`write_html_report` writes into a folder ``report.html`` and the files it
shows, side by side (relative links; no scripts, fonts or styles from the network),
so the folder can be moved or sent as it is:

* ``overlay.webm`` (or ``.mp4`` / ``.avi``, :mod:`torchballet.report.video`): the
  video with the fitted model drawn on it, a top view, the frame number and, per arm,
  the current primitive's readable name and the confidence; ``overlay_frames.png``
  (key frames) instead or besides when no browser codec could be written;
* ``primitive_probs.png``: per arm the share of particles in each primitive over time
  (the paper's Fig. 6) with a colour bar, the true segments beneath when known;
* ``confidence.png``: per-arm confidence over time, and the free mode's probability;
* ``segments.png``: the segmentation timeline (most probable primitive per frame),
  above the truth when known;
* ``primitives.png``: the learned primitives as rows of stick figures
  (:func:`~torchballet.report.primitive_figures.plot_primitives`).

The page names the video's codec: the first of VP8 WebM, H.264 MP4 and Motion JPEG
AVI that this OpenCV's writer opens, found at run time
(:func:`~torchballet.report.video.browser_video_format`).
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel
from torchballet.report.track_figures import (
    TrueSegments,
    display_names,
    frame_labels,
    plot_confidence,
    plot_primitive_probs,
    plot_segments,
)
from torchballet.report.video import (
    KEY_FRAMES_FILE,
    VIDEO_FORMATS,
    OverlayVideo,
    VideoFormat,
    annotate_frame,
    browser_video_format,
    write_overlay_video,
)
from torchballet.track.result import TrackResult

__all__ = ["REPORT_FILES", "browser_video_format", "write_html_report", "annotate_frame"]

#: Every file :func:`write_html_report` may write (one overlay video at most).
REPORT_FILES = (
    "report.html",
    *("overlay" + f.suffix for f in VIDEO_FORMATS),
    KEY_FRAMES_FILE,
    "primitive_probs.png",
    "confidence.png",
    "segments.png",
    "primitives.png",
)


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
    true_segments: TrueSegments | None = None,
    names: Sequence[str] | None = None,
    video: int = 0,
    n_particles: int | None = None,
    notes: Sequence[str] = (),
    details: Mapping[str, Any] | None = None,
    extra_figures: Sequence[tuple[str, str, str]] = (),
    data_files: Sequence[tuple[str, str]] = (),
    video_format: VideoFormat | None | str = "auto",
    source: str = "the video",
) -> Path:
    """Write ``report.html``, its figures and the overlay video into ``out``.

    Args:
        out: the folder (created; report files of an earlier report in it are replaced,
            the other files are left alone).
        frames: the video's frames, :math:`(T, 3, H, W)` float in ``[0, 1]`` or uint8,
            or an iterable of :math:`(3, H, W)` frames (read once, a chunk at a time).
        result: the tracker's result (video ``video`` of it is reported).
        model: the motion model tracked with.
        body: the body model.
        camera: the video's camera.
        fps: frames per second of the overlay video.
        title: the page's title.
        true_segments: per arm the true ``(start, end, label)`` segments (end
            exclusive), if known.
        names: primitive names; default :func:`~torchballet.report.track_figures.display_names`.
        video: which of the result's ``B`` videos.
        n_particles: the tracker's ``P`` (shown; labels the ESS plot when there is no
            confidence).
        notes: lines shown under the title (escaped).
        details: more rows of the summary table (keys and values shown as text).
        extra_figures: more ``(file, heading, caption)`` sections; each file must be in
            ``out`` already.
        data_files: ``(file, what it holds)`` of data beside the page (in ``out``
            already), linked from it.
        video_format: ``"auto"`` (:func:`browser_video_format`), a
            :class:`~torchballet.report.video.VideoFormat`, or ``None`` (key frames only).
        source: the frames' name in error messages.

    Returns:
        the path of ``report.html``.

    Raises:
        ConfigError: ``fps`` not positive, ``names`` not one per primitive, an extra
            figure missing.
        ShapeError: fewer or more frames than the result has.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"fps must be a positive number, got {fps}")
    label = list(names) if names is not None else display_names(model, body)
    if len(label) != model.n_primitives:
        raise ConfigError(f"{len(label)} names for K={model.n_primitives} primitives")
    folder = Path(out)
    for src in [f for f, _, _ in extra_figures] + [f for f, _ in data_files]:
        if not (folder / src).is_file():
            raise ConfigError(f"{src} (an extra figure or data file) is not in {folder}")
    folder.mkdir(parents=True, exist_ok=True)
    for name in REPORT_FILES:  # an earlier report's files (another codec, other dynamics)
        if (folder / name).is_file():
            (folder / name).unlink()
    t_len = result.n_frames
    conf = None if result.confidence is None else result.confidence[video].detach().float()
    free = None if result.free_probs is None else result.free_probs[video].detach().float()
    overlay = write_overlay_video(
        folder, frames, result.angles[video], body, camera, fps=fps,
        labels=frame_labels(result, label, video), confidence=conf,
        video_format=video_format, source=source)
    figures: list[tuple[str, str, str]] = []
    if result.primitive_probs is not None:
        plot_primitive_probs(folder / "primitive_probs.png", result.primitive_probs[video], label,
                             free_probs=free, true_segments=true_segments, fps=fps)
        figures.append((
            "primitive_probs.png", "Primitive probabilities",
            "Per arm, the share of particles in each learned primitive at each frame; the "
            "colour bar gives the probability" + ("; the top row is the free mode" if free
                                                   is not None else "")
            + ("; beneath, the true segments." if true_segments else ".")))
    what = plot_confidence(folder / "confidence.png", conf, free_probs=free,
                           ess=result.ess[video], n_particles=n_particles,
                           degenerate=result.degenerate[video])
    figures.append(("confidence.png", "Confidence over time", what))
    if result.primitive_probs is not None:
        plot_segments(folder / "segments.png", result.segments[video], label, t_len,
                      true_segments=true_segments)
        figures.append((
            "segments.png", "Segmentation timeline",
            "Each arm's most probable primitive per frame, numbered as in the legend"
            + (", above the true segments" if true_segments else "")
            + " (the segments of track.json; a segment's end frame is exclusive)."))
    from torchballet.report.primitive_figures import plot_primitives

    plot_primitives(model, folder / "primitives.png", names=label, body=body,
                    columns=2 if model.n_primitives > 3 else 1)
    figures.append(("primitives.png", "Learned primitives",
                    "Each primitive of the model: its mean trajectory from start to end as "
                    "stick figures (red right arm, blue left arm)."))
    figures.extend(extra_figures)
    summary: dict[str, Any] = {
        "frames": t_len,
        "frames per second": f"{fps:g}",
        "primitives": model.n_primitives,
    }
    if n_particles is not None:
        summary["particles"] = n_particles
    summary["camera"] = (f"{camera.scale:.1f} px/m, neck at ({camera.center[0]:.1f}, "
                         f"{camera.center[1]:.1f}) px, yaw {math.degrees(camera.yaw):.0f} deg")
    if conf is not None:
        summary["mean confidence (right, left)"] = ", ".join(f"{float(v):.2f}"
                                                            for v in conf.mean(0))
        summary["frames with an arm's confidence < 0.5"] = int((conf.amin(-1) < 0.5).sum())
    summary["frames where no particle fitted"] = int(result.degenerate[video].sum())
    summary.update(details or {})
    doc = _page(title, notes, overlay, summary, figures, label, result.primitive_probs is None,
                data_files)
    (folder / "report.html").write_text(doc, encoding="utf-8")
    return folder / "report.html"


def _video_section(overlay: OverlayVideo) -> str:
    e = html.escape
    intro = ("<p>The body model at the tracked pose on every frame (green outline; red "
             "right arm, blue left arm), beside the arms seen from above, with the frame "
             "number and each arm's current primitive and confidence above.</p>")
    fmt = overlay.format
    if overlay.path is None or fmt is None:
        return (f"{intro}<p class='warn'>This OpenCV could write no video (none of "
                f"{e(', '.join(f.codec for f in VIDEO_FORMATS))}): key frames only.</p>"
                f"<img src=\"{e(KEY_FRAMES_FILE)}\" alt=\"key frames of the overlay\">")
    name = overlay.path.name
    codec = (f"<p>Video: {e(fmt.codec)} ({e(fmt.fourcc)}, {overlay.frames} frames), the "
             f"best format OpenCV's video writer offered here; <a href=\"{e(name)}\">"
             f"{e(name)}</a>.</p>")
    if not fmt.plays_in_browser:
        return (f"{intro}{codec}<p class='warn'>Browsers do not play {e(fmt.codec)} (this "
                f"OpenCV writes neither VP8 WebM nor H.264 MP4): download the video and play "
                f"it with a desktop player. Key frames:</p>"
                f"<img src=\"{e(KEY_FRAMES_FILE)}\" alt=\"key frames of the overlay\">")
    width = f" style=\"width: {int(1.6 * overlay.width)}px\"" if overlay.width else ""
    return (f"{intro}{codec}<video controls preload=\"auto\"{width}>"
            f"<source src=\"{e(name)}\" type=\"{e(fmt.mime)}\">"
            f"Your browser cannot play {e(fmt.codec)}: <a href=\"{e(name)}\">download "
            f"it</a>.</video>")


def _page(title: str, notes: Sequence[str], overlay: OverlayVideo, summary: Mapping[str, Any],
          figures: list[tuple[str, str, str]], names: Sequence[str], no_primitives: bool,
          data_files: Sequence[tuple[str, str]]) -> str:
    import torchballet

    e = html.escape
    rows = "\n".join(f"<tr><th>{e(str(k))}</th><td>{e(str(v))}</td></tr>"
                     for k, v in summary.items())
    note = "\n".join(f"<p>{e(n)}</p>" for n in notes)
    figs = "\n".join(
        f"<section><h2>{e(name)}</h2><p>{e(text)}</p>"
        f"<img src=\"{e(src)}\" alt=\"{e(name)}\"></section>" for src, name, text in figures)
    cv = ("<p class='warn'>Tracked with constant-velocity dynamics: no primitives, so no "
          "primitive probabilities or segmentation.</p>" if no_primitives else "")
    prims = "".join(f"<li value=\"{k}\">{e(n)}</li>" for k, n in enumerate(names))
    data = "".join(f"<li><a href=\"{e(f)}\">{e(f)}</a>: {e(what)}</li>" for f, what in data_files)
    data = f"<section><h2>Data</h2><ul>{data}</ul></section>" if data else ""
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{e(title)}</title>
<style>
body {{ font-family: sans-serif; max-width: 1100px; margin: 1em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }}
img, video {{ max-width: 100%; height: auto; display: block; }}
video {{ background: #000; }}
h2 {{ margin-top: 1.6em; border-bottom: 1px solid #ddd; }}
table {{ border-collapse: collapse; }} th, td {{ text-align: left; padding: 1px 12px 1px 0; }}
th {{ color: #555; font-weight: normal; }} .warn {{ color: #a00; }}
ol {{ columns: 2; font-size: 90%; }}
</style>
</head>
<body>
<h1>{e(title)}</h1>
{note}
<table>
{rows}
</table>
{cv}
<section>
<h2>Tracked video</h2>
{_video_section(overlay)}
</section>
{figs}
<section>
<h2>Primitive names</h2>
<ol start="0">{prims}</ol>
</section>
{data}
<p><small>Written by torchballet {e(torchballet.__version__)}.</small></p>
</body>
</html>
"""
