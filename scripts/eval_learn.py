"""Evaluate the learning stage; prints JSON and a markdown table.

(a) synthetic ballet, seeds not used in tests: primitives vs true moves, boundary
    precision / recall / F1 within +-4 frames at 25 fps (one-to-one matching), frame
    accuracy after Hungarian matching of primitives to true labels;
(b) CMU subject 05 (all trials together, resampled): words, primitives, time, and a
    plot of one trial's segmentation;
(c) CMU 86_01 against its human labels: boundary P/R/F1, a predicted boundary
    matching a true one inside the label file's window [a, c]; for primitive
    boundaries and for a second MDL level (behaviours = words over primitives).

Example:
    python scripts/eval_learn.py --seeds 1000 1001 --n-sequences 4 --plots eval-out
    python scripts/eval_learn.py --no-merge --skip synthetic   # CMU only, without the merge
    python scripts/eval_learn.py --no-group --threads 1   # one primitive per MDL word
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from torchballet.data import load_amc
from torchballet.data.synthetic import synthetic_ballet
from torchballet.learn import fit_clips, mdl_vocabulary
from torchballet.learn.estimator import (
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
)

LETTERS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"


def _pool(scores: list[dict[str, float]]) -> dict[str, float]:
    m = sum(s["matched"] for s in scores)
    p = sum(s["n_pred"] for s in scores)
    t = sum(s["n_true"] for s in scores)
    prec, rec = (m / p if p else 0.0), (m / t if t else 0.0)
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"precision": prec, "recall": rec, "f1": f1, "n_pred": p, "n_true": t}


def eval_synthetic(seed: int, n_sequences: int, options: dict, plots: Path | None) -> dict:
    clips = synthetic_ballet(n_sequences, fps=25.0, seed=seed)
    t0 = time.perf_counter()
    model = fit_clips(clips, **options)
    took = time.perf_counter() - t0
    scores, pred, true = [], [], []
    for i, c in enumerate(clips):
        for a in range(2):
            segs = model.segments[2 * i + a]
            scores.append(
                boundary_scores(boundaries_of(segs), boundaries_of(c.segments[a]), tolerance=4)
            )
            pred.append(frame_labels(segs, c.n_frames))
            true.append(c.labels(a))
    true_moves = {
        lab for c in clips for arm in c.segments for _, _, lab in arm if lab.startswith("move")
    }
    true_holds = {
        lab for c in clips for arm in c.segments for _, _, lab in arm if lab.startswith("hold")
    }
    # purity of each dynamic primitive: share of its frames under its majority true label
    flat_p = np.concatenate([np.asarray(p) for p in pred])
    flat_t = np.concatenate([np.asarray(t) for t in true])
    purity = []
    for k in range(model.n_primitives):
        sel = flat_t[flat_p == k]
        if sel.size:
            _, counts = np.unique(sel, return_counts=True)
            purity.append(counts.max() / sel.size)
    # held-out segmentation with model.segment on a new clip of another seed
    test = synthetic_ballet(1, fps=25.0, seed=seed + 5000)[0]
    held = [
        boundary_scores(
            boundaries_of(model.segment(test.angles[:, a])),
            boundaries_of(test.segments[a]),
            tolerance=4,
        )
        for a in range(2)
    ]
    if plots is not None:
        from torchballet.report.learn_plots import plot_segmentation

        plot_segmentation(
            model,
            clips[0].angles[:, 0],
            plots / f"synthetic_{seed}_segmentation.png",
            segments=model.segments[0],
            truth=clips[0].segments[0],
            fps=25.0,
            title=f"synthetic ballet seed {seed}, clip 0, right arm",
        )
    n_static = sum(p.kind == "static" for p in model.primitives)
    return {
        "seed": seed,
        "frames": int(sum(c.n_frames for c in clips)),
        "fit_s": took,
        "words": len(model.vocabulary),
        "primitives": model.n_primitives,
        "dynamic": model.n_primitives - n_static,
        "static": n_static,
        "true_moves": len(true_moves),
        "true_poses": len(true_holds),
        "boundary": _pool(scores),
        "heldout_boundary": _pool(held),
        "frame_accuracy": frame_accuracy(pred, true),
        "mean_purity": float(np.mean(purity)) if purity else 0.0,
        "energy_first_last": [model.energies[0], model.energies[-1]],
    }


def eval_cmu05(cmu: Path, fps: float, options: dict, plots: Path | None) -> dict:
    trials = sorted(cmu.glob("05_*.amc"))
    t0 = time.perf_counter()
    clips = [load_amc(cmu / "05.asf", p).resample(fps) for p in trials]
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = fit_clips(clips, **options)
    took = time.perf_counter() - t0
    if plots is not None:
        from torchballet.report.learn_plots import plot_segmentation, plot_vocabulary_graph

        plot_segmentation(
            model,
            clips[0].angles[:, 0],
            plots / "cmu05_segmentation.png",
            segments=model.segments[0],
            fps=fps,
            title=f"{clips[0].name}, right arm",
        )
        plot_vocabulary_graph(model, plots / "cmu05_vocabulary_graph.png")
    n_static = sum(p.kind == "static" for p in model.primitives)
    durs = [e - s for segs in model.segments for s, e, _ in segs]
    count = Counter(k for segs in model.segments for _, _, k in segs)
    singles = {
        kind: sum(1 for k, p in enumerate(model.primitives) if p.kind == kind and count[k] == 1)
        for kind in ("dynamic", "static")
    }
    return {
        "trials": [p.stem for p in trials],
        "frames": int(sum(c.n_frames for c in clips)),
        "fps": fps,
        "load_s": t_load,
        "fit_s": took,
        "words": len(model.vocabulary),
        "vocabulary": model.vocabulary,
        "primitives": model.n_primitives,
        "dynamic": model.n_primitives - n_static,
        "static": n_static,
        "segments": len(durs),
        "mean_segment_s": float(np.mean(durs) / fps),
        "single_instance_dynamic": singles["dynamic"],
        "single_instance_static": singles["static"],
        "instances_per_primitive": float(len(durs) / max(1, model.n_primitives)),
    }


def _read_labels(path: Path) -> list[tuple[str, int, int, int]]:
    rows = []
    for line in path.read_text().splitlines()[1:]:
        parts = line.split()
        if len(parts) == 4:
            rows.append((parts[0], int(parts[1]), int(parts[2]), int(parts[3])))
    return rows


def _merge(bounds: list[int], gap: int) -> list[int]:
    out: list[int] = []
    for b in sorted(bounds):
        if not out or b - out[-1] > gap:
            out.append(b)
    return out


def eval_cmu86(cmu: Path, fps: float, options: dict, plots: Path | None) -> dict:
    clip = load_amc(cmu / "86.asf", cmu / "86_01.amc").resample(fps)
    rows = _read_labels(cmu / "86_01_labels.txt")
    scale = fps / 120.0
    # boundary between segments i and i+1 at 0-based frame b (next starts at b+1, 1-based)
    true_b = [round(b * scale) for _, _, b, _ in rows[:-1]]
    windows = [(round((a - 1) * scale), round(c * scale)) for _, a, _, c in rows[:-1]]
    t0 = time.perf_counter()
    model = fit_clips([clip], **options)
    took = time.perf_counter() - t0
    res: dict = {
        "frames": clip.n_frames,
        "fps": fps,
        "fit_s": took,
        "true_boundaries": len(true_b),
        "primitives": model.n_primitives,
        "words": len(model.vocabulary),
    }
    for a, arm in ((0, "right"), (1, "left")):
        res[f"primitive_{arm}"] = boundary_scores(
            boundaries_of(model.segments[a]), true_b, windows=windows
        )
    union = _merge(
        boundaries_of(model.segments[0]) + boundaries_of(model.segments[1]), int(fps // 2)
    )
    res["primitive_union"] = boundary_scores(union, true_b, windows=windows)
    # second MDL level: behaviours as words over primitive sentences
    if model.n_primitives <= len(LETTERS):
        sents = ["".join(LETTERS[k] for _, _, k in segs) for segs in model.segments]
        t1 = time.perf_counter()
        voc = mdl_vocabulary(sents, node_limit=options.get("node_limit", 3000))
        res["behaviour_mdl_s"] = time.perf_counter() - t1
        res["behaviour_words"] = len(voc.words)
        for a, arm in ((0, "right"), (1, "left")):
            segs, bounds, pos = model.segments[a], [], 0
            for w in voc.parses[a][:-1]:
                pos += len(w)
                bounds.append(segs[pos][0])
            res[f"behaviour_{arm}"] = boundary_scores(bounds, true_b, windows=windows)
    if plots is not None:
        from torchballet.report.learn_plots import plot_segmentation

        truth = []
        prev = 0
        for lab, _, b, _ in rows:
            end = (
                min(round(b * scale), clip.n_frames)
                if lab != rows[-1][0] or b != rows[-1][1]
                else clip.n_frames
            )
            truth.append((prev, end, lab))
            prev = end
        truth[-1] = (truth[-1][0], clip.n_frames, truth[-1][2])
        plot_segmentation(
            model,
            clip.angles[:, 0],
            plots / "cmu86_segmentation.png",
            segments=model.segments[0],
            truth=truth,
            fps=fps,
            title="86_01 right arm: primitives (top) and human labels (bottom)",
        )
    return res


def _table(results: dict) -> str:
    lines = [
        "| data | frames | K (dyn+static) | words | boundary P / R / F1 | frame acc | fit s |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results.get("synthetic", []):
        b = r["boundary"]
        lines.append(
            f"| synthetic seed {r['seed']} | {r['frames']} | {r['primitives']} ({r['dynamic']}+"
            f"{r['static']}; true {r['true_moves']}+{r['true_poses']}) | {r['words']} | "
            f"{b['precision']:.3f} / {b['recall']:.3f} / {b['f1']:.3f} | "
            f"{r['frame_accuracy']:.3f} | {r['fit_s']:.1f} |"
        )
    if "cmu05" in results:
        r = results["cmu05"]
        lines.append(
            f"| CMU 05 ({len(r['trials'])} trials) | {r['frames']} | {r['primitives']} "
            f"({r['dynamic']}+{r['static']}) | {r['words']} | - | - | {r['fit_s']:.1f} |"
        )
    if "cmu86" in results:
        r = results["cmu86"]
        for key in ("primitive_right", "primitive_union", "behaviour_right"):
            if key in r:
                b = r[key]
                lines.append(
                    f"| CMU 86_01 {key} vs labels [a, c] | {r['frames']} | {r['primitives']} | "
                    f"{r['words']} | {b['precision']:.3f} / {b['recall']:.3f} / {b['f1']:.3f} "
                    f"| - | {r['fit_s']:.1f} |"
                )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seeds", type=int, nargs="*", default=[1000, 1001, 1002, 1003, 1004])
    ap.add_argument("--n-sequences", type=int, default=10, help="synthetic clips per seed")
    ap.add_argument(
        "--cmu", default=str(Path(__file__).resolve().parents[1].parent / "shared/data/cmu")
    )
    ap.add_argument("--fps", type=float, default=25.0, help="CMU resampling rate")
    ap.add_argument("--n-clusters", type=int, default=30)
    ap.add_argument("--n-symbols", type=int, default=21)
    ap.add_argument(
        "--no-merge",
        action="store_true",
        help="skip the merge of primitives by the energy of eq. 1 (FitConfig.merge=False)",
    )
    ap.add_argument(
        "--no-group",
        action="store_true",
        help="keep every MDL word as its own primitive (FitConfig.group_moves=False, "
        "the paper's setting)",
    )
    ap.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    ap.add_argument("--seed", type=int, default=None, help="FCM seed (FitConfig.seed)")
    ap.add_argument(
        "--merge-alpha",
        type=float,
        default=None,
        help="price of a stored mean frame in the merge (default: description length)",
    )
    ap.add_argument("--skip", nargs="*", default=[], choices=["synthetic", "cmu05", "cmu86"])
    ap.add_argument("--plots", default=None, help="folder for segmentation figures")
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    plots = Path(args.plots) if args.plots else None
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)
    options: dict = {"n_clusters": args.n_clusters, "n_symbols": args.n_symbols}
    options.update(merge=not args.no_merge, merge_alpha=args.merge_alpha)
    if args.no_group:
        options["group_moves"] = False
    if args.seed is not None:
        options["seed"] = args.seed
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    results: dict = {"options": options}
    if "synthetic" not in args.skip:
        results["synthetic"] = [
            eval_synthetic(s, args.n_sequences, options, plots) for s in args.seeds
        ]
        results["synthetic_pooled"] = _pool(
            [
                {
                    "matched": r["boundary"]["recall"] * r["boundary"]["n_true"],
                    "n_pred": r["boundary"]["n_pred"],
                    "n_true": r["boundary"]["n_true"],
                }
                for r in results["synthetic"]
            ]
        )
    cmu = Path(args.cmu)
    if not (cmu / "05.asf").is_file():
        print(f"CMU data not found at {cmu}; skipping (b) and (c)", file=sys.stderr)
    else:
        if "cmu05" not in args.skip:
            results["cmu05"] = eval_cmu05(cmu, args.fps, options, plots)
        if "cmu86" not in args.skip:
            results["cmu86"] = eval_cmu86(cmu, args.fps, options, plots)
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    print()
    print(_table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
