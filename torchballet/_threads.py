"""Torch thread counts that stay fast on a busy machine, chosen by measurement.

``benchmarks/bench_many.py`` (section ``threads``) times a whole tracker step with one
and with several torch threads, on an idle machine and with another process busy on
one core, under OpenMP's default wait policy and under ``OMP_WAIT_POLICY=PASSIVE``
(docs/results/speed.md has the figures). What it showed on the 2-core machine:

* with the default (spinning) wait policy, two threads fall off a cliff as soon as
  another process takes a core: every one of the step's hundreds of small parallel
  regions waits for the thread that lost its core, and the step runs many times slower
  than with one thread;
* with ``OMP_WAIT_POLICY=PASSIVE`` the waiting threads sleep instead, and the cliff
  is gone.

So the rule here: one thread per process unless OpenMP waits passively, and then the
process's share of the cores. OpenMP reads the policy once, when torch is loaded, so
it can only be set for processes about to start (:func:`worker_environ`, used for the
worker processes of :func:`torchballet.track.many.track_many`); importing this module
changes nothing. :func:`torch_threads` sets the count for a block and restores it.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import torch

from torchballet.errors import ConfigError

__all__ = ["available_cores", "passive_wait", "default_threads", "worker_environ", "torch_threads"]


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def passive_wait(environ: dict[str, str] | None = None) -> bool:
    """True when ``OMP_WAIT_POLICY`` is ``passive`` in ``environ`` (or ``os.environ``)."""
    env = os.environ if environ is None else environ
    return env.get("OMP_WAIT_POLICY", "").strip().lower() == "passive"


def default_threads(workers: int = 1, *, passive: bool | None = None) -> int:
    """Torch threads for each of ``workers`` processes sharing this machine's cores.

    Args:
        workers: processes that will run at the same time (at least 1).
        passive: whether those processes' OpenMP waits passively; ``None`` reads this
            process's environment (:func:`passive_wait`).

    Returns:
        ``available_cores() // workers`` (at least 1) with a passive wait policy, else 1
        (spinning threads lose many times over when another process is busy).

    Example:
        >>> default_threads(4, passive=True) >= 1
        True
        >>> default_threads(1, passive=False)
        1
    """
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    if not (passive_wait() if passive is None else passive):
        return 1
    return max(1, available_cores() // workers)


def worker_environ() -> dict[str, str]:
    """Environment for a new worker process: OpenMP waits passively (unless set already)."""
    return {"OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY", "PASSIVE")}


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run a block with ``n`` torch intra-op threads (``None``: leave them), then restore.

    Torch's thread count is per process, so blocks running at the same time in
    several threads of one process share one setting.

    Example:
        >>> before = torch.get_num_threads()
        >>> with torch_threads(1):
        ...     torch.get_num_threads()
        1
        >>> torch.get_num_threads() == before
        True
    """
    if n is None:
        yield
        return
    if n < 1:
        raise ConfigError(f"torch threads must be >= 1, got {n}")
    before = torch.get_num_threads()
    if n != before:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)
