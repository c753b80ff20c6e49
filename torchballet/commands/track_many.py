"""``torchballet track-many VIDEO... --model m.pt --out DIR``: track many videos on Dask.

Each video is tracked as ``torchballet track`` would track it and gets the same files
(:func:`torchballet.commands._track_job.track_video`: data, overlay video, report),
in ``DIR/<name>/`` (:func:`torchballet.commands.many.output_names`), on a local cluster
of ``--workers`` processes or on the Dask cluster at ``--scheduler``. Rerunning the
same command skips the finished videos. A video that fails is named on stderr and does
not stop the others; the exit code is then 1 (2 for a mistake in the command itself).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from torchballet.commands import _io

__all__ = ["register", "run"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``track-many`` subcommand to ``subparsers`` (sets ``func`` to :func:`run`)."""
    from torchballet.commands._track_job import add_track_options

    p = subparsers.add_parser(
        "track-many",
        help="track many videos at once, spread over processes or a Dask cluster",
        description="Track both arms in every VIDEO, one Dask task per video; each gets "
        "the output folder `torchballet track` would write.",
    )
    p.add_argument(
        "videos", nargs="+", metavar="VIDEO", help="video files, image folders or images"
    )
    p.add_argument("--model", required=True, help="model file written by `torchballet learn`")
    p.add_argument(
        "--init",
        default=None,
        help="JSON pose of every video's first frame (the format of `torchballet track "
        "--init`); default: <stem>.init.json beside each video",
    )
    p.add_argument("--out", required=True, help="output folder: one subfolder per video")
    p.add_argument(
        "--workers",
        type=_io.int_at_least(1, 1024),
        default=None,
        help="worker processes of the local cluster (default: the available cores)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the Dask cluster at ADDRESS (e.g. tcp://host:8786) instead",
    )
    p.add_argument(
        "--threads",
        type=_io.int_at_least(1, 256),
        default=None,
        help="torch threads per video (default: each worker's share of the cores)",
    )
    add_track_options(p, many=True)
    p.add_argument("--overwrite", action="store_true", help="track finished videos again")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet track-many``; 0 when every video is done, 1 when some failed.

    A mistake in the command itself (missing model, bad ``--init``, unreachable
    scheduler) is one line on stderr and exit code 2.
    """
    return _io.run_command("track-many", _run, args)


def _run(args: argparse.Namespace) -> int:
    from torchballet.commands._track_job import options_from_args
    from torchballet.commands.many import SUMMARY_FILE, track_many

    if args.scheduler is not None and args.workers is not None:
        print(
            "torchballet track-many: --workers is ignored with --scheduler (the cluster "
            "has its own workers)",
            file=sys.stderr,
        )
    options = options_from_args(args)
    model = _io.input_file(args.model, "--model")
    init = None if args.init is None else _io.input_file(args.init, "--init")
    outcomes = track_many(
        args.videos,
        model,
        init=init,
        out_dir=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        options=options,
        threads=args.threads,
        overwrite=args.overwrite,
        progress=False if args.no_progress else None,
    )
    failed = [o for o in outcomes if o.status == "failed"]
    for o in failed:
        print(f"torchballet track-many: failed: {o.video}: {o.error}", file=sys.stderr)
    done = sum(o.status == "done" for o in outcomes)
    skipped = sum(o.status == "skipped" for o in outcomes)
    print(
        f"tracked {done}, skipped {skipped} (finished before), failed {len(failed)} of "
        f"{len(outcomes)} videos; summary in {args.out}/{SUMMARY_FILE}"
    )
    return 1 if failed else 0
