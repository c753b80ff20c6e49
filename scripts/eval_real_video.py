"""The real dance video end to end: automatic (or clicked) initialisation, tracking, glove check.

Initialises on frame 0 (automatically, or from ``--keypoints kp.json``), tracks
``--frames`` frames with the default mixture, and compares the tracked wrists with
the centroids of the dancer's yellow (right) and red (left) gloves, in % of the arm
length; the baseline holds the first frame's pose throughout. Writes overlay PNGs of
a few frames (model in green, glove centroids as circles) and, with ``--report``, the
HTML report into ``--out``. Prints JSON.

    python scripts/eval_real_video.py --frames 300 --out /tmp/real
    python scripts/eval_real_video.py --keypoints kp.json --frames 786 --out /tmp/r --report

The model is learned on CMU 05_02-05_06 unless ``--model`` gives one.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import torch

from torchballet.evaluate.real_video import cmu_model, evaluate_real_video, write_overlays
from torchballet.evaluate.tracking import default_cache_dir

REPO = Path(__file__).resolve().parents[1]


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
    from torchballet.commands.init import read_keypoints_json
    from torchballet.learn.model import MotionModel

    model = (MotionModel.load(args.model) if args.model
             else cmu_model(args.cmu, cache=default_cache_dir()))
    kp = read_keypoints_json(args.keypoints) if args.keypoints else None
    summary, art = evaluate_real_video(args.video, model, frames=args.frames,
                                       particles=args.particles, keypoints=kp, seed=args.seed)
    summary.update(video=args.video, model_primitives=model.n_primitives)
    if args.out:
        summary["overlays"] = write_overlays(args.out, art)
        if args.report:
            from torchballet.body import ArmBody
            from torchballet.data.video import iter_frames
            from torchballet.report.html import write_html_report

            frames = itertools.islice(iter_frames(args.video), summary["frames"])
            page = write_html_report(
                Path(args.out) / "report", frames, art["result"], model, ArmBody(),
                art["camera"], fps=25.0, n_particles=args.particles,
                title="torchballet: real dance video",
                notes=[f"initialisation: {summary['init']}"])
            summary["report"] = str(page)
    text = json.dumps(summary, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)


if __name__ == "__main__":
    main()
