"""Command-line interface: ``torchballet learn | track | track-many | clean | synth | demo``.

Every user mistake ends in one line on stderr, ``torchballet <command>: error: ...``,
and exit code 2 (argparse's own errors included); Ctrl-C ends with code 130 and no
partial output. A traceback means a bug in torchballet.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import torchballet
from torchballet.commands import _io

__all__ = ["main", "build_parser"]


def _run_demo(args: argparse.Namespace) -> int:
    from torchballet.report.demo import DemoConfig, run_demo

    cfg = DemoConfig(n_frames=args.frames, n_particles=args.particles, threads=args.threads)
    return run_demo(out=args.out, seed=args.seed, config=cfg)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all subcommands (its errors are one line, exit code 2)."""
    from torchballet.commands import clean, init, learn, synth, track, track_many

    parser = _io.OneLineParser(
        prog="torchballet",
        description="Learn a structured motion model from mocap and track arms in video.",
    )
    parser.add_argument(
        "--version", action="version", version=f"torchballet {torchballet.__version__}"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    learn.register(sub)
    init.register(sub)
    track.register(sub)
    track_many.register(sub)
    clean.register(sub)
    synth.register(sub)
    demo = sub.add_parser("demo", help="run the end-to-end demo on synthetic ballet")
    demo.add_argument(
        "--out", default="torchballet-out", help="output folder (default ./torchballet-out)"
    )
    demo.add_argument("--seed", type=_io.seed_int, default=0)
    demo.add_argument(
        "--frames", type=_io.int_at_least(2), default=300, help="frames per test video"
    )
    demo.add_argument(
        "--particles", type=_io.int_at_least(1), default=512, help="particles per video"
    )
    demo.add_argument(
        "--threads", type=_io.int_at_least(1, 256), default=1, help="torch threads (default 1)"
    )
    demo.set_defaults(func=_run_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (2 for bad input, with a one-line message).

    Raises:
        SystemExit: from argparse, for ``--help``, ``--version`` (code 0) and invalid
            options (code 2, one line on stderr).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    return _io.run_command(args.command, args.func, args)


if __name__ == "__main__":
    sys.exit(main())
