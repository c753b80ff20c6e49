"""Many videos at once (issue 15): workers, in-process batching, the step, thread defaults.

Every figure is a whole tracker step (prepare + predict + image likelihood + resample)
on rendered 240 x 320 frames of the ``bench_tracker`` model, with its baseline in the
same run. Each timing runs in a fresh child process (so thread settings and the
OpenMP wait policy are its own), best of ``--reps``. Sections (``--sections``):

* ``profile``: where a step's time goes, ms per step and per video, at B = 1, 4 and 8
  videos and P = 8 (nearly all of it does not scale with P) and P = 512 particles, from
  cProfile's cumulative times, in the trees of ``--old`` and ``--new`` (see ``step``)
  interleaved for ``--rounds`` rounds, medians.
* ``threads``: B = 1, P = 512 at 1 and at all cores' torch threads, under OpenMP's
  default (spinning) wait and under ``OMP_WAIT_POLICY=PASSIVE``, on the machine as it
  is and with another process busy on one core (a Python spin loop started here);
  the rule in :mod:`torchballet._threads` was chosen from this table.
* ``malloc``: one thread with and without Dask's default worker environment variable
  ``MALLOC_TRIM_THRESHOLD_=65536`` (which ``track_many`` leaves out), alternating pairs.
* ``batching``: B = 1 against B = 4 and 8 videos in one ``Tracker.track`` call, as
  video-frames per second in total (target 2x at B = 4, 3x at B = 8).
* ``step``: the same step at P = 512 and at P = 8 (its cost that does not scale with P),
  B = 1, and at B = 4 and 8 (P = 512), in the tree of ``--new`` (a revision or a folder;
  default: this working tree) and in the tree of ``--old REV`` (``git archive``: the code before the
  likelihood's per-frame work was made cheaper), interleaved run by run for
  ``--rounds`` rounds in alternating order; medians (and minima) of wall and CPU
  milliseconds per step, video-frames per second and the B = 4, 8 throughput ratios
  against B = 1 of each tree.
* ``workers``: ``track_many`` on 4 videos with 1 worker against 2 workers (each with
  its default threads, ``cores // workers``), target 1.6x; cluster start-up timed apart.

Prints JSON::

    OMP_NUM_THREADS=1 python benchmarks/bench_many.py --quick
    OMP_NUM_THREADS=1 python benchmarks/bench_many.py --sections threads step --old HEAD~3
    OMP_NUM_THREADS=1 python benchmarks/bench_many.py --sections profile step --rounds 3
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
#: The tree before the likelihood's per-frame work of issue 15 (``--old`` default).
OLD_REV = "6c2abd9"


# --------------------------------------------------------------------------- child side


def child(spec: dict) -> dict:
    """One timing in this (fresh) process: frames/s of ``Tracker.track`` per ``spec``."""
    torch.set_num_threads(int(spec["threads"]))
    sys.path.insert(0, str(HERE))
    from bench_tracker import bench_model, truth_angles

    import torchballet
    from torchballet.body import ArmBody, Camera
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.track import Tracker

    frames = torch.load(spec["frames"])
    b, p, reps = int(spec["b"]), int(spec["p"]), int(spec["reps"])
    model = bench_model()
    init = truth_angles(model, 1)[0]
    body = ArmBody()
    cam = Camera.fit_to_image(body, int(frames.shape[-2]), int(frames.shape[-1]))
    video = frames.unsqueeze(0).expand(b, -1, -1, -1, -1).contiguous() if b > 1 else frames
    tracker = Tracker(model, ImageLikelihood(body, cam), n_particles=p, seed=0)
    tracker.track(video[..., :3, :, :, :], init)  # warm-up
    n = int(frames.shape[0])
    if spec.get("profile"):
        return profile_parts(tracker, video, init, n, b)
    best = cpu = float("inf")
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        res = tracker.track(video, init)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return {
        "fps": round(n / best, 2),
        "video_fps": round(b * n / best, 2),
        "ms_per_step": round(1000 * best / n, 2),
        "cpu_ms_per_step": round(1000 * cpu / n, 2),
        "threads": torch.get_num_threads(),
        "checksum": round(float(res.angles.double().sum()), 6),
        "tree": str(Path(torchballet.__file__).parents[1]),
    }


#: Where a step's time goes: (label, file suffix, function name) of cProfile entries.
PARTS = (
    ("likelihood.initialize (once, per step share)", "likelihood/image.py", "initialize"),
    ("likelihood.prepare (per frame)", "likelihood/image.py", "prepare"),
    ("likelihood.update (appearance, per frame)", "likelihood/image.py", "update"),
    ("likelihood scoring", "track/tracker.py", "score"),
    ("likelihood.confidence", "", "confidence"),
    ("likelihood.posterior_mean", "", "posterior_mean"),
    ("dynamics.predict", "track/mixture.py", "predict"),
    ("dynamics.primitive_probs + free_probs", "track/mixture.py", "primitive_probs"),
    ("", "track/mixture.py", "free_probs"),
    ("reweight", "track/filter.py", "reweight"),
    ("resampling", "track/resampling.py", "resample_if_needed"),
    ("resampling gather", "track/filter.py", "gather_particles"),
)


def profile_parts(
    tracker: object, video: torch.Tensor, init: torch.Tensor, n: int, b: int = 1
) -> dict:
    """Milliseconds per step in each part of :data:`PARTS` (cProfile cumulative times).

    With ``b`` videos per step, ``per_video`` gives each part's milliseconds per step
    divided by ``b``.
    """
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    tracker.track(video, init)  # type: ignore[attr-defined]
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = max(ct for (_f, _l, name), (_cc, _nc, _tt, ct, _c) in stats.items() if name == "track")
    out: dict[str, float] = {"whole step": round(1000 * total / n, 2)}
    label = ""
    for part, suffix, func in PARTS:
        label = part or label  # an empty label adds to the one before
        ct = sum(
            v[3] for (f, _l, name), v in stats.items() if name == func and f.endswith(suffix)
        )
        out[label] = round(out.get(label, 0.0) + 1000 * ct / n, 2)
    named = sum(v for k, v in out.items() if k != "whole step")
    out["rest (tracker loop, Python)"] = round(out["whole step"] - named, 2)
    if b == 1:
        return out
    return {"per_step": out, "per_video": {k: round(v / b, 2) for k, v in out.items()}}


# --------------------------------------------------------------------------- parent side


def run_child(spec: dict, *, tree: Path | None = None, env: dict | None = None) -> dict:
    """``child(spec)`` in a new process (importing torchballet from ``tree``)."""
    e = dict(os.environ if env is None else env)
    if tree is not None:
        e["PYTHONPATH"] = str(tree) + os.pathsep + e.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(spec)],
        env=e, capture_output=True, text=True, check=False, cwd=tempfile.gettempdir(),
    )
    if out.returncode != 0:
        raise SystemExit(f"child {spec} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


@contextlib.contextmanager
def busy_core() -> Iterator[None]:
    """Another process busy on one core (a Python spin loop) while the block runs."""
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        yield
    finally:
        proc.kill()
        proc.wait()


def load() -> float:
    return round(os.getloadavg()[0], 2)


def section_threads(frames: str, reps: int, cores: int) -> dict:
    drop = ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "MALLOC_TRIM_THRESHOLD_")
    base = {k: v for k, v in os.environ.items() if k not in drop}
    out: dict[str, object] = {}
    for machine in ("as_is", "one_core_busy"):
        ctx = busy_core() if machine == "one_core_busy" else contextlib.nullcontext()
        with ctx:
            rows: dict[str, object] = {"load_1min_at_start": load()}
            for policy in ("default", "passive"):
                for n in sorted({1, cores}):
                    env = dict(base, OMP_NUM_THREADS=str(n))
                    if policy == "passive":
                        env["OMP_WAIT_POLICY"] = "PASSIVE"
                    spec = {"b": 1, "p": 512, "threads": n, "reps": reps, "frames": frames}
                    rows[f"{policy}_wait_threads{n}_fps"] = run_child(spec, env=env)["fps"]
            out[machine] = rows
    from torchballet._threads import default_threads

    out["chosen_default_threads"] = {
        "one_process_default_wait": default_threads(1, passive=False),
        "one_process_passive_wait": default_threads(1, passive=True),
        "two_workers_passive_wait": default_threads(2, passive=True),
    }
    return out


def section_profile(frames: str, trees: dict[str, tuple[Path, str]], rounds: int) -> dict:
    """cProfile's parts per step of each tree at B = 1, 4, 8 x P = 8, 512.

    The trees run interleaved, ``rounds`` times in alternating order; each part is the
    median over the rounds of its milliseconds per step divided by B (per video).
    """
    out: dict[str, object] = {
        "note": "cProfile adds overhead to every call: shares, not speeds; ms per step per video",
        "trees": {name: label for name, (_t, label) in trees.items()},
        "rounds": rounds,
    }
    names = list(trees)
    runs: dict[tuple[str, int, int], list[dict[str, float]]] = {}
    loads = []
    for r in range(rounds):
        for b in (1, 4, 8):
            for p in (8, 512):
                spec = {"b": b, "p": p, "threads": 1, "reps": 1, "frames": frames, "profile": True}
                for name in names if r % 2 == 0 else names[::-1]:
                    res = run_child(spec, tree=trees[name][0])
                    runs.setdefault((name, b, p), []).append(res.get("per_video", res))
                    loads.append(load())
    for name in names:
        out[name] = {
            f"B{b}_P{p}": {
                part: round(_median([x[part] for x in runs[(name, b, p)]]), 2)
                for part in runs[(name, b, p)][0]
            }
            for b in (1, 4, 8) for p in (8, 512)
        }
    out["load_1min"] = {"min": min(loads), "median": round(_median(loads), 2), "max": max(loads)}
    return out


def section_malloc(frames: str, reps: int, pairs: int = 4) -> dict:
    """One thread with and without Dask's default ``MALLOC_TRIM_THRESHOLD_=65536``."""
    base = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    runs: dict[str, list[float]] = {"unset": [], "65536": []}
    for i in range(pairs):  # alternating pairs: the machine's load drifts
        for key in ("unset", "65536") if i % 2 == 0 else ("65536", "unset"):
            env = dict(base, OMP_NUM_THREADS="1")
            if key != "unset":
                env["MALLOC_TRIM_THRESHOLD_"] = key
            spec = {"b": 1, "p": 512, "threads": 1, "reps": reps, "frames": frames}
            runs[key].append(run_child(spec, env=env)["fps"])
    med = {k: sorted(v)[len(v) // 2] for k, v in runs.items()}
    return {
        "fps_runs": runs,
        "median_fps": med,
        "slowdown_with_trim": round(med["unset"] / med["65536"], 2),
    }


def section_batching(frames: str, reps: int) -> dict:
    out: dict[str, object] = {}
    for b in (1, 4, 8):
        r = run_child({"b": b, "p": 512, "threads": 1, "reps": reps, "frames": frames})
        out[f"B{b}_video_fps"] = r["video_fps"]
    out["speedup_B4"] = round(out["B4_video_fps"] / out["B1_video_fps"], 2)  # type: ignore[operator]
    out["speedup_B8"] = round(out["B8_video_fps"] / out["B1_video_fps"], 2)  # type: ignore[operator]
    out["target"] = "B4 >= 2x, B8 >= 3x the video-frames/s of B1 (P = 512, 1 thread)"
    return out


@contextlib.contextmanager
def archived_tree(rev: str) -> Iterator[tuple[Path, str]]:
    """``torchballet`` of git revision ``rev`` in a temporary folder, and its short hash."""
    with tempfile.TemporaryDirectory(prefix="bench-many-tree-") as tmp:
        archive = subprocess.run(
            ["git", "-C", str(REPO), "archive", rev, "torchballet"],
            capture_output=True, check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        commit = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", rev],
            capture_output=True, text=True, check=True,
        ).stdout.strip()
        yield Path(tmp), commit


@contextlib.contextmanager
def resolved_tree(spec: str | None) -> Iterator[tuple[Path, str]]:
    """The tree of ``--old`` / ``--new``: the working tree, a prepared folder or a revision."""
    if spec is None:
        yield REPO, "working tree"
    elif Path(spec, "torchballet").is_dir():
        yield Path(spec).resolve(), f"folder {Path(spec).resolve()}"
    else:
        with archived_tree(spec) as (tree, commit):
            yield tree, f"{spec} ({commit})"


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else 0.5 * (ordered[mid - 1] + ordered[mid])


#: (B, P) of the step section: the step at P = 512 and its fixed part (P = 8) alone,
#: then batches of 4 and 8 videos.
STEP_RUNS = ((1, 512), (1, 8), (4, 512), (8, 512))


def section_step(
    frames: str, reps: int, trees: dict[str, tuple[Path, str]], rounds: int
) -> dict:
    out: dict[str, object] = {"old_rev": trees["old"][1], "new_rev": trees["new"][1]}
    runs: dict[tuple[str, int, int], list[dict]] = {}
    loads = []
    for r in range(rounds):  # interleaved, alternating order: the machine's load drifts
        for b, p in STEP_RUNS:
            spec = {"b": b, "p": p, "threads": 1, "reps": reps, "frames": frames}
            for name in ("old", "new") if r % 2 == 0 else ("new", "old"):
                runs.setdefault((name, b, p), []).append(run_child(spec, tree=trees[name][0]))
                loads.append(load())
    for b, p in STEP_RUNS:
        row: dict[str, object] = {}
        for name in ("old", "new"):
            rs = runs[(name, b, p)]
            ms = [x["ms_per_step"] for x in rs]
            row[f"{name}_ms_per_step_median"] = round(_median(ms), 2)
            row[f"{name}_ms_per_step_min"] = round(min(x["ms_per_step"] for x in rs), 2)
            row[f"{name}_cpu_ms_per_step_median"] = round(
                _median([x["cpu_ms_per_step"] for x in rs]), 2)
            row[f"{name}_video_fps_median"] = round(_median([x["video_fps"] for x in rs]), 2)
        row["speedup_median"] = round(
            row["old_ms_per_step_median"] / row["new_ms_per_step_median"], 2)  # type: ignore[operator]
        row["same_numbers"] = len({x["checksum"] for name in ("old", "new")
                                   for x in runs[(name, b, p)]}) == 1
        out[f"B{b}_P{p}"] = row
    for name in ("old", "new"):
        base = out["B1_P512"][f"{name}_video_fps_median"]  # type: ignore[index]
        out[f"{name}_batching"] = {
            f"B{b}_vs_B1": round(out[f"B{b}_P512"][f"{name}_video_fps_median"] / base, 2)  # type: ignore[index]
            for b in (4, 8)
        }
    out["rounds"] = rounds
    out["load_1min"] = {
        "min": min(loads), "median": round(_median(loads), 2), "max": max(loads)
    }
    out["target"] = (
        "P512 new >= 2x old; P8 (the cost that does not scale with P) <= 3 ms; "
        "B4 >= 2x, B8 >= 3x the video-frames/s of B1"
    )
    return out


def section_workers(n_videos: int, n_frames: int, particles: int, rounds: int) -> dict:
    sys.path.insert(0, str(HERE))
    from bench_tracker import bench_model, truth_angles

    from torchballet._threads import default_threads
    from torchballet.body import ArmBody, Camera
    from torchballet.commands import many
    from torchballet.render import render_video
    from torchballet.render.io import write_video

    out: dict[str, object] = {"videos": n_videos, "frames": n_frames, "particles": particles}
    with tempfile.TemporaryDirectory(prefix="bench-many-") as tmp:
        root = Path(tmp)
        model = bench_model()
        body = ArmBody()
        cam = Camera.fit_to_image(body, 240, 320)
        videos = []
        for v in range(n_videos):
            truth = truth_angles(model, n_frames, seed=v)
            path = write_video(root / f"v{v}.mp4", render_video(truth, body, cam, seed=v))
            many.init_sidecar(path).write_text(json.dumps(truth[0].tolist()))
            videos.append(path)
        model_path = root / "model.pt"
        model.save(model_path)
        opts = many.TrackOptions(n_particles=particles)
        runs: dict[int, list[dict]] = {1: [], 2: []}
        for r in range(rounds):  # interleaved, alternating order: the machine's load drifts
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                threads = default_threads(workers, passive=True)
                t0 = time.perf_counter()
                with many._client(None, workers, threads) as client:
                    client.wait_for_workers(workers)
                    start = time.perf_counter() - t0
                    t1 = time.perf_counter()
                    res = many.track_many(
                        videos, model_path, out_dir=root / f"out{workers}-{r}",
                        scheduler=client, threads=threads, options=opts, progress=False,
                    )
                    run = time.perf_counter() - t1
                bad = [x.error for x in res if x.status != "done"]
                if bad:
                    raise SystemExit(f"track_many failed: {bad}")
                busy = sum(x.seconds or 0.0 for x in res)
                runs[workers].append({
                    "threads_per_worker": threads,
                    "cluster_start_s": round(start, 2),
                    "run_s": round(run, 2),
                    "video_frames_per_s": round(n_videos * n_frames / run, 2),
                    "task_s_sum": round(busy, 2),
                    "parallelism": round(busy / run, 2),
                    "load_1min_after": load(),
                })
        for workers in (1, 2):
            out[f"workers{workers}_runs"] = runs[workers]
            out[f"workers{workers}"] = min(runs[workers], key=lambda x: x["run_s"])
        w1, w2 = out["workers1"], out["workers2"]
        out["speedup_2_vs_1"] = round(w1["run_s"] / w2["run_s"], 2)  # type: ignore[index]
        out["speedup_2_vs_1_with_start"] = round(
            (w1["run_s"] + w1["cluster_start_s"]) / (w2["run_s"] + w2["cluster_start_s"]), 2  # type: ignore[index]
        )
        out["target"] = ">= 1.6x with 2 workers"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="fewer frames and repetitions")
    ap.add_argument("--reps", type=int, default=None, help="repetitions per timing (best of)")
    ap.add_argument(
        "--sections", nargs="+",
        default=["profile", "threads", "malloc", "batching", "step", "workers"],
        choices=["profile", "threads", "malloc", "batching", "step", "workers"],
    )
    ap.add_argument(
        "--old", default=OLD_REV, help="git revision of the old step (default %(default)s)"
    )
    ap.add_argument(
        "--new", default=None,
        help="git revision, or a folder holding a torchballet package, of the new step "
        "(default: the working tree)",
    )
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the step section")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return
    from torchballet._threads import available_cores

    cores = available_cores()
    reps = args.reps or (1 if args.quick else 3)
    n_frames = 10 if args.quick else 30
    out: dict[str, object] = {
        "benchmark": "many",
        "torch": torch.__version__,
        "machine": platform.machine(),
        "cores": cores,
        "frames": n_frames,
        "reps": reps,
        "load_1min_at_start": load(),
        "note": "shared machine: the load average shows how busy it was; timings noisy",
    }
    torch.set_num_threads(1)
    sys.path.insert(0, str(HERE))
    from bench_tracker import bench_model, truth_angles

    from torchballet.body import ArmBody, Camera
    from torchballet.render import render_video

    model = bench_model()
    body = ArmBody()
    frames = render_video(truth_angles(model, n_frames), body, Camera.fit_to_image(body, 240, 320))
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-many-frames-"))
        fpath = str(Path(tmp) / "frames.pt")
        torch.save(frames, fpath)
        trees = {} if not {"profile", "step"} & set(args.sections) else {
            "old": stack.enter_context(resolved_tree(args.old)),
            "new": stack.enter_context(resolved_tree(args.new)),
        }
        if "profile" in args.sections:
            out["profile"] = section_profile(fpath, trees, args.rounds)
        if "threads" in args.sections:
            out["threads"] = section_threads(fpath, reps, cores)
        if "malloc" in args.sections:
            out["malloc"] = section_malloc(fpath, reps)
        if "batching" in args.sections:
            out["batching"] = section_batching(fpath, reps)
        if "step" in args.sections:
            out["step"] = section_step(fpath, reps, trees, args.rounds)
    if "workers" in args.sections:
        out["workers"] = section_workers(
            4, 20 if args.quick else 60, 128 if args.quick else 512, 1 if args.quick else 2
        )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
