"""Command-line interface: ``torchballet learn | track | synth | demo``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import torchballet
from torchballet.errors import TorchballetError

__all__ = ["main", "build_parser"]


def _run_demo(args: argparse.Namespace) -> int:
    from torchballet.report.demo import DemoConfig, run_demo

    cfg = DemoConfig(n_frames=args.frames, n_particles=args.particles, threads=args.threads)
    return run_demo(out=args.out, seed=args.seed, config=cfg)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all subcommands."""
    from torchballet.commands import learn, synth, track

    parser = argparse.ArgumentParser(
        prog="torchballet",
        description="Learn a structured motion model from mocap and track arms in video.",
    )
    parser.add_argument(
        "--version", action="version", version=f"torchballet {torchballet.__version__}"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    learn.register(sub)
    track.register(sub)
    synth.register(sub)
    demo = sub.add_parser("demo", help="run the end-to-end demo on synthetic ballet")
    demo.add_argument(
        "--out", default="torchballet-out", help="output folder (default ./torchballet-out)"
    )
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--frames", type=int, default=300, help="frames per test video")
    demo.add_argument("--particles", type=int, default=512, help="particles per video")
    demo.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    demo.set_defaults(func=_run_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (2 for bad input, with a one-line message)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args))
    except TorchballetError as exc:
        print(f"torchballet {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
