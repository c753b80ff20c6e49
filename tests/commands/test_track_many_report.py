"""``track-many`` writes each video's report as ``track`` does, and none with ``--no-report``."""

from __future__ import annotations

import pytest

from tests.commands.test_many import OPTS, T, make_inputs
from tests.report.page_check import check_page
from torchballet.cli import main

pytest.importorskip("distributed", reason="dask[distributed] is not installed")


@pytest.mark.parametrize("report", [True, False], ids=["report", "no_report"])
def test_track_many_report_option(tmp_path, scheduler_address, report):
    videos, model, _ = make_inputs(tmp_path / "in", n_videos=1)
    out = tmp_path / "out"
    argv = ["track-many", str(videos[0]), "--model", str(model), "--out", str(out),
            "--scheduler", scheduler_address, "--particles", str(OPTS.n_particles), "--no-progress",
            *([] if report else ["--no-report"])]
    assert main(argv) == 0
    folder = out / videos[0].name
    names = {p.name for p in folder.iterdir()}
    assert {"track.npz", "track.json", "primitive_probs.png"} <= names
    if report:
        found = check_page(folder / "report.html", T)
        assert found.files | {"report.html"} == names and len(found.videos) == 1
    else:
        assert not names & {"report.html", "confidence.png", "segments.png", "primitives.png"}
