"""The real dance video end to end: automatic (or clicked) initialisation, tracking, glove check.

Initialises on frame 0 (automatically, or from ``--keypoints kp.json``), tracks
``--frames`` frames with the default mixture, and compares the tracked wrists with
the centroids of the dancer's yellow (right) and red (left) gloves, in % of the arm
length; the baseline holds the first frame's pose throughout. Writes overlay PNGs of
a few frames (model in green, glove centroids as circles) and, with ``--report``, the
HTML report into ``--out``. Prints JSON.

    python scripts/eval_real_video.py --frames 300 --out /tmp/real
    python scripts/eval_real_video.py --keypoints kp.json --frames 786 --report

The model is learned on CMU 05_02-05_06 unless ``--model`` gives one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import torch

from torchballet.evaluate.real_video import evaluate_real_video

REPO = Path(__file__).resolve().parents[1]


def _model(args: argparse.Namespace) -> object:
    from torchballet.data import load_amc
    from torchballet.learn import fit_clips
    from torchballet.learn.model import MotionModel

    if args.model:
        return MotionModel.load(args.model)
    cmu = Path(args.cmu)
    train = ["05_02", "05_03", "05_04", "05_05", "05_06"]
    return fit_clips([load_amc(cmu / "05.asf", cmu / f"{t}.amc").resample(25.0) for t in train])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--video", default=str(REPO.parent / "shared/data/real/dancer_part1.avi"))
    ap.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu"))
    ap.add_argument("--model", default=None, help="a model file (default: learn on CMU 05)")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--particles", type=int, default=256)
    ap.add_argument("--keypoints", default=None, help="clicked keypoints of frame 0 (JSON)")
    ap.add_argument("--out", default=None, help="folder for overlay PNGs (and the report)")
    ap.add_argument("--report", action="store_true", help="also write the HTML report")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if not Path(args.video).is_file():
        print(json.dumps({"skipped": f"video not found at {args.video}"}))
        return
    if not args.model and not (Path(args.cmu) / "05.asf").is_file():
        print(json.dumps({"skipped": f"no --model and no CMU samples at {args.cmu}"}))
        return
    model = _model(args)
    kp = None
    if args.keypoints:
        from torchballet.commands.init import read_keypoints_json

        kp = read_keypoints_json(args.keypoints)
    summary, art = evaluate_real_video(args.video, model, frames=args.frames,
                                       particles=args.particles, keypoints=kp, seed=args.seed)
    summary["video"] = args.video
    summary["model_primitives"] = model.n_primitives  # type: ignore[attr-defined]
    if args.out:
        from torchballet.body import ArmBody
        from torchballet.evaluate.real_video import hand_points
        from torchballet.render.overlay import draw_overlay

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        body, cam = ArmBody(), art["camera"]
        written = []
        for t, frame in art["snapshot_frames"].items():
            img = draw_overlay(frame[None], art["angles"][t], body, cam)[0]
            bgr = np.ascontiguousarray(
                (img.permute(1, 2, 0).numpy()[:, :, ::-1] * 255).astype(np.uint8))
            hands = hand_points(art["angles"][t], body, cam)
            for a, colour in enumerate(((0, 230, 255), (40, 40, 255))):
                g = art["gloves"][t, a]
                if torch.isfinite(g).all():
                    cv2.circle(bgr, (int(g[0]), int(g[1])), 7, colour, 2, cv2.LINE_AA)
                    h = hands[a, 1]
                    cv2.line(bgr, (int(g[0]), int(g[1])), (int(h[0]), int(h[1])), colour, 1)
            cv2.putText(bgr, f"frame {t}", (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                        (255, 255, 255), 1, cv2.LINE_AA)
            path = out / f"real_frame_{t:04d}.png"
            cv2.imwrite(str(path), bgr)
            written.append(str(path))
        summary["overlays"] = written
        if args.report:
            import itertools

            from torchballet.data.video import iter_frames
            from torchballet.report.html import write_html_report

            page = write_html_report(
                out / "report", itertools.islice(iter_frames(args.video), summary["frames"]),
                art["result"], model, body, cam, fps=25.0, n_particles=args.particles,
                title="torchballet: real dance video",
                notes=[f"initialisation: {summary['init']}"])  # type: ignore[arg-type]
            summary["report"] = str(page)
    text = json.dumps(summary, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    print("done", file=sys.stderr)


if __name__ == "__main__":
    main()
