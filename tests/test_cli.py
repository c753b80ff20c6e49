import subprocess
import sys

import pytest

import torchballet
from torchballet.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert torchballet.__version__ in capsys.readouterr().out


def test_help_lists_commands(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    for cmd in ("learn", "track", "track-many", "clean", "synth", "demo"):
        assert cmd in out


def test_console_script_help():
    r = subprocess.run(
        [sys.executable, "-m", "torchballet.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0
    assert "torchballet" in r.stdout


def test_demo_refuses_foreign_folder(tmp_path, capsys):
    (tmp_path / "mine.txt").write_text("user data")
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert "not made by torchballet" in capsys.readouterr().err
    assert (tmp_path / "mine.txt").read_text() == "user data"


def test_synth_missing_model(tmp_path, capsys):
    code = main(["synth", "--model", str(tmp_path / "nope.pt"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "nope.pt" in capsys.readouterr().err
