"""Smoke tests of the evaluation scripts' options (tiny settings, seconds)."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _run(args: list[str], tmp_path: Path) -> dict:
    out = tmp_path / "out.json"
    proc = subprocess.run(
        [sys.executable, *args, "--json", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(out.read_text())


def test_eval_track_repeats_and_methods(tmp_path: Path) -> None:
    res = _run(
        [
            "scripts/eval_track.py", "--quick", "--skip-mocap", "--frames", "8",
            "--particles", "16", "--repeats", "2", "--methods", "mixture",
            "constant_velocity", "--threads", "1",
        ],
        tmp_path,
    )
    rows = res["video"]["rows"]
    assert [(r["view"], r["dynamics"]) for r in rows] == [
        ("frontal", "mixture"), ("frontal", "constant_velocity"),
        ("45deg", "mixture"), ("45deg", "constant_velocity"),
    ]
    for r in rows:
        assert r["runs"] == 2 and 0 <= r["runs_with_lost_frames"] <= 2
        assert r["mean_error_pct_arm"] >= 0


def test_eval_cmu_video_seeds_summary(tmp_path: Path, cmu_dir: Path) -> None:
    res = _run(
        [
            "scripts/eval_cmu_video.py", "--cmu", str(cmu_dir), "--frames", "6",
            "--particles", "16", "--seeds", "0", "1", "--trials", "05_08",
            "--methods", "constant_velocity",
        ],
        tmp_path,
    )
    assert [(r["trial"], r["seed"]) for r in res["rows"]] == [("05_08", 0), ("05_08", 1)]
    (summary,) = res["summary"]
    lo, hi = summary["lost_frames_pct_range"]
    assert summary["seeds"] == 2 and lo <= summary["lost_frames_pct"] <= hi

