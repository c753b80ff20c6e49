"""``torchballet track`` writes ``report.html`` (unless ``--no-report``) and never overwrites
what it did not write or was not asked to replace."""

from __future__ import annotations

import json

import pytest

from tests.report.page_check import check_page
from tests.robustness.conftest import Cli, Inputs, snapshot
from torchballet.commands import _io, track, track_many
from torchballet.commands._track_job import OUTPUT_FILES, TrackOptions, options_from_args
from torchballet.report.html import REPORT_FILES

N_FRAMES = 5  # make_inputs' clip
REPORT_ONLY = ("report.html", "confidence.png", "segments.png", "primitives.png")


def test_track_writes_report_every_file_opens(cli: Cli, inputs: Inputs) -> None:
    res = cli(inputs.track())
    assert res.code == 0, res.err
    out = inputs.root / "out"
    assert "report.html" in res.out
    found = check_page(out / "report.html", N_FRAMES)
    assert len(found.videos) == 1 and "video" in found.tags
    figures = {"primitive_probs.png", "confidence.png", "segments.png", "primitives.png"}
    assert figures <= found.files
    # the page shows or links every other file of the folder
    assert found.files | {"report.html"} == {p.name for p in out.iterdir()}
    assert str(inputs.video) in found.text and "given (--init)" in found.text


def test_track_stderr_quiet(inputs: Inputs, capfd: pytest.CaptureFixture[str]) -> None:
    """OpenCV's FFmpeg chatter on file descriptor 2 (codec tags, failed probes) is silenced."""
    from torchballet.cli import main
    from torchballet.report.video import browser_video_format

    browser_video_format.cache_clear()  # probe again, inside this capture
    assert main(inputs.track()) == 0
    assert capfd.readouterr().err == ""


def test_no_report_writes_none(cli: Cli, inputs: Inputs) -> None:
    res = cli(inputs.track("--no-report"))
    assert res.code == 0, res.err
    names = {p.name for p in (inputs.root / "out").iterdir()}
    assert not names & set(REPORT_ONLY)
    assert {"track.npz", "track.json", "primitive_probs.png"} <= names
    assert len([n for n in names if n.startswith("overlay.")]) == 1
    assert "report.html" not in res.out


def test_rerun_never_overwrites_without_asking(cli: Cli, inputs: Inputs) -> None:
    """A previous run's report is kept unless --overwrite; the user's files are never replaced."""
    out = inputs.root / "out"
    assert cli(inputs.track()).code == 0
    before = snapshot(inputs.root)
    res = cli(inputs.track())
    assert res.code == 2 and "--overwrite" in res.err
    assert snapshot(inputs.root) == before
    # --no-report over a run with a report: asked with --overwrite, the old report goes
    assert cli(inputs.track("--no-report", "--overwrite")).code == 0
    assert not (out / "report.html").exists()
    # a file of the user's beside the outputs: refused even with --overwrite
    (out / "my notes.txt").write_text("mine")
    before = snapshot(inputs.root)
    res = cli(inputs.track("--overwrite"))
    assert res.code == 2 and "did not write" in res.err
    assert snapshot(inputs.root) == before


def test_user_report_html_not_replaced_without_overwrite(cli: Cli, inputs: Inputs) -> None:
    out = inputs.root / "out"
    out.mkdir()
    (out / "report.html").write_text("<p>my own page</p>")
    res = cli(inputs.track())
    assert res.code == 2 and "--overwrite" in res.err
    assert (out / "report.html").read_text() == "<p>my own page</p>"
    assert sorted(p.name for p in out.iterdir()) == ["report.html"]


def test_output_files_are_the_data_and_the_report() -> None:
    assert OUTPUT_FILES == ("track.npz", "track.json", *REPORT_FILES)
    assert track.OUTPUT_FILES == OUTPUT_FILES


def _parse(argv: list[str]) -> TrackOptions:
    parser = _io.OneLineParser(prog="torchballet")
    sub = parser.add_subparsers(dest="command")
    track.register(sub)
    track_many.register(sub)
    return options_from_args(parser.parse_args(argv))


@pytest.mark.parametrize(
    "extra",
    [[], ["--no-report"], ["--particles", "9", "--dynamics", "constant_velocity", "--yaw", "30",
                           "--no-distortion", "--hand-weight", "0", "--seed", "5",
                           "--fps", "12.5"],
     ["--search", "image", "--hand-weight", "1.5"]],
)
def test_track_and_track_many_share_their_options(extra: list[str]) -> None:
    one = _parse(["track", "v.mp4", "--model", "m.pt", *extra])
    many = _parse(["track-many", "v.mp4", "--model", "m.pt", "--out", "o", *extra])
    assert one == many
    assert one.report == ("--no-report" not in extra)
    if "--hand-weight" in extra:
        assert one.hand_weight == float(extra[extra.index("--hand-weight") + 1])
    else:
        assert one.hand_weight == 2.0
    assert one.search == ("image" if "--search" in extra else "model")


@pytest.mark.parametrize("bad", [["--hand-weight", "-1"], ["--hand-weight", "nan"],
                                 ["--hand-weight", "x"], ["--search", "gradient"]])
def test_bad_likelihood_and_search_options_refused(
    bad: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        _parse(["track", "v.mp4", "--model", "m.pt", *bad])
    assert bad[0] in capsys.readouterr().err


def test_track_json_names_match_report(cli: Cli, inputs: Inputs) -> None:
    """track.json's primitive names are the ones the report and the overlay show."""
    from torchballet.learn.model import MotionModel
    from torchballet.report.track_figures import display_names

    assert cli(inputs.track()).code == 0
    doc = json.loads((inputs.root / "out" / "track.json").read_text())
    names = display_names(MotionModel.load(inputs.model))
    assert doc["primitives"] == names
    page = (inputs.root / "out" / "report.html").read_text(encoding="utf-8")
    assert all(n in page for n in names)


@pytest.mark.parametrize("search", ["model", "image"])
def test_track_json_records_the_search_and_the_hand_weight(
    cli: Cli, inputs: Inputs, search: str
) -> None:
    out = inputs.root / f"out-{search}"
    run = cli(inputs.track("--search", search, "--hand-weight", "1.25", out=out))
    assert run.code == 0
    doc = json.loads((out / "track.json").read_text())
    assert doc["search"] == search and doc["hand_weight"] == 1.25
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "weight 1.25" in page and f"<td>{search}</td>" in page
