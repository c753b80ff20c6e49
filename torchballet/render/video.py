"""Synthetic dancer video: the upper body of the two-arm model in a cluttered room.

The figure is drawn from the body model itself, so the ground truth of every frame is
exactly :func:`torchballet.body.keypoints_2d` of the angles that made it:

* arms as the projected truncated cylinders of :class:`~torchballet.body.ArmBody`
  (under the scaled orthographic camera a cylinder's silhouette is its projected axis
  offset by ``+-radius * scale``; spherical caps at the joints round the ends), the
  torso as a vertical elliptic cylinder, a shoulder yoke, the neck and the head;
* arms and torso wear the *same* clothing colour and texture (as in the paper, which
  is what makes the task hard), hands and head are skin-coloured discs;
* every pixel is z-buffered by its depth after the camera rotation (``z'`` towards the
  camera), so the nearer arm occludes the farther one and the torso;
* shading across each limb (brighter near the axis, lit from the upper left) and a
  knit / stripe texture in limb-surface coordinates, so the texture moves with the limb;
* a background drawn once per video from the seed: wall, floor line with planks,
  a window or door frame, random rectangles and lines, all with straight edges;
* slow lighting variation over time, Gaussian pixel noise, optional motion blur
  (average of sub-frame renders) and, for ``style="alt"``, a Gaussian lens blur.

Rasterisation is torch over the pixels of each shape's bounding box at 2x2
super-sampling (anti-aliasing by averaging); the loops are over frames and the dozen
shapes only. Pixel centres sit at integer coordinates (OpenCV's convention), the same
frame as :func:`~torchballet.body.keypoints_2d`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError, ShapeError

__all__ = ["Material", "RenderStyle", "STYLES", "get_style", "render_video", "render_background"]

_SS = 2  # super-sampling factor per axis
_MIN_SIZE = 16
_MAX_SIZE = 4096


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
    if isinstance(style, RenderStyle):
        return style
    if style not in STYLES:
        raise ConfigError(f"unknown render style {style!r}; valid styles: {sorted(STYLES)}")
    return STYLES[style]


@dataclass(frozen=True)
class _Capsule:
    """A tapered capsule (or a disc when both ends coincide) in camera pixel space.

    ``p0``/``p1`` are ``(u, v, z)`` pixels (``z`` towards the camera); ``r0``/``r1`` the
    radii in pixels; ``caps`` adds spherical caps at both ends; ``depth_ratio`` scales
    the surface bulge towards the camera (elliptic cross-sections); ``m_per_px`` turns
    pixels into surface metres for the texture; ``hair_above`` colours the part of a
    disc above that fraction of its radius with the hair material.
    """

    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    r0: float
    r1: float
    material: Material
    caps: bool = True
    depth_ratio: float = 1.0
    m_per_px: float = 0.01
    hair: Material | None = None
    hair_above: float = 0.3


def _camera_points(points: torch.Tensor, camera: Camera) -> torch.Tensor:
    """Body-frame metres ``(..., 3)`` -> ``(u, v, z)`` pixels ``(..., 3)``."""
    q = points @ camera.rotation(points.dtype).T
    u = camera.center[0] + camera.scale * q[..., 0]
    v = camera.center[1] - camera.scale * q[..., 1]
    return torch.stack([u, v, camera.scale * q[..., 2]], dim=-1)


def _torso_shapes(body: ArmBody, camera: Camera, style: RenderStyle) -> list[_Capsule]:
    """The shapes that do not move: torso, legs, shoulder yoke, neck and head."""
    s = camera.scale
    mpp = 1.0 / s
    cloth, skin = style.clothing, style.skin
    shapes: list[_Capsule] = []

    def cam(p: torch.Tensor) -> tuple[float, float, float]:
        u, v, z = _camera_points(p, camera).tolist()
        return (u, v, z)

    # Torso: a vertical elliptic cylinder; its projected half-width and depth bulge
    # follow the yaw.
    tw, td = body.torso_half_width, 0.62 * body.torso_half_width
    c, sn = math.cos(camera.yaw), math.sin(camera.yaw)
    half_w = math.hypot(tw * c, td * sn)
    half_d = math.hypot(tw * sn, td * c)
    top = torch.tensor([0.0, -0.01, 0.0])
    hips = torch.tensor([0.0, -body.torso_height, 0.0])
    feet = torch.tensor([0.0, -body.torso_height - 0.8, 0.0])
    shapes.append(
        _Capsule(cam(top), cam(hips), s * half_w, s * half_w, cloth, caps=False,
                 depth_ratio=half_d / half_w, m_per_px=mpp)
    )
    shapes.append(
        _Capsule(cam(hips), cam(feet), s * half_w * 0.95, s * half_w * 0.8, style.legs,
                 caps=False, depth_ratio=half_d / half_w, m_per_px=mpp)
    )
    # Shoulder yoke: rounds the shoulders and hides the torso's flat top.
    yoke_r = 1.1 * body.upper_arm_radius
    shoulders = body.shoulders()
    shapes.append(
        _Capsule(cam(shoulders[0]), cam(shoulders[1]), s * yoke_r, s * yoke_r, cloth,
                 m_per_px=mpp)
    )
    # Neck and head (skin; hair on top of the head).
    neck_top = torch.tensor([0.0, 0.07, 0.0])
    shapes.append(
        _Capsule(cam(torch.zeros(3)), cam(neck_top), s * 0.045, s * 0.042, skin, m_per_px=mpp)
    )
    head = torch.tensor([0.0, 0.07 + 0.85 * body.head_radius, 0.0])
    hc = cam(head)
    shapes.append(
        _Capsule(hc, hc, s * body.head_radius, s * body.head_radius, skin, m_per_px=mpp,
                 hair=style.hair, hair_above=0.25)
    )
    return shapes


def _arm_shapes(
    fk: torch.Tensor, body: ArmBody, camera: Camera, style: RenderStyle
) -> list[_Capsule]:
    """Upper arms, forearms and hands from the forward kinematics ``fk (2, 3, 3)``."""
    s = camera.scale
    mpp = 1.0 / s
    cloth, skin = style.clothing, style.skin
    th = style.thickness_scale
    shapes: list[_Capsule] = []

    def cam(p: torch.Tensor) -> tuple[float, float, float]:
        u, v, z = _camera_points(p, camera).tolist()
        return (u, v, z)

    for arm in range(2):
        sh, el, wr = fk[arm, 0], fk[arm, 1], fk[arm, 2]
        shapes.append(
            _Capsule(cam(sh), cam(el), s * th * body.upper_arm_radius,
                     s * th * body.upper_arm_radius_end, cloth, m_per_px=mpp)
        )
        shapes.append(
            _Capsule(cam(el), cam(wr), s * th * body.forearm_radius,
                     s * th * body.forearm_radius_end, cloth, m_per_px=mpp)
        )
        # Hand: a skin disc just beyond the wrist along the forearm.
        d = wr - el
        d = d / d.norm().clamp_min(1e-9)
        hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end)
        hand = cam(wr + d * 0.55 * body.hand_length)
        shapes.append(_Capsule(hand, hand, s * hand_r, s * hand_r, skin, m_per_px=mpp))
    return shapes


def _texture(mat: Material, along: torch.Tensor, across: torch.Tensor) -> torch.Tensor:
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


# Light direction in camera coordinates (x right, y up, z towards the camera).
_LIGHT = (-0.45, 0.5, 0.74)


def _rasterise(shape: _Capsule, rgb: torch.Tensor, zbuf: torch.Tensor, ambient: float) -> None:
    """Draw one capsule into the super-sampled ``rgb (3, Hs, Ws)`` and ``zbuf (Hs, Ws)``."""
    hs, ws = zbuf.shape
    (u0, v0, z0), (u1, v1, z1) = shape.p0, shape.p1
    rmax = max(shape.r0, shape.r1) + 1.0
    # Sub-pixel index j has image coordinate (j + 0.5) / SS - 0.5.
    j0 = max(0, int(math.floor((min(u0, u1) - rmax + 0.5) * _SS - 0.5)))
    j1 = min(ws, int(math.ceil((max(u0, u1) + rmax + 0.5) * _SS - 0.5)) + 1)
    i0 = max(0, int(math.floor((min(v0, v1) - rmax + 0.5) * _SS - 0.5)))
    i1 = min(hs, int(math.ceil((max(v0, v1) + rmax + 0.5) * _SS - 0.5)) + 1)
    if j0 >= j1 or i0 >= i1:
        return
    x = (torch.arange(j0, j1, dtype=torch.float32) + 0.5) / _SS - 0.5
    y = (torch.arange(i0, i1, dtype=torch.float32) + 0.5) / _SS - 0.5
    px, py = x.view(1, -1), y.view(-1, 1)
    ax, ay = u1 - u0, v1 - v0
    len2 = ax * ax + ay * ay
    length = math.sqrt(len2)
    if length > 1e-6:
        t = ((px - u0) * ax + (py - v0) * ay) / len2
        nx, ny = -ay / length, ax / length  # unit normal in the image
    else:
        t = torch.zeros_like(px + py)
        nx, ny = 1.0, 0.0
    tc = t.clamp(0.0, 1.0)
    cx, cy = u0 + tc * ax, v0 + tc * ay
    dx, dy = px - cx, py - cy
    dist = torch.sqrt(dx * dx + dy * dy)
    r = shape.r0 + (shape.r1 - shape.r0) * tc
    inside = dist <= r
    if not shape.caps:
        inside = inside & (t >= 0.0) & (t <= 1.0)
    if length > 1e-6:
        # Signed offset across the axis (caps: signed distance to the end point).
        perp = dx * nx + dy * ny
        across_px = torch.where((t >= 0) & (t <= 1), perp, dist * torch.sign(perp))
    else:
        across_px = dx
    w = (across_px / r).clamp(-1.0, 1.0)
    bulge = torch.sqrt(1.0 - (dist / r).clamp(max=1.0) ** 2)
    depth = z0 + tc * (z1 - z0) + shape.depth_ratio * r * bulge
    visible = inside & (depth > zbuf[i0:i1, j0:j1])
    if not bool(visible.any()):
        return
    # Lambert shading with the surface normal of the tube (or sphere for discs).
    lx, ly, lz = _LIGHT
    norm_l = math.sqrt(lx * lx + ly * ly + lz * lz)
    if length > 1e-6:
        # Image-plane normal (nx, ny) in camera coords is (nx, -ny, 0).
        ndotl = (w * (nx * lx - ny * ly) + bulge * lz) / norm_l
    else:
        sx, sy = (dx / r).clamp(-1, 1), (dy / r).clamp(-1, 1)
        ndotl = (sx * lx - sy * ly + bulge * lz) / norm_l
    shade = ambient + (1.0 - ambient) * ndotl.clamp(min=0.0)
    along = t * length * shape.m_per_px
    across = r * torch.asin(w) * shape.m_per_px
    colour = torch.tensor(shape.material.rgb).view(3, 1, 1).expand(3, *t.shape)
    if shape.hair is not None:
        hair = (py - v0) < -shape.hair_above * r
        colour = torch.where(hair, torch.tensor(shape.hair.rgb).view(3, 1, 1), colour)
    tex = _texture(shape.material, along, across)
    out = colour * (shade * (1.0 + tex)).unsqueeze(0)
    region = rgb[:, i0:i1, j0:j1]
    rgb[:, i0:i1, j0:j1] = torch.where(visible.unsqueeze(0), out, region)
    zbuf[i0:i1, j0:j1] = torch.where(visible, depth, zbuf[i0:i1, j0:j1])


def _rand(g: torch.Generator, lo: float = 0.0, hi: float = 1.0) -> float:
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
    _check_size(height, width)
    with _one_thread():
        return _background(height, width, int(seed), get_style(style))


def _background(h: int, w: int, seed: int, st: RenderStyle) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    lo, hi = torch.tensor(st.wall_rgb_low), torch.tensor(st.wall_rgb_high)
    wall = lo + (hi - lo) * torch.rand(3, generator=g)
    # Wall: a soft left-to-right light gradient and smooth blotches.
    xs = torch.linspace(-1, 1, w).view(1, 1, w)
    grad = 1.0 + _rand(g, -0.12, 0.12) * xs + 0.04 * torch.linspace(-1, 1, h).view(1, h, 1)
    blotch = torch.randn(1, 1, max(2, h // 24), max(2, w // 24), generator=g)
    blotch = F.interpolate(blotch, size=(h, w), mode="bicubic", align_corners=False)[0]
    img = (wall.view(3, 1, 1) * grad + 0.015 * blotch).clamp(0, 1)
    canvas = np.ascontiguousarray(img.permute(1, 2, 0).numpy().astype(np.float32))

    def pt(x: float, y: float) -> tuple[int, int]:
        return (int(round(x * w)), int(round(y * h)))

    aa = cv2.LINE_AA
    # Window (with glazing bars) or door frame, behind the dancer's side.
    fx = _rand(g, 0.05, 0.7)
    fw = _rand(g, 0.18, 0.28)
    frame_rgb = _rand_rgb(g, 0.75, 0.95) if st.window else _rand_rgb(g, 0.25, 0.45)
    th = max(2, int(round(0.018 * w)))
    if st.window:
        fy0, fy1 = _rand(g, 0.06, 0.15), _rand(g, 0.45, 0.6)
        glass = _rand_rgb(g, 0.6, 0.9)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, fy1), glass, -1, aa)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, fy1), frame_rgb, th, aa)
        cv2.line(canvas, pt(fx + fw / 2, fy0), pt(fx + fw / 2, fy1), frame_rgb, max(1, th // 2), aa)
        cv2.line(canvas, pt(fx, (fy0 + fy1) / 2), pt(fx + fw, (fy0 + fy1) / 2), frame_rgb,
                 max(1, th // 2), aa)
    else:
        fy0 = _rand(g, 0.08, 0.18)
        door = _rand_rgb(g, 0.3, 0.6)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, 1.0), door, -1, aa)
        cv2.rectangle(canvas, pt(fx, fy0), pt(fx + fw, 1.05), frame_rgb, th, aa)
        cv2.rectangle(canvas, pt(fx + 0.2 * fw, fy0 + 0.08), pt(fx + 0.8 * fw, 0.5),
                      frame_rgb, max(1, th // 2), aa)
    # Rectangles: posters, shelves, furniture; some with a border.
    for _ in range(st.n_rects):
        x0, y0 = _rand(g, -0.05, 0.95), _rand(g, 0.0, 0.9)
        rw, rh = _rand(g, 0.04, 0.2), _rand(g, 0.03, 0.22)
        col = _rand_rgb(g, 0.05, 0.95)
        cv2.rectangle(canvas, pt(x0, y0), pt(x0 + rw, y0 + rh), col, -1, aa)
        if _rand(g) < 0.5:
            cv2.rectangle(canvas, pt(x0, y0), pt(x0 + rw, y0 + rh), _rand_rgb(g, 0.0, 1.0), 1, aa)
    for _ in range(st.n_discs):
        col = _rand_rgb(g, 0.1, 0.9)
        cv2.circle(canvas, pt(_rand(g, 0.05, 0.95), _rand(g, 0.05, 0.5)),
                   int(round(_rand(g, 0.02, 0.05) * w)), col, -1, aa)
    # Floor: a line across the room, a floor colour and perspective planks.
    fl = _rand(g, 0.74, 0.86)
    floor = _rand_rgb(g, 0.3, 0.6)
    cv2.rectangle(canvas, pt(-0.1, fl), pt(1.1, 1.1), floor, -1, aa)
    cv2.line(canvas, pt(-0.1, fl), pt(1.1, fl), _rand_rgb(g, 0.1, 0.3), max(1, th // 2), aa)
    vx = _rand(g, 0.3, 0.7)
    for k in range(-4, 6):
        cv2.line(canvas, pt(vx + 0.12 * k, fl), pt(vx + 0.45 * k, 1.0),
                 tuple(0.85 * c for c in floor), 1, aa)
    # Lines: cables, shelf edges, picture wires.
    for _ in range(st.n_lines):
        col = _rand_rgb(g, 0.0, 0.6)
        cv2.line(canvas, pt(_rand(g, -0.1, 1.1), _rand(g, 0.0, fl)),
                 pt(_rand(g, -0.1, 1.1), _rand(g, 0.0, fl)), col,
                 1 + int(_rand(g) < 0.4), aa)
    return torch.from_numpy(canvas).permute(2, 0, 1).clamp(0, 1).contiguous()


@contextmanager
def _one_thread() -> Iterator[None]:
    """Run torch single-threaded inside, restoring the caller's setting after.

    The renderer works on many small per-shape tensors; intra-op threads only add
    overhead there (measured 30x slower with 2 threads on a loaded 2-core machine).
    """
    before = torch.get_num_threads()
    if before != 1:
        torch.set_num_threads(1)
    try:
        yield
    finally:
        if before != 1:
            torch.set_num_threads(before)


def _check_size(height: int, width: int) -> None:
    for name, v in (("height", height), ("width", width)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ConfigError(f"{name} must be an int, got {type(v).__name__}")
        if not _MIN_SIZE <= int(v) <= _MAX_SIZE:
            raise ConfigError(f"{name} must be in [{_MIN_SIZE}, {_MAX_SIZE}] pixels, got {v}")


def _gaussian_blur(img: torch.Tensor, sigma: float) -> torch.Tensor:
    """Separable Gaussian blur of ``img (C, H, W)`` with reflect padding."""
    rad = max(1, int(math.ceil(3 * sigma)))
    x = torch.arange(-rad, rad + 1, dtype=img.dtype)
    k = torch.exp(-0.5 * (x / sigma) ** 2)
    k = k / k.sum()
    c = img.shape[0]
    out = F.pad(img.unsqueeze(0), (rad, rad, rad, rad), mode="reflect")
    out = F.conv2d(out, k.view(1, 1, 1, -1).expand(c, 1, 1, -1), groups=c)
    out = F.conv2d(out, k.view(1, 1, -1, 1).expand(c, 1, -1, 1), groups=c)
    return out[0]


def render_video(
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    height: int = 240,
    width: int = 320,
    seed: int = 0,
    style: str | RenderStyle = "default",
    motion_blur: bool = False,
    noise_std: float = 0.02,
    thickness_scale: float | None = None,
    blur_subframes: int = 4,
    shutter: float = 0.5,
) -> torch.Tensor:
    """Render a synthetic video of the dancer's upper body.

    Args:
        angles: joint angles in radians with shape :math:`(T, A=2, J=4)`.
        body: the body model (limb lengths and radii).
        camera: the scaled orthographic camera (``yaw=0`` frontal, ``pi/4`` the paper's
            45-degree view); see :meth:`Camera.fit_to_image`.
        height: image height ``H`` in pixels.
        width: image width ``W`` in pixels.
        seed: seeds the ``torch.Generator`` for the background, lighting and noise;
            same seed, same video.
        style: ``"default"``, ``"alt"`` (another look for robustness tests) or a
            :class:`RenderStyle`.
        motion_blur: average ``blur_subframes`` renders at angles interpolated over
            an exposure of ``shutter`` frame intervals centred on each frame (the
            truth sits at the centre of the blur).
        noise_std: standard deviation of the Gaussian pixel noise.
        thickness_scale: factor on the arm radii; ``None`` takes the style's
            (1.0 for ``"default"``, 1.2 for ``"alt"``).
        blur_subframes: number of sub-frame renders when ``motion_blur`` is on.
        shutter: exposure time as a fraction of the frame interval, in ``(0, 1]``
            (0.5 is a film camera's 180-degree shutter).

    Returns:
        float32 RGB frames in [0, 1] with shape :math:`(T, 3, H, W)`. The ground-truth
        keypoints are ``keypoints_2d(angles, body, camera)``.

    Raises:
        ShapeError: when ``angles`` is not ``(T, 2, 4)`` or ``T == 0``.
        ValueRangeError: when ``angles`` has NaN or infinite values (names the frame).
        ConfigError: for bad sizes, options or style names.

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 48, 64)
        >>> render_video(torch.zeros(2, 2, 4), body, cam, height=48, width=64).shape
        torch.Size([2, 3, 48, 64])
    """
    angles = as_float_tensor(angles, "angles")
    check_shape(angles, ("T", 2, 4), "angles")
    if angles.shape[0] == 0:
        raise ShapeError("angles must have at least one frame, got shape (0, 2, 4)")
    check_finite(angles, "angles", frame_dim=0)
    if not isinstance(body, ArmBody):
        raise ConfigError(f"body must be an ArmBody, got {type(body).__name__}")
    if not isinstance(camera, Camera):
        raise ConfigError(f"camera must be a Camera, got {type(camera).__name__}")
    _check_size(height, width)
    if not (math.isfinite(noise_std) and noise_std >= 0):
        raise ConfigError(f"noise_std must be a finite number >= 0, got {noise_std}")
    if not (isinstance(blur_subframes, int) and blur_subframes >= 1):
        raise ConfigError(f"blur_subframes must be an int >= 1, got {blur_subframes}")
    if not (isinstance(shutter, (int, float)) and 0.0 < shutter <= 1.0):
        raise ConfigError(f"shutter must be in (0, 1], got {shutter!r}")
    st = get_style(style)
    if thickness_scale is not None:
        if not (math.isfinite(thickness_scale) and thickness_scale > 0):
            raise ConfigError(f"thickness_scale must be a positive number, got {thickness_scale}")
        st = replace(st, thickness_scale=float(thickness_scale))

    with _one_thread(), torch.no_grad():
        return _render(angles.detach().to(torch.float32).cpu(), body, camera, height, width,
                       int(seed), st, motion_blur, float(noise_std), blur_subframes,
                       float(shutter))


def _render(
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    height: int,
    width: int,
    seed: int,
    st: RenderStyle,
    motion_blur: bool,
    noise_std: float,
    blur_subframes: int,
    shutter: float,
) -> torch.Tensor:
    n_frames = angles.shape[0]
    g = torch.Generator().manual_seed(int(seed))
    bg = _background(height, width, seed, st)
    bg_ss = bg.repeat_interleave(_SS, dim=1).repeat_interleave(_SS, dim=2)
    # Slow lighting variation: a global gain and a slight colour drift.
    period = _rand(g, 80.0, 200.0)
    phase = _rand(g, 0.0, 2 * math.pi)
    tint_phase = torch.rand(3, generator=g) * 2 * math.pi
    n_sub = blur_subframes if motion_blur else 1
    offsets = ((torch.arange(n_sub, dtype=torch.float32) + 0.5) / n_sub - 0.5) * shutter
    frames = torch.empty(n_frames, 3, height, width)
    # Torso, legs, shoulder yoke, neck and head do not move: draw them once.
    static_rgb = bg_ss.clone()
    static_z = torch.full((height * _SS, width * _SS), -math.inf)
    for shape in _torso_shapes(body, camera, st):
        _rasterise(shape, static_rgb, static_z, st.shade_ambient)
    for t in range(n_frames):
        acc = torch.zeros(3, height * _SS, width * _SS)
        for off in offsets.tolist():
            fk = forward_kinematics(_interp(angles, t + off), body)
            rgb, zbuf = static_rgb.clone(), static_z.clone()
            for shape in _arm_shapes(fk, body, camera, st):
                _rasterise(shape, rgb, zbuf, st.shade_ambient)
            acc += rgb
        img = F.avg_pool2d((acc / n_sub).unsqueeze(0), _SS)[0]
        ang = 2 * math.pi * t / period
        gain = 1.0 + st.lighting_amplitude * math.sin(ang + phase)
        tint = 1.0 + 0.02 * torch.sin(ang * 0.7 + tint_phase).view(3, 1, 1)
        img = img * gain * tint
        if st.blur_sigma > 0:
            img = _gaussian_blur(img, st.blur_sigma)
        if noise_std > 0:
            img = img + noise_std * torch.randn(3, height, width, generator=g)
        frames[t] = img.clamp(0.0, 1.0)
    return frames


def _interp(angles: torch.Tensor, time: float) -> torch.Tensor:
    """Angles ``(2, 4)`` at fractional frame ``time`` by linear interpolation (clamped)."""
    n = angles.shape[0]
    time = min(max(time, 0.0), n - 1.0)
    i0 = int(math.floor(time))
    i1 = min(i0 + 1, n - 1)
    w = time - i0
    return angles[i0] * (1 - w) + angles[i1] * w
