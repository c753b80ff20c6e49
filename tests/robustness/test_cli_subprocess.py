"""A handful of real ``python -m torchballet.cli`` processes: exit codes, stderr, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.robustness.conftest import Inputs, leftovers, write_frames


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, "-m", "torchballet.cli", *argv],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
    )


def _one_line(r: subprocess.CompletedProcess[str], prefix: str, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix + ": error: "), r.stderr
    assert needle in lines[0] and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_bad_fps_one_line_exit_2(inputs: Inputs) -> None:
    r = _run([*inputs.track(), "--fps", "-5"], inputs.root)
    _one_line(r, "torchballet track", "--fps")
    assert not (inputs.root / "out").exists()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_while_tracking_leaves_nothing(inputs: Inputs) -> None:
    video = write_frames(inputs.root / "long", n=600)
    argv = inputs.track()
    argv[1] = str(video)
    argv[argv.index("--particles") + 1] = "512"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "torchballet.cli", *argv],
        cwd=inputs.root,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not leftovers(inputs.root) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)  # the staging folder appears just before tracking starts
    assert proc.poll() is None, "the run ended before it could be interrupted"
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.splitlines() == ["torchballet track: interrupted; no partial output was kept"]
    assert not (inputs.root / "out").exists() and leftovers(inputs.root) == []
