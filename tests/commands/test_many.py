"""track_many: one folder per video equal to `torchballet track`, resume, failures, clusters."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from torchballet.commands.many import (
    MARKER_SUFFIX,
    SUMMARY_FILE,
    TrackOptions,
    init_sidecar,
    output_names,
    track_many,
)
from torchballet.errors import ConfigError, ParseError

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")

H, W, T = 60, 80, 5
OPTS = TrackOptions(n_particles=16, seed=3)


def tiny_model():
    from torchballet.learn.model import MotionModel, Primitive

    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 6).unsqueeze(1)
    prims = []
    for i in range(3):
        a, b = torch.rand(2, 4, generator=g) - 0.5
        prims.append(
            Primitive(f"p{i}", "dynamic", a + (b - a) * t, 0.95 * torch.eye(4), 0.05 * a,
                      0.01 * torch.eye(4), 6.0, 2.0, 0.1)
        )
    trans = torch.full((3, 3), 1.0 / 3)
    return MotionModel(prims, trans, torch.full((3,), 1.0 / 3), fps=25.0)


def make_inputs(root: Path, n_videos: int = 2) -> tuple[list[Path], Path, Path]:
    """``n_videos`` image-folder videos with ``<stem>.init.json`` beside them, a model file."""
    from torchballet.body import ArmBody, Camera
    from torchballet.render import render_video
    from torchballet.render.io import write_video

    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    videos = []
    for v in range(n_videos):
        g = torch.Generator().manual_seed(v)
        angles = 0.3 * torch.randn(1, 2, 4, generator=g) + 0.05 * torch.randn(T, 2, 4, generator=g)
        frames = render_video(angles, body, cam, height=H, width=W, seed=v)
        path = write_video(root / f"clip{v}", frames)
        init_sidecar(path).write_text(json.dumps(angles[0].tolist()))
        videos.append(path)
    model_path = root / "model.pt"
    tiny_model().save(model_path)
    init = root / "init.json"
    init.write_text(json.dumps([[0.1, 0.0, 0.0, 0.2], [0.1, 0.0, 0.0, 0.2]]))
    return videos, model_path, init


@pytest.fixture(scope="module")
def client():
    """An in-process Dask cluster (threads, no processes) shared by the module."""
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    with cluster, distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return make_inputs(tmp_path_factory.mktemp("many-in"))


def load_folder(folder: Path) -> tuple[dict, dict, list[str]]:
    with np.load(folder / "track.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads((folder / "track.json").read_text()), sorted(
        p.name for p in folder.iterdir()
    )


def track_alone(video: Path, model: Path, init: Path, out: Path) -> None:
    """``torchballet track`` on one video, with the options of OPTS."""
    from torchballet.commands import _io, track

    parser = _io.OneLineParser(prog="torchballet")
    track.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["track", str(video), "--model", str(model), "--init", str(init), "--out", str(out),
         "--particles", str(OPTS.n_particles), "--seed", str(OPTS.seed), "--no-progress"]
    )
    assert args.func(args) == 0


# --------------------------------------------------------------------------- names, options


def test_output_names_smoke():
    assert output_names(["a/x.mp4", "b/y"]) == ["x", "y"]


def test_output_names_clash_uses_parents():
    names = output_names(["s/cam1/take.mp4", "s/cam2/take.mp4", "s/other.mp4"])
    assert names == ["cam1__take", "cam2__take", "other"]
    assert len(set(output_names(["a/T.mp4", "b/t.mp4"]))) == 2  # case-insensitive clash


def test_output_names_exception_duplicate():
    with pytest.raises(ConfigError, match="twice"):
        output_names(["a/x.mp4", "a/../a/x.mp4"])


def test_init_sidecar():
    assert init_sidecar("a/b.mp4") == Path("a/b.init.json")
    assert init_sidecar("a/frames") == Path("a/frames.init.json")


@pytest.mark.parametrize(
    "kwargs",
    [{"n_particles": 0}, {"n_particles": True}, {"dynamics": "x"}, {"seed": -1},
     {"yaw_degrees": float("nan")}, {"fps": 0.0}, {"hand_weight": -0.5},
     {"hand_weight": float("inf")}, {"search": "x"},
     {"search": "image", "dynamics": "constant_velocity"}],
)
def test_track_options_exception(kwargs):
    with pytest.raises(ConfigError):
        TrackOptions(**kwargs)


def test_track_many_exception_bad_arguments(inputs, tmp_path, client):
    videos, model, init = inputs
    with pytest.raises(ConfigError, match="no videos"):
        track_many([], model, out_dir=tmp_path / "o", scheduler=client)
    with pytest.raises(ConfigError, match="workers"):
        track_many(videos, model, out_dir=tmp_path / "o", workers=0)
    with pytest.raises(ParseError, match="no such file"):
        track_many(videos, tmp_path / "missing.pt", out_dir=tmp_path / "o", scheduler=client)
    bad = tmp_path / "bad.json"
    bad.write_text("[[1, 2]]")
    with pytest.raises(ParseError, match="2 x 4"):
        track_many(videos, model, init=bad, out_dir=tmp_path / "o", scheduler=client)
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="not a folder"):
        track_many(videos, model, out_dir=tmp_path / "file", scheduler=client)


# --------------------------------------------------------------------------- behaviour


def test_track_many_processes_equal_track_alone(inputs, tmp_path):
    """Two worker processes; each folder equals `torchballet track` on that video alone."""
    videos, model, init = inputs
    out = tmp_path / "many"
    outcomes = track_many(videos, model, init=init, out_dir=out, workers=2, threads=1,
                          options=OPTS, progress=False)
    assert [o.status for o in outcomes] == ["done", "done"], [o.error for o in outcomes]
    assert [o.frames for o in outcomes] == [T, T]
    for v, o in zip(videos, outcomes):
        alone = tmp_path / f"alone-{v.name}"
        track_alone(v, model, init, alone)
        a_arrays, a_doc, a_files = load_folder(alone)
        m_arrays, m_doc, m_files = load_folder(o.folder)
        assert m_files == a_files
        assert a_arrays.keys() == m_arrays.keys()
        for k in a_arrays:
            np.testing.assert_array_equal(m_arrays[k], a_arrays[k], err_msg=k)
        assert m_doc == a_doc
        assert (out / (o.folder.name + MARKER_SUFFIX)).is_file()


def test_track_many_feature_sidecars_and_resume(inputs, tmp_path, client):
    videos, model, _ = inputs
    out = tmp_path / "o"
    first = track_many(videos, model, out_dir=out, scheduler=client, options=OPTS)
    assert [o.status for o in first] == ["done", "done"]
    for v, o in zip(videos, first):  # each video started from its own sidecar pose
        doc = json.loads((o.folder / "track.json").read_text())
        assert doc["video"] == str(v)
    stamp = (first[0].folder / "track.npz").stat().st_mtime_ns
    again = track_many(videos, model, out_dir=out, scheduler=client, options=OPTS)
    assert [o.status for o in again] == ["skipped", "skipped"]
    assert (first[0].folder / "track.npz").stat().st_mtime_ns == stamp
    # An interrupted run: one video's marker missing and its folder gone -> only it reruns.
    marker = out / (first[1].folder.name + MARKER_SUFFIX)
    marker.unlink()
    for p in first[1].folder.iterdir():
        p.unlink()
    first[1].folder.rmdir()
    third = track_many(videos, model, out_dir=out, scheduler=client, options=OPTS)
    assert [o.status for o in third] == ["skipped", "done"]
    summary = json.loads((out / SUMMARY_FILE).read_text())
    assert (summary["done"], summary["skipped"], summary["failed"]) == (1, 1, 0)


def test_track_many_other_options_not_skipped(inputs, tmp_path, client):
    videos, model, init = inputs
    out = tmp_path / "o"
    track_many(videos[:1], model, init=init, out_dir=out, scheduler=client, options=OPTS)
    other = TrackOptions(n_particles=16, seed=4)
    res = track_many(videos[:1], model, init=init, out_dir=out, scheduler=client, options=other)
    assert res[0].status == "failed" and "another" in (res[0].error or "")
    res = track_many(videos[:1], model, init=init, out_dir=out, scheduler=client,
                     options=other, overwrite=True)
    assert res[0].status == "done"
    assert json.loads((res[0].folder / "track.json").read_text())["seed"] == 4


def test_track_many_failing_video_does_not_stop_others(inputs, tmp_path, client):
    videos, model, init = inputs
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"not a video")
    no_pose = tmp_path / "no_pose"
    no_pose.mkdir()
    (tmp_path / "no_pose" / "frame_00000.png").write_bytes(b"")
    res = track_many([broken, videos[0], no_pose], model, out_dir=tmp_path / "o",
                     init={str(broken): init, str(videos[0]): init}, scheduler=client,
                     options=OPTS)
    assert [o.status for o in res] == ["failed", "done", "failed"]
    assert "broken.mp4" in (res[0].error or "")
    assert "no entry" in (res[2].error or "")
    assert not (tmp_path / "o" / "broken").exists()
    assert not (tmp_path / "o" / ("broken" + MARKER_SUFFIX)).exists()
    summary = json.loads((tmp_path / "o" / SUMMARY_FILE).read_text())
    assert summary["failed"] == 2 and summary["videos"][0]["error"] == res[0].error


def test_track_many_missing_sidecar_reported(inputs, tmp_path, client):
    videos, model, _ = inputs
    lonely = tmp_path / "lonely"
    lonely.mkdir()
    res = track_many([lonely], model, out_dir=tmp_path / "o", scheduler=client, options=OPTS)
    assert res[0].status == "failed" and "lonely.init.json" in (res[0].error or "")


def test_track_many_refuses_foreign_folder(inputs, tmp_path, client):
    videos, model, init = inputs
    out = tmp_path / "o"
    (out / videos[0].name).mkdir(parents=True)
    (out / videos[0].name / "mine.txt").write_text("keep me")
    res = track_many(videos[:1], model, init=init, out_dir=out, scheduler=client,
                     options=OPTS, overwrite=True)
    assert res[0].status == "failed" and "did not write" in (res[0].error or "")
    assert (out / videos[0].name / "mine.txt").read_text() == "keep me"


def test_track_many_scheduler_address(inputs, tmp_path, client):
    """The same code on an existing cluster, reached by its address."""
    videos, model, init = inputs
    res = track_many(videos[:1], model, init=init, out_dir=tmp_path / "o",
                     scheduler=client.scheduler.address, options=OPTS)
    assert res[0].status == "done"


def test_track_many_unreachable_scheduler(inputs, tmp_path, monkeypatch):
    from torchballet.commands import many

    monkeypatch.setattr(many, "CONNECT_TIMEOUT_S", 1.0)
    videos, model, init = inputs
    with pytest.raises(ConfigError, match="scheduler"):
        track_many(videos[:1], model, init=init, out_dir=tmp_path / "o",
                   scheduler="tcp://127.0.0.1:1", options=OPTS)


def test_local_cluster_workers_wait_passively():
    """OpenMP's wait policy reaches the spawned workers; this process's environment is kept."""
    from torchballet.commands import many

    before = dict(os.environ)
    with many._client(None, 1, 1) as c:
        policy = c.run(os.getenv, "OMP_WAIT_POLICY")
        threads = c.run(torch.get_num_threads)
    expected = os.environ.get("OMP_WAIT_POLICY", "PASSIVE")
    assert list(policy.values()) == [expected]
    assert list(threads.values()) == [1]
    assert dict(os.environ) == before


def test_progress_bars_count_frames_from_events():
    from torchballet.commands.many import _Progress

    bar = _Progress(n_videos=3, done=1, show=True)
    try:
        assert bar.videos is not None and bar.frames is not None
        assert bar.videos.n == 1  # the skipped video counts as done
        for done in (0, 3, 5, 5):
            bar.event((0.0, {"i": 0, "n": 5, "done": done}))
        bar.event((0.0, {"i": 1, "n": None, "done": 2}))  # a video of unknown length
        bar.event((0.0, "not a progress message"))
        assert bar.frames.n == 7 and bar.frames.total == 5
        bar.video_done()
        assert bar.videos.n == 2
    finally:
        bar.close()
