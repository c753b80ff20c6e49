"""The look of the synthetic dancer video: materials, styles and their textures.

:data:`STYLES` names the looks (a registry: :func:`get_style` fails with the list of
valid names); a :class:`Material` is a surface colour with a knit, check or plain
texture in limb-surface coordinates, so the texture moves with the limb.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torchballet._checks import lookup
from torchballet.errors import ConfigError

__all__ = ["Material", "RenderStyle", "STYLES", "get_style", "texture"]


@dataclass(frozen=True)
class Material:
    """A surface colour and texture.

    Attributes:
        rgb: base colour in [0, 1].
        texture: ``"knit"`` (ribs along the limb plus stripes around it), ``"check"``
            (a check pattern), or ``"plain"``.
        amplitude: relative contrast of the texture (0 = none).
        period: texture period in metres on the body surface.
    """

    rgb: tuple[float, float, float]
    texture: str = "plain"
    amplitude: float = 0.0
    period: float = 0.06


@dataclass(frozen=True)
class RenderStyle:
    """The look of a synthetic video.

    Attributes:
        clothing: the sweater: arms and torso (one material, as in the paper).
        skin: hands, neck and head.
        hair: top of the head.
        legs: below the hips.
        wall_rgb_low: lower corner of the random wall colour box.
        wall_rgb_high: upper corner of the random wall colour box.
        n_rects: number of random rectangles (posters, shelves, furniture).
        n_lines: number of random straight lines (cables, shelf edges).
        n_discs: number of random discs (clocks, lamps).
        window: draw a window frame (``True``) or a door frame (``False``).
        lighting_amplitude: relative amplitude of the slow brightness variation.
        blur_sigma: Gaussian blur of every frame in pixels (0 = none).
        thickness_scale: factor on the arm radii (the body model's radii times this).
        shade_ambient: ambient share of the limb shading (1 = flat).
    """

    clothing: Material
    skin: Material
    hair: Material
    legs: Material
    wall_rgb_low: tuple[float, float, float] = (0.55, 0.52, 0.45)
    wall_rgb_high: tuple[float, float, float] = (0.85, 0.82, 0.74)
    n_rects: int = 7
    n_lines: int = 6
    n_discs: int = 1
    window: bool = True
    lighting_amplitude: float = 0.08
    blur_sigma: float = 0.0
    thickness_scale: float = 1.0
    shade_ambient: float = 0.45


#: Named styles: ``"default"`` (dark navy knit sweater, beige room) and ``"alt"``
#: (maroon check, darker skin, grey-green room, more clutter, blur, arms 20% thicker
#: than the body model) for robustness tests.
STYLES: dict[str, RenderStyle] = {
    "default": RenderStyle(
        clothing=Material((0.17, 0.19, 0.32), "knit", 0.10, 0.07),
        skin=Material((0.93, 0.75, 0.63)),
        hair=Material((0.25, 0.16, 0.10)),
        legs=Material((0.08, 0.08, 0.09)),
    ),
    "alt": RenderStyle(
        clothing=Material((0.46, 0.11, 0.14), "check", 0.14, 0.05),
        skin=Material((0.60, 0.42, 0.31)),
        hair=Material((0.08, 0.07, 0.07)),
        legs=Material((0.20, 0.22, 0.30)),
        wall_rgb_low=(0.35, 0.42, 0.38),
        wall_rgb_high=(0.70, 0.78, 0.72),
        n_rects=11,
        n_lines=10,
        n_discs=3,
        window=False,
        lighting_amplitude=0.12,
        blur_sigma=0.8,
        thickness_scale=1.2,
        shade_ambient=0.55,
    ),
}


def get_style(style: str | RenderStyle) -> RenderStyle:
    """Resolve a style name (see :data:`STYLES`) or pass a :class:`RenderStyle` through.

    Raises:
        ConfigError: for an unknown name (the message lists the valid ones).
    """
    return lookup(STYLES, style, "render style", "styles", RenderStyle)


def texture(mat: Material, along: torch.Tensor, across: torch.Tensor) -> torch.Tensor:
    """Relative brightness modulation of a material at surface coordinates (metres)."""
    if mat.texture == "plain" or mat.amplitude == 0.0:
        return torch.zeros_like(along)
    a, p = mat.amplitude, mat.period
    if mat.texture == "knit":
        # Ribs running along the limb plus soft stripes around it: a knit sweater.
        ribs = torch.cos(2 * math.pi * across / (0.15 * p))
        stripes = torch.tanh(4.0 * torch.sin(2 * math.pi * along / p))
        return a * (0.35 * ribs + 0.65 * stripes)
    if mat.texture == "check":
        sa = torch.tanh(4.0 * torch.sin(2 * math.pi * along / p))
        sc = torch.tanh(4.0 * torch.sin(2 * math.pi * across / p))
        return a * (0.5 * sa + 0.5 * sa * sc)
    raise ConfigError(f"unknown texture {mat.texture!r}; valid: 'knit', 'check', 'plain'")
