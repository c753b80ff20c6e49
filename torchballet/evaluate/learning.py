"""Evaluate the learning stage; the studies return plain dicts.

(a) :func:`eval_synthetic`: synthetic ballet, primitives vs true moves, boundary
    precision / recall / F1 within +-4 frames at 25 fps (one-to-one matching), frame
    accuracy after Hungarian matching of primitives to true labels;
(b) :func:`eval_cmu05`: CMU subject 05 (all trials together, resampled): words,
    primitives, time, and a plot of one trial's segmentation;
(c) :func:`eval_cmu86`: CMU 86_01 against its human labels: boundary P/R/F1, a
    predicted boundary matching a true one inside the label file's window [a, c];
    for primitive boundaries and for a second MDL level (behaviours = words over
    primitives);
(d) the tuning data of the behaviour level: :func:`ballet_behaviour_clips`
    (synthetic ballet danced in changing styles, :data:`BALLET_STYLES`, with the
    behaviour labels ``synthetic_ballet`` itself lacks) and
    :func:`eval_ballet_behaviours` (the behaviour level on them, each clip learned
    from itself, with ruptures in the same run). CMU 86_01 and the exercise family
    (:mod:`torchballet.evaluate.segmentation`) are held out.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np

from torchballet.data import load_amc
from torchballet.data.synthetic import synthetic_ballet
from torchballet.evaluate.behaviour_tuning import (
    BALLET_STYLES,
    BEHAVIOUR_CONFIGS,
    BehaviourClip,
    ballet_behaviour_clips,
    behaviour_sweep,
    eval_ballet_behaviours,
)
from torchballet.evaluate.segmentation import (
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
    pool_scores,
    read_haca_labels,
)
from torchballet.learn import fit_clips, mdl_vocabulary

__all__ = [
    "BALLET_STYLES",
    "BEHAVIOUR_CONFIGS",
    "BehaviourClip",
    "ballet_behaviour_clips",
    "behaviour_sweep",
    "eval_ballet_behaviours",
    "eval_synthetic",
    "eval_cmu05",
    "eval_cmu86",
    "learning_table",
    "pooled_boundaries",
]

LETTERS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"


def pooled_boundaries(results: list[dict]) -> dict[str, float]:
    """Boundary scores pooled over several :func:`eval_synthetic` results."""
    return pool_scores([r["boundary"] for r in results])


def eval_synthetic(seed: int, n_sequences: int, options: dict, plots: Path | None) -> dict:
    """(a) Learn one synthetic ballet set and score primitives against the true moves.

    Args:
        seed: seed of ``synthetic_ballet``.
        n_sequences: clips in the set.
        options: :func:`~torchballet.learn.fit_clips` options.
        plots: folder for a segmentation figure (``None``: none).

    Returns:
        a plain dict: counts, pooled boundary scores (+-4 frames at 25 fps), held-out
        boundary scores, frame accuracy, purity, energies.
    """
    clips = synthetic_ballet(n_sequences, fps=25.0, seed=seed)
    t0 = time.perf_counter()
    model = fit_clips(clips, **options)
    took = time.perf_counter() - t0
    scores, pred, true = [], [], []
    for i, c in enumerate(clips):
        for a in range(2):
            segs = model.training.segments[2 * i + a]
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
            segments=model.training.segments[0],
            truth=clips[0].segments[0],
            fps=25.0,
            title=f"synthetic ballet seed {seed}, clip 0, right arm",
        )
    n_static = sum(p.kind == "static" for p in model.primitives)
    return {
        "seed": seed,
        "frames": int(sum(c.n_frames for c in clips)),
        "fit_s": took,
        "words": len(model.training.vocabulary),
        "primitives": model.n_primitives,
        "dynamic": model.n_primitives - n_static,
        "static": n_static,
        "true_moves": len(true_moves),
        "true_poses": len(true_holds),
        "boundary": pool_scores(scores),
        "heldout_boundary": pool_scores(held),
        "frame_accuracy": frame_accuracy(pred, true),
        "mean_purity": float(np.mean(purity)) if purity else 0.0,
        "energy_first_last": [model.training.energies[0], model.training.energies[-1]],
    }


def eval_cmu05(cmu: Path, fps: float, options: dict, plots: Path | None) -> dict:
    """(b) Learn all CMU subject-05 trials together: words, primitives, time.

    Args:
        cmu: the CMU folder.
        fps: resampling rate.
        options: :func:`~torchballet.learn.fit_clips` options.
        plots: folder for figures (``None``: none).

    Returns:
        a plain dict.
    """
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
            segments=model.training.segments[0],
            fps=fps,
            title=f"{clips[0].name}, right arm",
        )
        plot_vocabulary_graph(model, plots / "cmu05_vocabulary_graph.png")
    n_static = sum(p.kind == "static" for p in model.primitives)
    durs = [e - s for segs in model.training.segments for s, e, _ in segs]
    count = Counter(k for segs in model.training.segments for _, _, k in segs)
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
        "words": len(model.training.vocabulary),
        "vocabulary": model.training.vocabulary,
        "primitives": model.n_primitives,
        "dynamic": model.n_primitives - n_static,
        "static": n_static,
        "segments": len(durs),
        "mean_segment_s": float(np.mean(durs) / fps),
        "single_instance_dynamic": singles["dynamic"],
        "single_instance_static": singles["static"],
        "instances_per_primitive": float(len(durs) / max(1, model.n_primitives)),
    }


def _merge(bounds: list[int], gap: int) -> list[int]:
    out: list[int] = []
    for b in sorted(bounds):
        if not out or b - out[-1] > gap:
            out.append(b)
    return out


def eval_cmu86(cmu: Path, fps: float, options: dict, plots: Path | None) -> dict:
    """(c) Learn CMU 86_01 and score its boundaries against the human labels.

    A predicted boundary matches a true one inside the label file's window ``[a, c]``;
    for the primitives of each arm, their union, and a second MDL level (behaviours
    = words over the primitive sentences).

    Args:
        cmu: the CMU folder.
        fps: resampling rate.
        options: :func:`~torchballet.learn.fit_clips` options.
        plots: folder for figures (``None``: none).

    Returns:
        a plain dict.
    """
    clip = load_amc(cmu / "86.asf", cmu / "86_01.amc").resample(fps)
    labels = read_haca_labels(cmu / "86_01_labels.txt", fps=fps, n_frames=clip.n_frames)
    true_b, windows = labels.boundaries, labels.windows
    t0 = time.perf_counter()
    model = fit_clips([clip], **options)
    took = time.perf_counter() - t0
    res: dict = {
        "frames": clip.n_frames,
        "fps": fps,
        "fit_s": took,
        "true_boundaries": len(true_b),
        "primitives": model.n_primitives,
        "words": len(model.training.vocabulary),
    }
    for a, arm in ((0, "right"), (1, "left")):
        res[f"primitive_{arm}"] = boundary_scores(
            boundaries_of(model.training.segments[a]), true_b, windows=windows
        )
    union = _merge(
        boundaries_of(model.training.segments[0]) + boundaries_of(model.training.segments[1]),
        int(fps // 2),
    )
    res["primitive_union"] = boundary_scores(union, true_b, windows=windows)
    # second MDL level: behaviours as words over primitive sentences
    if model.n_primitives <= len(LETTERS):
        sents = ["".join(LETTERS[k] for _, _, k in segs) for segs in model.training.segments]
        t1 = time.perf_counter()
        voc = mdl_vocabulary(sents, node_limit=options.get("node_limit", 3000))
        res["behaviour_mdl_s"] = time.perf_counter() - t1
        res["behaviour_words"] = len(voc.words)
        for a, arm in ((0, "right"), (1, "left")):
            segs, bounds, pos = model.training.segments[a], [], 0
            for w in voc.parses[a][:-1]:
                pos += len(w)
                bounds.append(segs[pos][0])
            res[f"behaviour_{arm}"] = boundary_scores(bounds, true_b, windows=windows)
    if plots is not None:
        from torchballet.report.learn_plots import plot_segmentation

        truth = labels.segments
        plot_segmentation(
            model,
            clip.angles[:, 0],
            plots / "cmu86_segmentation.png",
            segments=model.training.segments[0],
            truth=truth,
            fps=fps,
            title="86_01 right arm: primitives (top) and human labels (bottom)",
        )
    return res


def learning_table(results: dict) -> str:
    """A Markdown table of the results of the three evaluations."""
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
