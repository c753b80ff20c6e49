from __future__ import annotations

import doctest

import pytest
import torch

import torchballet.evaluate.worlds as worlds_module
from torchballet.body import ArmBody, Camera
from torchballet.errors import ConfigError
from torchballet.evaluate.worlds import (
    TUNING_WORLD,
    WORLDS,
    World,
    get_world,
    held_out_worlds,
    render_world,
)

H, W = 60, 80


def test_doctests() -> None:
    res = doctest.testmod(worlds_module, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted > 0


def test_tuning_world_is_the_default_renderer_and_the_rest_are_held_out() -> None:
    studio = get_world(TUNING_WORLD)
    assert (studio.renderer, studio.style, studio.motion_blur) == ("dancer", "default", False)
    assert TUNING_WORLD not in held_out_worlds()
    assert set(held_out_worlds()) | {TUNING_WORLD} == set(WORLDS)
    # at least one held-out world comes from the second, independent renderer
    assert any(WORLDS[w].renderer == "sketch" for w in held_out_worlds())
    assert len(WORLDS) >= 3


def test_unknown_world_and_renderer() -> None:
    with pytest.raises(ConfigError, match="valid worlds: studio"):
        get_world("studoi")
    with pytest.raises(ConfigError, match="renderer"):
        World("x", "povray", "default")


@pytest.mark.parametrize("name", list(WORLDS))
def test_every_world_renders_deterministic_frames(name: str) -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    angles = torch.zeros(3, 2, 4)
    angles[:, 0, 3] = torch.tensor([0.0, 0.5, 1.0])
    a = render_world(name, angles, body, cam, height=H, width=W, seed=1)
    b = render_world(name, angles, body, cam, height=H, width=W, seed=1)
    assert a.shape == (3, 3, H, W) and a.dtype == torch.float32
    assert float(a.min()) >= 0 and float(a.max()) <= 1
    assert torch.equal(a, b)


def test_worlds_look_different() -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    angles = torch.zeros(1, 2, 4)
    frames = {n: render_world(n, angles, body, cam, height=H, width=W, seed=0) for n in WORLDS}
    names = list(frames)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert float((frames[a] - frames[b]).abs().mean()) > 0.03, (a, b)
