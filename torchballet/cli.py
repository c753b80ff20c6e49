"""Command-line interface: ``torchballet learn | track | demo | ...``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import torchballet

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all subcommands."""
    parser = argparse.ArgumentParser(
        prog="torchballet",
        description="Learn a structured motion model from mocap and track arms in video.",
    )
    parser.add_argument("--version", action="version", version=f"torchballet {torchballet.__version__}")
    sub = parser.add_subparsers(dest="command")
    demo = sub.add_parser("demo", help="run the end-to-end demo on synthetic ballet")
    demo.add_argument("--out", default="torchballet-out", help="output folder (default ./torchballet-out)")
    demo.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if args.command == "demo":
        from torchballet.report.demo import run_demo

        return run_demo(out=args.out, seed=args.seed)
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
