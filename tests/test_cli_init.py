"""Tests of ``torchballet init``: files written, inputs checked, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.commands import _io
from torchballet.commands import init as cmd
from torchballet.data.synthetic import STANDARD_POSES
from torchballet.errors import ParseError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.render import render_video
from torchballet.render.io import write_video

BODY = ArmBody()
H, W = 120, 160


def _run(argv: list[str]) -> int:
    parser = _io.OneLineParser(prog="torchballet")
    cmd.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return _io.run_command("init", args.func, args)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("init")
    eye = torch.eye(4)
    prims = [Primitive(f"static:{n}", "static", STANDARD_POSES[n].expand(3, 4).clone(), eye,
                       torch.zeros(4), 0.01 * eye, 10.0, 2.0) for n in ("prep", "2nd")]
    MotionModel(prims, torch.full((2, 2), 0.5), torch.full((2,), 0.5), fps=25.0).save(
        d / "m.pt")
    cam = Camera.fit_to_image(BODY, H, W)
    pose = STANDARD_POSES["2nd"].expand(2, 2, 4)
    write_video(d / "v.avi", render_video(pose, BODY, cam, height=H, width=W), 25.0)
    kp = keypoints_2d(pose[0], BODY, cam).tolist()
    (d / "kp.json").write_text(json.dumps(
        {arm: dict(zip(("shoulder", "elbow", "wrist"), kp[a]))
         for a, arm in enumerate(("right", "left"))}))
    return {"dir": d, "model": d / "m.pt", "video": d / "v.avi", "kp": d / "kp.json"}


def test_keypoints_init_writes_files(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    rc = _run(["init", str(files["video"]), "--model", str(files["model"]), "--out", str(out),
               "--keypoints", str(files["kp"])])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(cmd.OUTPUT_FILES)
    doc = json.loads((out / "init.json").read_text())
    assert doc["units"] == "rad" and torch.tensor(doc["angles"]).shape == (2, 4)
    fit = json.loads((out / "init_fit.json").read_text())
    assert fit["method"] == "keypoints" and not fit["low_score"]
    cam = cmd.read_camera_json(out / "camera.json")
    assert cam.scale == pytest.approx(Camera.fit_to_image(BODY, H, W).scale, rel=0.02)
    # the track command reads init.json as its --init
    from torchballet.commands.track import load_init_angles

    assert load_init_angles(out / "init.json").shape == (2, 4)
    # a second run without --overwrite refuses, with it replaces
    args = ["init", str(files["video"]), "--model", str(files["model"]), "--out", str(out),
            "--keypoints", str(files["kp"])]
    assert _run(args) == 2
    assert _run([*args, "--overwrite"]) == 0


def test_automatic_init(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "auto"
    assert _run(["init", str(files["video"]), "--model", str(files["model"]), "--out",
                 str(out)]) == 0
    assert json.loads((out / "init_fit.json").read_text())["method"] == "auto"


def test_errors_are_one_line(files: dict[str, Path], tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"right": {"shoulder": [1, 2]}}')
    rc = _run(["init", str(files["video"]), "--model", str(files["model"]), "--out",
               str(tmp_path / "o"), "--keypoints", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "bad.json" in err
    rc = _run(["init", str(files["video"]), "--model", str(files["model"]), "--out",
               str(tmp_path / "o2"), "--frame", "50"])
    assert rc == 2 and "only 2 frames" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "o2").exists()


def test_read_helpers(tmp_path: Path) -> None:
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"scale": 200.0, "center": [10, 20], "yaw_degrees": 45}))
    cam = cmd.read_camera_json(p)
    assert cam.scale == 200.0 and cam.center == (10.0, 20.0)
    assert cam.yaw == pytest.approx(0.7853981633974483)
    p.write_text(json.dumps({"scale": -1, "center": [0, 0]}))
    with pytest.raises(ParseError, match="scale"):
        cmd.read_camera_json(p)
    p.write_text("[[[1, 2], [3, 4], [5, 6]], [[7, 8], [9, 10], [11, 12]]]")
    assert cmd.read_keypoints_json(p).shape == (2, 3, 2)
    p.write_text("[[1, 2], [3, 4]]")
    with pytest.raises(ParseError, match="shape"):
        cmd.read_keypoints_json(p)
