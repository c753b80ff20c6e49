"""What the HTML report costs, and the overlay video's bit rate against its quality.

Renders a synthetic ballet clip (320 x 240, ``--frames`` frames), tracks it with a
small learned model, then

* times writing the report (:func:`torchballet.report.html.write_html_report`: overlay
  video, four figures, the page) against the baseline in the same run, what
  ``torchballet track --no-report`` writes (the overlay video and
  ``primitive_probs.png``), each ``--repeats`` times (median);
* encodes the same annotated overlay frames with the probed codec at several bits per
  pixel (:data:`torchballet.report.video.BITS_PER_PIXEL`), with OpenCV's default bit
  rate as the baseline, and gives each file's size and its mean absolute error
  (0-255 levels) against the frames before encoding.

Prints JSON::

    OMP_NUM_THREADS=1 python benchmarks/bench_report.py
    OMP_NUM_THREADS=1 python benchmarks/bench_report.py --frames 40 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--particles", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)

    from torchballet.body import ArmBody, Camera
    from torchballet.data import synthetic_ballet
    from torchballet.learn import fit_clips
    from torchballet.likelihood import ImageLikelihood
    from torchballet.render import render_video
    from torchballet.report import video as rv
    from torchballet.report.html import write_html_report
    from torchballet.report.track_figures import display_names, frame_labels, plot_primitive_probs
    from torchballet.track import Tracker

    body = ArmBody()
    cam = Camera.fit_to_image(body, 240, 320)
    model = fit_clips(synthetic_ballet(n_sequences=4, seed=0))
    clip = synthetic_ballet(n_sequences=1, seed=1000)[0]
    truth = clip.angles[: args.frames]
    frames = render_video(truth, body, cam, height=240, width=320, seed=0)
    res = Tracker(model, ImageLikelihood(body, cam), n_particles=args.particles, seed=0).track(
        frames, truth[0], progress=False)
    names = display_names(model, body)
    labels = frame_labels(res, names)
    fmt = rv.browser_video_format()

    def no_report(d: Path) -> None:
        rv.write_overlay_video(d, frames, res.angles[0], body, cam, fps=25.0, labels=labels,
                               confidence=None if res.confidence is None else res.confidence[0])
        assert res.primitive_probs is not None
        plot_primitive_probs(d / "primitive_probs.png", res.primitive_probs[0], names)

    def report(d: Path) -> None:
        write_html_report(d, frames, res, model, body, cam, fps=25.0, names=names)

    out: dict[str, object] = {
        "frames": args.frames, "size": "320x240", "particles": args.particles,
        "codec": None if fmt is None else fmt.codec, "opencv": cv2.__version__,
        "machine": platform.machine(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        times: dict[str, list[float]] = {"no_report_baseline": [], "report": []}
        for i in range(args.repeats + 1):  # the first round warms up (imports, caches)
            for name, fn in (("no_report_baseline", no_report), ("report", report)):
                d = Path(tmp) / f"{name}{i}"
                d.mkdir()
                t0 = time.perf_counter()
                fn(d)
                if i:
                    times[name].append(time.perf_counter() - t0)
        out["seconds_median"] = {k: round(statistics.median(v), 3) for k, v in times.items()}
        out["report_extra_seconds"] = round(
            statistics.median(times["report"]) - statistics.median(times["no_report_baseline"]), 3)
        if fmt is not None:
            ref = Path(tmp) / "ref"
            ref.mkdir()
            # the annotated frames before encoding: key frames of every frame, one PNG each
            composites = []
            for t in range(args.frames):
                rv.write_overlay_video(ref, frames[t : t + 1], res.angles[0, t : t + 1], body,
                                       cam, fps=25.0, labels=[[arm[t]] for arm in labels],
                                       video_format=None)
                composites.append(cv2.imread(str(ref / rv.KEY_FRAMES_FILE)))
            h, w = composites[0].shape[:2]
            rows = []
            for bpp in (None, 0.1, 0.2, 0.5, 1.0):
                path = Path(tmp) / f"v{bpp}{fmt.suffix}"
                if bpp is None:  # baseline: OpenCV's own default bit rate
                    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fmt.fourcc),
                                             25.0, (w, h))
                else:
                    rv.BITS_PER_PIXEL = bpp
                    writer = rv._open_writer(path, fmt, 25.0, (w, h))
                for img in composites:
                    writer.write(img)
                writer.release()
                cap = cv2.VideoCapture(str(path))
                err = []
                for img in composites:
                    ok, got = cap.read()
                    assert ok
                    err.append(float(np.abs(got.astype(np.float64) - img).mean()))
                cap.release()
                rows.append({"bits_per_pixel": bpp if bpp is not None else "opencv default",
                             "kbytes_per_second": round(path.stat().st_size / 1024
                                                        / (args.frames / 25.0), 1),
                             "mean_abs_error": round(statistics.mean(err), 2)})
            out["bit_rate"] = rows
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
