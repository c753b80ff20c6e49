"""``torchballet learn``: learn a motion model from mocap files or synthetic ballet."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``learn`` subcommand."""
    p = subparsers.add_parser(
        "learn",
        help="learn a motion model (primitives, dynamics, transitions) from mocap",
        description=(
            "Learn a structured motion model. INPUT is one or more .amc files (with --asf) "
            "or the word 'synthetic' for the built-in synthetic ballet."
        ),
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help=".amc files or 'synthetic'")
    p.add_argument("--out", default="model.pt", help="model file to write (default model.pt)")
    p.add_argument("--fps", type=float, default=25.0, help="learn at this frame rate (default 25)")
    p.add_argument("--asf", default=None, help="ASF skeleton of the .amc inputs")
    p.add_argument("--amc-fps", type=float, default=120.0, help="capture rate of .amc (120)")
    p.add_argument("--plots", default=None, help="folder for the figures (sentences, graph, ...)")
    p.add_argument("--n-sequences", type=int, default=10, help="synthetic clips (default 10)")
    p.add_argument("--n-moves", type=int, default=12, help="moves per synthetic clip (12)")
    p.add_argument("--n-clusters", type=int, default=None, help="FCM clusters (default 30)")
    p.add_argument("--n-symbols", type=int, default=None, help="pose symbols (default 21)")
    p.add_argument("--seed", type=int, default=0, help="seed of the data and of the FCM")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet learn``; returns the exit code."""
    import time

    from torchballet.data import MotionClip
    from torchballet.errors import ConfigError
    from torchballet.learn import fit_clips
    from torchballet.report.learn_plots import (
        plot_energy,
        plot_segmentation,
        plot_sentences,
        plot_vocabulary_graph,
    )

    clips: list[MotionClip] = []
    for item in args.inputs:
        if item == "synthetic":
            from torchballet.data.synthetic import synthetic_ballet

            clips.extend(
                synthetic_ballet(
                    args.n_sequences, fps=args.fps, seed=args.seed, n_moves=args.n_moves
                )
            )
            continue
        if args.asf is None:
            raise ConfigError(f"{item}: reading .amc files needs --asf SKELETON.asf")
        from torchballet.data import load_amc

        clips.append(load_amc(args.asf, item, fps=args.amc_fps).resample(args.fps))
    options: dict[str, int] = {"seed": args.seed}
    if args.n_clusters is not None:
        options["n_clusters"] = args.n_clusters
    if args.n_symbols is not None:
        options["n_symbols"] = args.n_symbols
    t0 = time.perf_counter()
    model = fit_clips([c if c.fps == args.fps else c.resample(args.fps) for c in clips], **options)
    took = time.perf_counter() - t0
    out = Path(args.out)
    if out.parent != Path(""):
        out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    print(f"learned from {len(clips)} clips ({2 * len(clips)} arm sequences) in {took:.1f} s")
    print(f"vocabulary: {' '.join(model.vocabulary)}")
    print(model.summary())
    print(f"wrote {out}")
    if args.plots:
        d = Path(args.plots)
        d.mkdir(parents=True, exist_ok=True)
        plot_sentences(model.sentences, d / "sentences.png")
        plot_vocabulary_graph(model, d / "vocabulary_graph.png")
        plot_segmentation(
            model,
            clips[0].angles[:, 0],
            d / "segmentation.png",
            segments=model.segments[0],
            truth=getattr(clips[0], "segments", [None])[0] or None,
            fps=args.fps,
            title=f"{clips[0].name}, right arm",
        )
        plot_energy(model.energies, d / "energy.png")
        print(f"wrote figures to {d}")
    return 0
