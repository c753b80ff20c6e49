"""Peak memory of ``torchballet track`` against the video length (issue 14, target <= 1.3x).

Writes a synthetic 320 x 240 mp4 of 150 and of 600 frames (moving blobs on a textured
background, written frame by frame so this script stays small), a small hand-made
motion model and an initial pose, then runs ``python -m torchballet.cli track`` on
each video in its own subprocess and reads that child's peak resident set size with
``os.wait4`` (the kernel's ``ru_maxrss`` of exactly that process). The baseline in the
same run is the floor every command pays: a child that only imports the CLI and the
tracker. Prints JSON::

    OMP_NUM_THREADS=1 python benchmarks/bench_cli_memory.py
    OMP_NUM_THREADS=1 python benchmarks/bench_cli_memory.py --frames 150 600 --particles 64
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch


def write_video(path: Path, n_frames: int, height: int = 240, width: int = 320) -> None:
    """A synthetic mp4: two bright blobs moving over a fixed textured background."""
    rng = np.random.default_rng(0)
    background = (rng.random((height, width, 3)) * 80 + 60).astype(np.uint8)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 25.0, (width, height))
    if not writer.isOpened():
        raise SystemExit(f"OpenCV cannot write {path} (mp4v codec missing)")
    try:
        for t in range(n_frames):
            img = background.copy()
            for k, colour in enumerate(((40, 200, 230), (230, 120, 40))):
                cx = int(width / 2 + 0.3 * width * math.sin(0.05 * t + k * math.pi))
                cy = int(height / 2 + 0.25 * height * math.cos(0.07 * t + k))
                cv2.circle(img, (cx, cy), 12, colour, -1)
            writer.write(img)
    finally:
        writer.release()


def write_model(path: Path) -> None:
    """A small hand-made two-primitive model (the memory does not depend on it)."""
    from torchballet.learn.model import MotionModel, Primitive

    t = torch.linspace(0, 1, 20).unsqueeze(1)
    eye = torch.eye(4)
    prims = []
    for i, (a, b) in enumerate(((-0.4, 0.6), (0.6, -0.4))):
        mean = a + (b - a) * t * torch.ones(1, 4)
        prims.append(
            Primitive(
                f"p{i}", "dynamic", mean, 0.95 * eye, 0.05 * mean[0], 0.01 * eye, 20.0, 3.0, 0.1
            )
        )
    MotionModel(prims, torch.full((2, 2), 0.5), torch.full((2,), 0.5), fps=25.0).save(path)


def peak_rss(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int, str]:
    """``(peak RSS in MiB, wall seconds, exit code, stderr tail)`` of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read().decode(errors="replace")
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    return usage.ru_maxrss / 1024.0, wall, proc.returncode, err[-400:]  # Linux: KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs=2, default=[150, 600], metavar=("SHORT", "LONG"))
    ap.add_argument("--particles", type=int, default=64)
    args = ap.parse_args()

    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    results: dict[str, dict[str, float | int]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-cli-memory-") as tmp:
        d = Path(tmp)
        write_model(d / "model.pt")
        (d / "init.json").write_text(json.dumps([[0.0] * 4, [0.0] * 4]))
        floor_cmd = [sys.executable, "-c", "import torchballet.cli, torchballet.track"]
        rss, wall, code, err = peak_rss(floor_cmd, env)
        if code != 0:
            raise SystemExit(f"import baseline failed ({code}): {err}")
        results["import_only"] = {"peak_rss_mib": round(rss, 1), "wall_s": round(wall, 2)}
        for n in args.frames:
            video = d / f"video_{n}.mp4"
            write_video(video, n)
            cmd = [
                sys.executable, "-m", "torchballet.cli", "track", str(video),
                "--model", str(d / "model.pt"), "--init", str(d / "init.json"),
                "--out", str(d / f"out_{n}"), "--particles", str(args.particles), "--no-progress",
            ]  # fmt: skip
            rss, wall, code, err = peak_rss(cmd, env)
            if code != 0:
                raise SystemExit(f"torchballet track on {n} frames failed ({code}): {err}")
            if not any((d / f"out_{n}").glob("overlay.*")):
                raise SystemExit(f"torchballet track on {n} frames wrote no overlay video")
            results[f"track_{n}"] = {
                "frames": n, "peak_rss_mib": round(rss, 1), "wall_s": round(wall, 2),
            }  # fmt: skip
    short, long_ = (results[f"track_{n}"]["peak_rss_mib"] for n in args.frames)
    print(
        json.dumps(
            {
                "benchmark": "cli_memory",
                "video": "320x240 mp4, synthetic",
                "particles": args.particles,
                "results": results,
                "ratio_long_over_short": round(float(long_) / float(short), 3),
                "target_ratio": 1.3,
                "python": platform.python_version(),
                "torch": torch.__version__,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
