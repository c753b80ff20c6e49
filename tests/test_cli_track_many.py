"""`torchballet track-many`: exit codes, one line per failure, resume."""

from __future__ import annotations

import json

import pytest

from tests.commands.test_many import OPTS, make_inputs
from torchballet.cli import main

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")


def run_cli(argv: list[str]) -> int:
    return main(argv)


@pytest.fixture(scope="module")
def address():
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    with cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return make_inputs(tmp_path_factory.mktemp("cli-many-in"))


def common(model, out, address):
    return [
        "--model",
        str(model),
        "--out",
        str(out),
        "--scheduler",
        address,
        "--particles",
        str(OPTS.n_particles),
        "--seed",
        str(OPTS.seed),
        "--no-progress",
    ]


def test_cli_track_many_smoke_and_resume(inputs, tmp_path, address, capsys):
    videos, model, _ = inputs
    out = tmp_path / "out"
    argv = ["track-many", *map(str, videos), *common(model, out, address)]
    assert run_cli(argv) == 0
    printed = capsys.readouterr().out
    assert "tracked 2, skipped 0" in printed and "failed 0 of 2" in printed
    for v in videos:
        assert (out / v.name / "track.json").is_file()
    assert run_cli(argv) == 0
    assert "tracked 0, skipped 2" in capsys.readouterr().out


def test_cli_track_many_failed_video_exit_1(inputs, tmp_path, address, capsys):
    videos, model, init = inputs
    missing = tmp_path / "missing.mp4"
    argv = [
        "track-many",
        str(missing),
        str(videos[0]),
        "--init",
        str(init),
        *common(model, tmp_path / "out", address),
    ]
    assert run_cli(argv) == 1
    captured = capsys.readouterr()
    lines = [x for x in captured.err.splitlines() if x.strip()]
    assert len(lines) == 1 and "failed:" in lines[0] and "missing.mp4" in lines[0]
    assert "tracked 1" in captured.out
    summary = json.loads((tmp_path / "out" / "track-many.json").read_text())
    assert [v["status"] for v in summary["videos"]] == ["failed", "done"]


@pytest.mark.parametrize("what", ["model", "init"])
def test_cli_track_many_exception_one_line(inputs, tmp_path, address, capsys, what):
    videos, model, init = inputs
    bad = tmp_path / "nothing"
    argv = [
        "track-many",
        str(videos[0]),
        *common(bad if what == "model" else model, tmp_path / "out", address),
    ]
    if what == "init":
        argv += ["--init", str(bad)]
    assert run_cli(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("torchballet track-many: error:")
    assert "nothing" in err
    assert not (tmp_path / "out").exists()


def test_cli_track_many_listed_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "track-many" in capsys.readouterr().out


def test_cli_track_many_bad_workers(capsys):
    with pytest.raises(SystemExit) as e:
        run_cli(["track-many", "v.mp4", "--model", "m.pt", "--out", "o", "--workers", "0"])
    assert e.value.code == 2
    assert "--workers" in capsys.readouterr().err
