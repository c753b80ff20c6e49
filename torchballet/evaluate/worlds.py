"""Rendering "worlds": the picture styles an evaluation tunes on and reports on.

A tracker's hyper-parameters are chosen in one world and its figures reported in the
others, so a likelihood tuned to one picture style cannot pass for a general one.
Worlds differ in palette, clothing texture, limb thickness, background clutter,
lighting drift, blur, noise and hands, and come from two renderers written apart:

* ``"studio"`` (:data:`TUNING_WORLD`): :func:`~torchballet.render.render_video` with
  its default style, the world the project's settings were chosen in;
* ``"alt_room"``: the same renderer's ``"alt"`` style (maroon check sweater, arms 20%
  thicker than the body model, grey-green cluttered room, blur) with motion blur and
  more noise;
* ``"sketch"`` and ``"sketch_dusk"``: :func:`~torchballet.render.sketch.render_sketch`,
  an independent OpenCV renderer working from the 2-D keypoints (its own limb
  widths, patterned sweaters, mittens or fists, clutter with text, lighting drift,
  blur, noise and JPEG compression).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torchballet._checks import lookup
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.render import render_video
from torchballet.render.sketch import render_sketch

__all__ = ["World", "WORLDS", "TUNING_WORLD", "get_world", "render_world", "held_out_worlds"]

_RENDERERS = ("dancer", "sketch")


@dataclass(frozen=True)
class World:
    """One picture style.

    Attributes:
        name: the registry key.
        renderer: ``"dancer"`` (:func:`~torchballet.render.render_video`) or
            ``"sketch"`` (:func:`~torchballet.render.sketch.render_sketch`).
        style: the renderer's style name.
        motion_blur: average sub-frame renders over the shutter (dancer only).
        noise_std: pixel noise (dancer only; a sketch style carries its own).
        description: one line for tables.
    """

    name: str
    renderer: str
    style: str
    motion_blur: bool = False
    noise_std: float = 0.02
    description: str = ""

    def __post_init__(self) -> None:
        if self.renderer not in _RENDERERS:
            raise ConfigError(
                f"World.renderer must be one of {', '.join(_RENDERERS)}, got {self.renderer!r}"
            )


#: The world every hyper-parameter is chosen in; all others are held out.
TUNING_WORLD = "studio"

#: name -> world.
WORLDS: dict[str, World] = {
    w.name: w
    for w in (
        World("studio", "dancer", "default",
              description="render_video default: navy knit sweater, beige room (tuning)"),
        World("alt_room", "dancer", "alt", motion_blur=True, noise_std=0.03,
              description="render_video 'alt': maroon check, thick arms, clutter, motion blur"),
        World("sketch", "sketch", "sketch",
              description="OpenCV sketch: striped rust sweater, thick arms, mittens, JPEG"),
        World("sketch_dusk", "sketch", "sketch_dusk",
              description="OpenCV sketch: dotted teal sweater, thin arms, fists, dim, noisy"),
    )
}


def get_world(name: str | World) -> World:
    """The world called ``name`` (a :class:`World` passes through).

    Raises:
        ConfigError: for an unknown name; the message lists the valid ones.
    """
    return lookup(WORLDS, name, "world", "worlds", World)


def held_out_worlds() -> list[str]:
    """Names of every world except :data:`TUNING_WORLD`."""
    return [n for n in WORLDS if n != TUNING_WORLD]


def render_world(
    world: str | World,
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    height: int = 240,
    width: int = 320,
    seed: int = 0,
) -> torch.Tensor:
    """Render ``angles`` in a world.

    Args:
        world: a name of :data:`WORLDS` or a :class:`World`.
        angles: joint angles, radians, :math:`(T, A=2, J=4)`.
        body: the body model.
        camera: the camera.
        height: ``H``.
        width: ``W``.
        seed: seeds the background, lighting and noise.

    Returns:
        float RGB frames in [0, 1], :math:`(T, 3, H, W)`.

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 48, 64)
        >>> render_world("sketch", torch.zeros(2, 2, 4), body, cam, height=48, width=64).shape
        torch.Size([2, 3, 48, 64])
    """
    w = get_world(world)
    if w.renderer == "sketch":
        return render_sketch(angles, body, camera, height=height, width=width, seed=seed,
                             style=w.style)
    return render_video(angles, body, camera, height=height, width=width, seed=seed,
                        style=w.style, motion_blur=w.motion_blur, noise_std=w.noise_std)
