"""Bad option values: refused while parsing, one stderr line, exit code 2, nothing written."""

from __future__ import annotations

import pytest

from tests.robustness.conftest import Cli, Inputs, assert_user_error, snapshot

BAD_NUMBERS = ["inf", "-inf", "nan", "NaN", "1e400", "abc", ""]

TRACK = [
    *(("--particles", v) for v in ["0", "-1", "1.5", "abc", "1e3", "10000001", ""]),
    *(("--yaw", v) for v in BAD_NUMBERS),
    *(("--fps", v) for v in [*BAD_NUMBERS, "0", "-5", "-0.0"]),
    *(("--seed", v) for v in ["-1", str(2**63), str(2**70), "1.5", "abc"]),
    ("--dynamics", "bogus"),
    ("--dynamics", ""),
]

SYNTH = [
    *(("--frames", v) for v in ["0", "-3", "2.5", "abc", "1000000"]),
    *(("--yaw", v) for v in BAD_NUMBERS),
    *(("--seed", v) for v in ["-1", str(2**64), "x"]),
]

LEARN = [
    *(("--fps", v) for v in ["0", "-25", "inf", "nan", "abc"]),
    *(("--amc-fps", v) for v in ["0", "-120", "inf", "nan"]),
    *(("--n-sequences", v) for v in ["0", "-1", "x"]),
    *(("--n-moves", v) for v in ["0", "1.5"]),
    *(("--n-clusters", v) for v in ["0", "-2", "abc"]),
    *(("--n-symbols", v) for v in ["0", "x"]),
    *(("--seed", v) for v in ["-1", str(2**63)]),
]

DEMO = [
    ("--frames", "0"),
    ("--frames", "1"),
    ("--particles", "0"),
    ("--threads", "0"),
    ("--threads", "100000"),
    ("--seed", "-1"),
]


def _check(cli: Cli, inputs: Inputs, argv: list[str], command: str, needle: str) -> None:
    before = snapshot(inputs.root)
    res = cli(argv)
    assert_user_error(res, command, needle)
    assert snapshot(inputs.root) == before  # nothing created, nothing changed


@pytest.mark.parametrize(("option", "value"), TRACK)
def test_track_bad_option(cli: Cli, inputs: Inputs, option: str, value: str) -> None:
    _check(cli, inputs, [*inputs.track(), f"{option}={value}"], "track", option)


@pytest.mark.parametrize(("option", "value"), SYNTH)
def test_synth_bad_option(cli: Cli, inputs: Inputs, option: str, value: str) -> None:
    _check(cli, inputs, [*inputs.synth(), f"{option}={value}"], "synth", option)


@pytest.mark.parametrize(("option", "value"), LEARN)
def test_learn_bad_option(cli: Cli, inputs: Inputs, option: str, value: str) -> None:
    argv = ["learn", "synthetic", "--out", str(inputs.root / "m.pt"), f"{option}={value}"]
    _check(cli, inputs, argv, "learn", option)


@pytest.mark.parametrize(("option", "value"), DEMO)
def test_demo_bad_option(cli: Cli, inputs: Inputs, option: str, value: str) -> None:
    argv = ["demo", "--out", str(inputs.root / "demo"), f"{option}={value}"]
    _check(cli, inputs, argv, "demo", option)


@pytest.mark.parametrize(
    ("argv", "command", "needle"),
    [
        (["track", "v.mp4", "--init", "i.json"], "track", "--model"),
        (["track", "v.mp4", "--model", "m.pt"], "track", "v.mp4"),  # --init is optional
        (["track", "--model", "m.pt", "--init", "i.json"], "track", "video"),
        (["synth"], "synth", "--model"),
        (["learn"], "learn", "INPUT"),
        (["track", "v", "--model", "m", "--init", "i", "--bogus"], "torchballet", "--bogus"),
        (["bogus-command"], "torchballet", "bogus-command"),
        (["learn", "synthetic", "--out"], "learn", "--out"),
    ],
)
def test_missing_or_unknown_arguments(
    cli: Cli, inputs: Inputs, argv: list[str], command: str, needle: str
) -> None:
    before = snapshot(inputs.root)
    res = cli(argv)
    # argparse reports unknown arguments from the top-level parser
    prefix = "torchballet" if command == "torchballet" else f"torchballet {command}"
    assert res.code == 2 and "Traceback" not in res.err
    lines = res.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prefix}: error: "), res.err
    assert needle.lower() in lines[0].lower()
    assert snapshot(inputs.root) == before


@pytest.mark.parametrize("value", ["-90", "45", "0.5", "720", "1e-300"])
def test_track_finite_yaw_accepted(cli: Cli, inputs: Inputs, value: str) -> None:
    res = cli([*inputs.track(), f"--yaw={value}"])
    assert res.code == 0, res.err
    assert (inputs.root / "out" / "track.json").is_file()


def test_help_and_version_exit_zero(cli: Cli) -> None:
    for argv in (["--help"], ["track", "--help"], ["--version"]):
        res = cli(argv)
        assert res.code == 0 and res.err == ""
