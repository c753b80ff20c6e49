"""Fixtures of the command tests: valid ``track`` inputs, an in-process CLI runner, Dask."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.robustness.conftest import Cli, Inputs, make_cli, make_inputs


@pytest.fixture
def inputs(tmp_path: Path) -> Inputs:
    """Fresh valid inputs of every command (a 5-frame clip, a tiny model, a pose)."""
    return make_inputs(tmp_path)


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Cli:
    """Run ``torchballet.cli.main`` in-process; returns code, stdout and stderr."""
    return make_cli(capsys)


@pytest.fixture(scope="module")
def scheduler_address() -> Iterator[str]:
    """The address of an in-process Dask cluster (threads, one worker) for the module."""
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    with cluster:
        yield cluster.scheduler_address
