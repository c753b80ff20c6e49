"""track.json records the camera it tracked with (the automatic one when there is no --camera)."""

from __future__ import annotations

import json

import pytest

from torchballet.body import ArmBody, Camera


@pytest.mark.parametrize("given", [False, True])
def test_track_json_holds_the_camera(cli, inputs, given: bool) -> None:
    out = inputs.root / "out"
    extra = ["--no-report"]
    if given:
        cam_file = inputs.root / "camera.json"
        cam_file.write_text(json.dumps({"scale": 123.5, "center": [40.0, 30.0]}))
        extra += ["--camera", str(cam_file)]
    res = cli(inputs.track(*extra, out=out))
    assert res.code == 0, res.err
    cam = json.loads((out / "track.json").read_text())["camera"]
    if given:
        assert cam["scale"] == 123.5 and cam["center"] == [40.0, 30.0]
    else:
        h, w = cam["image_size"]
        want = Camera.fit_to_image(ArmBody(), h, w)
        assert cam["scale"] == pytest.approx(want.scale)
    assert cam["units"]["scale"] == "pixels per metre"
