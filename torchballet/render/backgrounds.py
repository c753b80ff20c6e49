"""The room behind the dancer: a cluttered wall with straight edges, drawn once per video.

Wall with a soft light gradient and blotches, a window or a door frame, random
rectangles, discs and lines, a floor line with perspective planks; everything is
placed by one ``torch.Generator`` seeded from the video's seed.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from torchballet.errors import ConfigError
from torchballet.render.styles import RenderStyle, get_style

__all__ = ["render_background", "background", "check_size", "rand"]

MIN_SIZE = 16
MAX_SIZE = 4096


def rand(g: torch.Generator, lo: float = 0.0, hi: float = 1.0) -> float:
    """One uniform draw in ``[lo, hi)`` from ``g``."""
    return float(lo + (hi - lo) * torch.rand((), generator=g))


def _rand_rgb(g: torch.Generator, lo: float = 0.0, hi: float = 1.0) -> tuple[float, float, float]:
    c = lo + (hi - lo) * torch.rand(3, generator=g)
    return (float(c[0]), float(c[1]), float(c[2]))


def render_background(
    height: int, width: int, *, seed: int = 0, style: str | RenderStyle = "default"
) -> torch.Tensor:
    """A cluttered room with straight edges of its own, drawn once per video.

    Args:
        height: image height ``H`` in pixels.
        width: image width ``W`` in pixels.
        seed: seeds the ``torch.Generator`` that places everything.
        style: a style name or :class:`RenderStyle`.

    Returns:
        float32 RGB in [0, 1] with shape :math:`(3, H, W)`.

    Example:
        >>> render_background(60, 80).shape
        torch.Size([3, 60, 80])
    """
    check_size(height, width)
    return background(height, width, int(seed), get_style(style))


def background(h: int, w: int, seed: int, st: RenderStyle) -> torch.Tensor:
    """:func:`render_background` without the argument checks, ``(3, H, W)``."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = torch.tensor(st.wall_rgb_low), torch.tensor(st.wall_rgb_high)
    wall = lo + (hi - lo) * torch.rand(3, generator=g)
    # Wall: a soft left-to-right light gradient and smooth blotches.
    xs = torch.linspace(-1, 1, w).view(1, 1, w)
    grad = 1.0 + rand(g, -0.12, 0.12) * xs + 0.04 * torch.linspace(-1, 1, h).view(1, h, 1)
    blotch = torch.randn(1, 1, max(2, h // 24), max(2, w // 24), generator=g)
    blotch = F.interpolate(blotch, size=(h, w), mode="bicubic", align_corners=False)[0]
    img = (wall.view(3, 1, 1) * grad + 0.015 * blotch).clamp(0, 1)
    canvas = np.ascontiguousarray(img.permute(1, 2, 0).numpy().astype(np.float32))

    def pt(x: float, y: float) -> tuple[int, int]:
        return (int(round(x * w)), int(round(y * h)))

    aa = cv2.LINE_AA
    # Window (with glazing bars) or door frame, behind the dancer's side.
    fx = rand(g, 0.05, 0.7)
    fw = rand(g, 0.18, 0.28)
    frame_rgb = _rand_rgb(g, 0.75, 0.95) if st.window else _rand_rgb(g, 0.25, 0.45)
    th = max(2, int(round(0.018 * w)))
    if st.window:
        fy0, fy1 = rand(g, 0.06, 0.15), rand(g, 0.45, 0.6)
        glass = _rand_rgb(g, 0.6, 0.9)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, fy1), glass, -1, aa)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, fy1), frame_rgb, th, aa)
        cv2.line(canvas, pt(fx + fw / 2, fy0), pt(fx + fw / 2, fy1), frame_rgb, max(1, th // 2), aa)
        cv2.line(
            canvas,
            pt(fx, (fy0 + fy1) / 2),
            pt(fx + fw, (fy0 + fy1) / 2),
            frame_rgb,
            max(1, th // 2),
            aa,
        )
    else:
        fy0 = rand(g, 0.08, 0.18)
        door = _rand_rgb(g, 0.3, 0.6)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, 1.0), door, -1, aa)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, 1.05), frame_rgb, th, aa)
        cv2.rectangle(
            canvas,
            pt(fx + 0.2 * fw, fy0 + 0.08),
            pt(fx + 0.8 * fw, 0.5),
            frame_rgb,
            max(1, th // 2),
            aa,
        )
    # Rectangles: posters, shelves, furniture; some with a border.
    for _ in range(st.n_rects):
        x0, y0 = rand(g, -0.05, 0.95), rand(g, 0.0, 0.9)
        rw, rh = rand(g, 0.04, 0.2), rand(g, 0.03, 0.22)
        col = _rand_rgb(g, 0.05, 0.95)
        cv2.rectangle(canvas, pt(x0, y0), pt(x0 + rw, y0 + rh), col, -1, aa)
        if rand(g) < 0.5:
            cv2.rectangle(canvas, pt(x0, y0), pt(x0 + rw, y0 + rh), _rand_rgb(g, 0.0, 1.0), 1, aa)
    for _ in range(st.n_discs):
        col = _rand_rgb(g, 0.1, 0.9)
        cv2.circle(
            canvas,
            pt(rand(g, 0.05, 0.95), rand(g, 0.05, 0.5)),
            int(round(rand(g, 0.02, 0.05) * w)),
            col,
            -1,
            aa,
        )
    # Floor: a line across the room, a floor colour and perspective planks.
    fl = rand(g, 0.74, 0.86)
    floor = _rand_rgb(g, 0.3, 0.6)
    cv2.rectangle(canvas, pt(-0.1, fl), pt(1.1, 1.1), floor, -1, aa)
    cv2.line(canvas, pt(-0.1, fl), pt(1.1, fl), _rand_rgb(g, 0.1, 0.3), max(1, th // 2), aa)
    vx = rand(g, 0.3, 0.7)
    for k in range(-4, 6):
        cv2.line(
            canvas,
            pt(vx + 0.12 * k, fl),
            pt(vx + 0.45 * k, 1.0),
            tuple(0.85 * c for c in floor),
            1,
            aa,
        )
    # Lines: cables, shelf edges, picture wires.
    for _ in range(st.n_lines):
        col = _rand_rgb(g, 0.0, 0.6)
        cv2.line(
            canvas,
            pt(rand(g, -0.1, 1.1), rand(g, 0.0, fl)),
            pt(rand(g, -0.1, 1.1), rand(g, 0.0, fl)),
            col,
            1 + int(rand(g) < 0.4),
            aa,
        )
    return torch.from_numpy(canvas).permute(2, 0, 1).clamp(0, 1).contiguous()


def check_size(height: int, width: int) -> None:
    """Raise :class:`ConfigError` unless both sizes are ints in ``[MIN_SIZE, MAX_SIZE]``."""
    for name, v in (("height", height), ("width", width)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ConfigError(f"{name} must be an int, got {type(v).__name__}")
        if not MIN_SIZE <= int(v) <= MAX_SIZE:
            raise ConfigError(f"{name} must be in [{MIN_SIZE}, {MAX_SIZE}] pixels, got {v}")
