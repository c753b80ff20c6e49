"""Output targets and faults: nothing a user wrote is replaced, nothing is half-written.

Every output is staged under a temporary name beside its target and renamed into place
when complete; these cases check the target-state matrix (absent, empty, previous run,
foreign files, a file, ...) with and without ``--overwrite``, and inject interrupts,
full disks and refused permissions at each stage of a run.
"""

from __future__ import annotations

import errno
import json
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.robustness.conftest import Cli, Inputs, assert_user_error, leftovers, snapshot
from torchballet.commands.learn import PLOT_FILES
from torchballet.commands.synth import OUTPUT_FILES as SYNTH_FILES
from torchballet.commands.track import OUTPUT_FILES as TRACK_FILES

FILES = {"track": set(TRACK_FILES), "synth": set(SYNTH_FILES)}


def _argv(inputs: Inputs, command: str, out: Path | str, *extra: str) -> list[str]:
    return inputs.track(*extra, out=out) if command == "track" else inputs.synth(*extra, out=out)


def _previous_run(out: Path, command: str) -> None:
    out.mkdir()
    for name in FILES[command]:
        (out / name).write_bytes(b"previous run")


# ------------------------------------------------------------------ target-state matrix

OK_STATES: list[tuple[str, bool]] = [
    ("absent", False),
    ("absent_nested", False),
    ("empty_dir", False),
    ("empty_dir", True),
    ("previous_run", True),
    ("partial_previous_run", True),
]


@pytest.mark.parametrize("command", ["track", "synth"])
@pytest.mark.parametrize(("state", "overwrite"), OK_STATES)
def test_folder_target_written(
    cli: Cli, inputs: Inputs, command: str, state: str, overwrite: bool
) -> None:
    out = inputs.root / ("a/b/out" if state == "absent_nested" else "out")
    if state == "empty_dir":
        out.mkdir()
        out.chmod(0o750)
    elif state == "previous_run":
        _previous_run(out, command)
    elif state == "partial_previous_run":
        out.mkdir()
        next_name = sorted(FILES[command])[0]
        (out / next_name).write_bytes(b"previous run")
    res = cli(_argv(inputs, command, out, *(["--overwrite"] if overwrite else [])))
    assert res.code == 0, res.err
    written = {p.name for p in out.iterdir()}
    assert written <= FILES[command] and len(written) >= 3
    for name in written:
        assert (out / name).read_bytes() != b"previous run"
        assert (out / name).stat().st_size > 0
    if state == "empty_dir":
        assert stat.S_IMODE(out.stat().st_mode) == 0o750
    assert leftovers(inputs.root) == []


REFUSED_STATES: list[tuple[str, bool, str]] = [
    ("previous_run", False, "--overwrite"),
    ("foreign", False, "notes.txt"),
    ("foreign", True, "notes.txt"),
    ("mixed", False, "notes.txt"),
    ("mixed", True, "notes.txt"),
    ("subfolder", True, "sub"),
    ("is_file", False, "not a folder"),
    ("is_file", True, "not a folder"),
    ("parent_is_file", False, "not a folder"),
    ("symlink", True, "link"),
]


@pytest.mark.parametrize("command", ["track", "synth"])
@pytest.mark.parametrize(("state", "overwrite", "needle"), REFUSED_STATES)
def test_folder_target_refused_untouched(
    cli: Cli, inputs: Inputs, command: str, state: str, overwrite: bool, needle: str
) -> None:
    out = inputs.root / "out"
    if state == "previous_run":
        _previous_run(out, command)
    elif state in ("foreign", "mixed", "subfolder"):
        out.mkdir()
        (out / "notes.txt").write_text("mine") if state != "subfolder" else (out / "sub").mkdir()
        if state == "mixed":
            (out / sorted(FILES[command])[0]).write_text("previous")
    elif state == "is_file":
        out.write_text("my file")
    elif state == "parent_is_file":
        (inputs.root / "f").write_text("my file")
        out = inputs.root / "f" / "out"
    elif state == "symlink":
        (inputs.root / "real").mkdir()
        out.symlink_to(inputs.root / "real")
    before = snapshot(inputs.root)
    res = cli(_argv(inputs, command, out, *(["--overwrite"] if overwrite else [])))
    assert_user_error(res, command, needle)
    assert snapshot(inputs.root) == before


@pytest.mark.parametrize("command", ["track", "synth"])
def test_out_is_current_folder_refused(
    cli: Cli, inputs: Inputs, command: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = inputs.root / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    res = cli(_argv(inputs, command, ".", "--overwrite"))
    assert_user_error(res, command, "--out")
    assert list(work.iterdir()) == []


def test_overwrite_removes_stale_files_of_previous_options(cli: Cli, inputs: Inputs) -> None:
    out = inputs.root / "out"
    assert cli(inputs.track()).code == 0
    assert (out / "primitive_probs.png").is_file()
    res = cli(inputs.track("--dynamics", "constant_velocity", "--overwrite"))
    assert res.code == 0, res.err
    assert not (out / "primitive_probs.png").exists()  # not left over from the first run
    assert json.loads((out / "track.json").read_text())["dynamics"] == "constant_velocity"


def test_rerun_without_overwrite_refused_then_with(cli: Cli, inputs: Inputs) -> None:
    assert cli(inputs.track()).code == 0
    before = snapshot(inputs.root)
    assert_user_error(cli(inputs.track()), "track", "--overwrite")
    assert snapshot(inputs.root) == before
    assert cli(inputs.track("--overwrite", "--seed", "3")).code == 0
    assert json.loads((inputs.root / "out" / "track.json").read_text())["seed"] == 3


# ------------------------------------------------------------------ faults in track


def _raise(exc: BaseException) -> Callable[..., Any]:
    def boom(*args: Any, **kwargs: Any) -> Any:
        raise exc

    return boom


def _disk_full() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


FAULTS: list[tuple[str, str, Callable[[], BaseException], int, str]] = [
    ("tracking", "torchballet.track.Tracker.track", KeyboardInterrupt, 130, "interrupted"),
    ("npz", "numpy.savez_compressed", KeyboardInterrupt, 130, "interrupted"),
    ("npz_disk_full", "numpy.savez_compressed", _disk_full, 2, "no space"),
    (
        "overlay",
        "torchballet.report.video._VideoFile.write",
        KeyboardInterrupt,
        130,
        "interrupted",
    ),
    ("overlay_disk_full", "torchballet.report.video._VideoFile.write", _disk_full, 2, "no space"),
    (
        "plot",
        "torchballet.report.html.plot_primitive_probs",
        KeyboardInterrupt,
        130,
        "interrupted",
    ),
    ("json", "json.dumps", KeyboardInterrupt, 130, "interrupted"),
]


@pytest.mark.parametrize("previous", [False, True], ids=["fresh", "over_previous"])
@pytest.mark.parametrize(
    ("stage", "target", "make", "code", "needle"), FAULTS, ids=[f[0] for f in FAULTS]
)
def test_track_fault_leaves_nothing_half_written(
    cli: Cli,
    inputs: Inputs,
    monkeypatch: pytest.MonkeyPatch,
    stage: str,
    target: str,
    make: Callable[[], BaseException],
    code: int,
    needle: str,
    previous: bool,
) -> None:
    out = inputs.root / "out"
    if previous:
        _previous_run(out, "track")
    before = snapshot(inputs.root)
    with monkeypatch.context() as m:
        m.setattr(target, _raise(make()))
        res = cli(inputs.track(*(["--overwrite"] if previous else [])))
    assert res.code == code, res.err
    assert "Traceback" not in res.err and len(res.err.splitlines()) == 1
    assert needle in res.err.lower()
    assert snapshot(inputs.root) == before  # the previous run intact, nothing new
    assert leftovers(inputs.root) == []
    # a rerun is not blocked
    assert cli(inputs.track(*(["--overwrite"] if previous else []))).code == 0


def test_track_staging_refused_before_tracking(
    cli: Cli, inputs: Inputs, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[int] = []
    monkeypatch.setattr("torchballet.track.Tracker.track", lambda *a, **k: calls.append(1))
    denied = PermissionError(errno.EACCES, "Permission denied", str(inputs.root))
    monkeypatch.setattr("tempfile.mkdtemp", _raise(denied))
    assert_user_error(cli(inputs.track()), "track", "permission denied", str(inputs.root))
    assert calls == [] and not (inputs.root / "out").exists()


def test_track_interrupt_while_swapping_previous_run_restores_it(
    cli: Cli, inputs: Inputs, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = inputs.root / "out"
    _previous_run(out, "track")
    before = snapshot(inputs.root)
    real = os.rename
    calls: list[str] = []

    def rename(src: Any, dst: Any) -> None:
        calls.append(str(dst))
        if len(calls) == 2:  # previous run set aside, new folder about to move in
            raise KeyboardInterrupt
        real(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    res = cli(inputs.track("--overwrite"))
    assert res.code == 130
    assert snapshot(inputs.root) == before and leftovers(inputs.root) == []


def test_track_target_filled_meanwhile_is_not_replaced(
    cli: Cli, inputs: Inputs, monkeypatch: pytest.MonkeyPatch
) -> None:
    from torchballet.track import Tracker

    real = Tracker.track
    out = inputs.root / "out"

    def track(self: Any, *a: Any, **k: Any) -> Any:
        out.mkdir()
        (out / "notes.txt").write_text("written meanwhile")
        return real(self, *a, **k)

    monkeypatch.setattr(Tracker, "track", track)
    assert_user_error(cli(inputs.track("--overwrite")), "track", "out")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert leftovers(inputs.root) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_track_read_only_folder(cli: Cli, inputs: Inputs) -> None:  # pragma: no cover
    ro = inputs.root / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_user_error(cli(inputs.track(out=ro / "out")), "track", "permission")
    finally:
        ro.chmod(0o755)


# ------------------------------------------------------------------ synth faults


@pytest.mark.parametrize(
    ("target", "make", "code"),
    [
        ("torchballet.synth.synthesize_video", KeyboardInterrupt, 130),
        ("torchballet.render.io.write_video", KeyboardInterrupt, 130),
        ("torchballet.render.io.write_video", _disk_full, 2),
        ("numpy.savez", _disk_full, 2),
    ],
)
def test_synth_fault_leaves_nothing(
    cli: Cli,
    inputs: Inputs,
    monkeypatch: pytest.MonkeyPatch,
    target: str,
    make: Callable[[], BaseException],
    code: int,
) -> None:
    monkeypatch.setattr(target, _raise(make()))
    res = cli(inputs.synth())
    assert res.code == code and len(res.err.splitlines()) == 1, res.err
    assert not (inputs.root / "synth").exists() and leftovers(inputs.root) == []


# ------------------------------------------------------------------ learn


@pytest.fixture(scope="session")
def fitted() -> Any:
    """A real model (and its clips) learned once, for the learn command's output cases."""
    from torchballet.data.synthetic import synthetic_ballet
    from torchballet.learn import fit_clips

    clips = synthetic_ballet(1, fps=25.0, seed=5, n_moves=6)
    return fit_clips(clips, seed=5, n_clusters=16, n_symbols=12)


@pytest.fixture
def fake_fit(monkeypatch: pytest.MonkeyPatch, fitted: Any) -> list[int]:
    """``fit_clips`` returning the session's model; the list counts the calls."""
    calls: list[int] = []

    def fit(clips: Any, **options: Any) -> Any:
        calls.append(1)
        return fitted

    monkeypatch.setattr("torchballet.learn.fit_clips", fit)
    # the free-mode rates are estimated after the fit; the session's model is final
    monkeypatch.setattr("torchballet.learn.free_mode.fit_free_mode", lambda m, *a, **k: m)
    return calls


def _learn(inputs: Inputs, *extra: str) -> list[str]:
    return [
        "learn", "synthetic", "--n-sequences", "1", "--n-moves", "6",
        "--out", str(inputs.root / "m.pt"), *extra,
    ]  # fmt: skip


def test_learn_writes_model_and_plots(cli: Cli, inputs: Inputs, fake_fit: list[int]) -> None:
    from torchballet.learn import MotionModel

    res = cli(_learn(inputs, "--plots", str(inputs.root / "figs")))
    assert res.code == 0, res.err
    assert MotionModel.load(inputs.root / "m.pt").n_primitives >= 2
    assert {p.name for p in (inputs.root / "figs").iterdir()} == set(PLOT_FILES)
    assert leftovers(inputs.root) == []


LEARN_REFUSED: list[tuple[str, list[str], str]] = [
    ("model_exists", [], "--overwrite"),
    ("plots_exist", ["--plots", "figs"], "--overwrite"),
    ("plots_foreign", ["--plots", "figs", "--overwrite"], "mine.txt"),
    ("out_is_folder", ["--overwrite"], "folder"),
    ("out_in_plots", ["--plots", "."], "overlap"),
    ("out_parent_file", [], "not a folder"),
]


@pytest.mark.parametrize(
    ("case", "extra", "needle"), LEARN_REFUSED, ids=[c for c, *_ in LEARN_REFUSED]
)
def test_learn_refuses_before_fitting(
    cli: Cli,
    inputs: Inputs,
    fake_fit: list[int],
    monkeypatch: pytest.MonkeyPatch,
    case: str,
    extra: list[str],
    needle: str,
) -> None:
    monkeypatch.chdir(inputs.root)
    argv = _learn(inputs, *extra)
    if case == "model_exists":
        (inputs.root / "m.pt").write_bytes(b"my old model")
    elif case == "plots_exist":
        (inputs.root / "figs").mkdir()
        (inputs.root / "figs" / "energy.png").write_bytes(b"my figure")
    elif case == "plots_foreign":
        (inputs.root / "figs").mkdir()
        (inputs.root / "figs" / "mine.txt").write_text("mine")
    elif case == "out_is_folder":
        (inputs.root / "m.pt").mkdir()
    elif case == "out_in_plots":
        argv[argv.index("--plots") + 1] = str(inputs.root / "figs")
        argv[argv.index("--out") + 1] = str(inputs.root / "figs" / "m.pt")
    elif case == "out_parent_file":
        (inputs.root / "f").write_text("x")
        argv[argv.index("--out") + 1] = str(inputs.root / "f" / "m.pt")
    before = snapshot(inputs.root)
    assert_user_error(cli(argv), "learn", needle)
    assert fake_fit == []  # refused before the fit
    assert snapshot(inputs.root) == before


def test_learn_overwrite_replaces_model_and_figures(
    cli: Cli, inputs: Inputs, fake_fit: list[int]
) -> None:
    (inputs.root / "m.pt").write_bytes(b"old")
    (inputs.root / "figs").mkdir()
    (inputs.root / "figs" / "energy.png").write_bytes(b"old")
    res = cli(_learn(inputs, "--plots", str(inputs.root / "figs"), "--overwrite"))
    assert res.code == 0, res.err
    assert (inputs.root / "m.pt").read_bytes() != b"old"
    assert (inputs.root / "figs" / "energy.png").read_bytes() != b"old"
    assert {p.name for p in (inputs.root / "figs").iterdir()} == set(PLOT_FILES)


LEARN_FAULTS: list[tuple[str, Callable[[], BaseException], int]] = [
    ("torchballet.learn.fit_clips", KeyboardInterrupt, 130),
    ("torchballet.learn.model.MotionModel.save", KeyboardInterrupt, 130),
    ("torchballet.learn.model.MotionModel.save", _disk_full, 2),
    ("torchballet.report.learn_plots.plot_energy", KeyboardInterrupt, 130),
    ("torchballet.report.learn_plots.plot_sentences", _disk_full, 2),
]


@pytest.mark.parametrize("previous", [False, True], ids=["fresh", "over_previous"])
@pytest.mark.parametrize(("target", "make", "code"), LEARN_FAULTS)
def test_learn_fault_leaves_nothing_half_written(
    cli: Cli,
    inputs: Inputs,
    fake_fit: list[int],
    monkeypatch: pytest.MonkeyPatch,
    target: str,
    make: Callable[[], BaseException],
    code: int,
    previous: bool,
) -> None:
    extra = ["--plots", str(inputs.root / "figs")]
    if previous:
        (inputs.root / "m.pt").write_bytes(b"old")
        (inputs.root / "figs").mkdir()
        (inputs.root / "figs" / "energy.png").write_bytes(b"old")
        extra.append("--overwrite")
    before = snapshot(inputs.root)
    monkeypatch.setattr(target, _raise(make()))
    res = cli(_learn(inputs, *extra))
    assert res.code == code and len(res.err.splitlines()) == 1, res.err
    assert snapshot(inputs.root) == before and leftovers(inputs.root) == []
