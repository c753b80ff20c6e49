"""``torchballet learn``: learn a motion model from mocap files or synthetic ballet.

Every input and output is checked before the fit starts. The model file and the
``--plots`` folder are written under temporary names beside their targets and renamed
into place when complete, so an error or Ctrl-C leaves neither half-written; an
existing model file or figure is replaced only with ``--overwrite``.
"""

from __future__ import annotations

import argparse
import time

from torchballet.commands import _io

__all__ = ["register", "run", "PLOT_FILES"]

#: The figures ``learn --plots`` writes.
PLOT_FILES = ("sentences.png", "vocabulary_graph.png", "segmentation.png", "energy.png")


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
    p.add_argument(
        "--fps",
        type=_io.positive_float,
        default=25.0,
        help="learn at this frame rate (default 25)",
    )
    p.add_argument("--asf", default=None, help="ASF skeleton of the .amc inputs")
    p.add_argument(
        "--amc-fps", type=_io.positive_float, default=120.0, help="capture rate of .amc (120)"
    )
    p.add_argument("--plots", default=None, help="folder for the figures (sentences, graph, ...)")
    p.add_argument(
        "--n-sequences", type=_io.int_at_least(1), default=10, help="synthetic clips (default 10)"
    )
    p.add_argument(
        "--n-moves", type=_io.int_at_least(1), default=12, help="moves per synthetic clip (12)"
    )
    p.add_argument(
        "--n-clusters", type=_io.int_at_least(1), default=None, help="FCM clusters (default 30)"
    )
    p.add_argument(
        "--n-symbols", type=_io.int_at_least(1), default=None, help="pose symbols (default 21)"
    )
    p.add_argument("--seed", type=_io.seed_int, default=0, help="seed of the data and of the FCM")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out model file and --plots figures",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet learn``; returns the exit code (one stderr line and 2 on a mistake)."""
    return _io.run_command("learn", _run, args)


def _run(args: argparse.Namespace) -> int:
    from torchballet.data import MotionClip, load_amc, parse_asf
    from torchballet.errors import ConfigError
    from torchballet.learn import fit_clips
    from torchballet.learn.free_mode import fit_free_mode
    from torchballet.report.learn_plots import (
        plot_energy,
        plot_segmentation,
        plot_sentences,
        plot_vocabulary_graph,
    )

    # 1. Every input and output before any work.
    amcs = [_io.input_file(item, "INPUT") for item in args.inputs if item != "synthetic"]
    if amcs and args.asf is None:
        raise ConfigError(f"{amcs[0]}: reading .amc files needs --asf SKELETON.asf")
    asf = _io.input_file(args.asf, "--asf") if args.asf is not None else None
    if asf is not None and not amcs:
        raise ConfigError(f"--asf {asf} given but no .amc INPUT to read with it")
    plan = _io.OutputPlan("learn", overwrite=args.overwrite)
    out = plan.file(args.out, "--out")
    plots = plan.folder(args.plots, PLOT_FILES, "--plots") if args.plots else None
    # 2. Read the data.
    clips: list[MotionClip] = []
    skeleton = None
    if asf is not None:
        with _io.reading(asf):
            skeleton = parse_asf(asf)
    for item in args.inputs:
        if item == "synthetic":
            from torchballet.data.synthetic import synthetic_ballet

            clips.extend(
                synthetic_ballet(
                    args.n_sequences, fps=args.fps, seed=args.seed, n_moves=args.n_moves
                )
            )
            continue
        assert skeleton is not None
        with _io.reading(item):
            clips.append(load_amc(skeleton, item, fps=args.amc_fps).resample(args.fps))
    options: dict[str, int] = {"seed": args.seed}
    if args.n_clusters is not None:
        options["n_clusters"] = args.n_clusters
    if args.n_symbols is not None:
        options["n_symbols"] = args.n_symbols
    # 3. Fit and write.
    with plan.staged() as staged:
        t0 = time.perf_counter()
        train = [c if c.fps == args.fps else c.resample(args.fps) for c in clips]
        model = fit_clips(train, **options)
        # The tracker's free mode: switching rates by cross-validation over the clips.
        model = fit_free_mode(model, train, **options)
        took = time.perf_counter() - t0
        model.save(staged[out])
        if plots is not None:
            d = staged[plots]
            plot_sentences(model.training.sentences, d / "sentences.png")
            plot_vocabulary_graph(model, d / "vocabulary_graph.png")
            plot_segmentation(
                model,
                clips[0].angles[:, 0],
                d / "segmentation.png",
                segments=model.training.segments[0],
                truth=getattr(clips[0], "segments", [None])[0] or None,
                fps=args.fps,
                title=f"{clips[0].name}, right arm",
            )
            plot_energy(model.training.energies, d / "energy.png")
    print(f"learned from {len(clips)} clips ({2 * len(clips)} arm sequences) in {took:.1f} s")
    print(f"vocabulary: {' '.join(model.training.vocabulary)}")
    print(model.summary())
    print(f"wrote {out}")
    if plots is not None:
        print(f"wrote figures to {plots}")
    return 0
