"""A second, independent renderer: the dancer sketched from 2-D keypoints with OpenCV.

Written apart from :mod:`torchballet.render.video` so that an evaluation can report
on pictures the likelihood was never tuned to. Everything is drawn in the image
plane from the projected keypoints (:func:`~torchballet.body.keypoints_2d`): tapered
limbs as polygons with their own widths, a patterned sweater (stripes across the
sleeve, dots or zigzags), a torso, head and hands, over a cluttered room made of
random OpenCV shapes and text; then a slow lighting drift (gain, colour tint and a
moving side light), Gaussian blur, pixel noise and JPEG compression. The camera's
depth only orders the limbs (far arm first).

Randomness: one ``numpy.random.Generator`` seeded by ``seed`` (never a global RNG);
same seed, same video.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from torchballet._checks import check_angle_frames, lookup
from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError
from torchballet.render.backgrounds import check_size

__all__ = ["SketchStyle", "SKETCH_STYLES", "get_sketch_style", "render_sketch"]

RGB = tuple[float, float, float]
_PATTERNS = ("stripes", "dots", "zigzag", "plain")
_HANDS = ("mitten", "fist", "none")


@dataclass(frozen=True)
class SketchStyle:
    """The look of a sketched video. Sizes are fractions of the arm length in pixels.

    Attributes:
        sleeve_rgb: main colour of the sweater (sleeves and torso), RGB in [0, 1].
        pattern_rgb: colour of the sweater's pattern.
        pattern: ``"stripes"`` (bands across the sleeve), ``"dots"``, ``"zigzag"``
            or ``"plain"``.
        pattern_period: period of the pattern along the limb.
        cuff_rgb: colour of the cuff band at the wrist (``None``: no cuff).
        skin_rgb: hands, neck and face.
        hair_rgb: hair.
        trousers_rgb: below the waist.
        upper_arm_width: full width of the upper arm at the shoulder.
        elbow_width: full width at the elbow.
        wrist_width: full width at the wrist.
        torso_depth: front-to-back depth of the torso as a share of its width
            (what a turned camera sees of its side).
        outline_rgb: colour of a thin outline around the figure (``None``: none).
        hands: ``"mitten"`` (an ellipse along the forearm), ``"fist"`` (a disc) or
            ``"none"``.
        wall_low: darker end of the background's vertical gradient.
        wall_high: lighter end of the background's vertical gradient.
        n_clutter: number of random background objects (boxes, discs, lines, text).
        lighting_drift: relative amplitude of the slow gain drift.
        lighting_period: frames per drift period.
        tint_drift: amplitude of the slow colour-temperature drift.
        side_light: strength of a moving left-right light gradient.
        blur_sigma: Gaussian blur in pixels (0 = none).
        noise_std: Gaussian pixel noise (image in [0, 1]).
        jpeg_quality: JPEG quality of a compression round trip (``None``: none).
    """

    sleeve_rgb: RGB = (0.62, 0.30, 0.10)
    pattern_rgb: RGB = (0.92, 0.82, 0.55)
    pattern: str = "stripes"
    pattern_period: float = 0.09
    cuff_rgb: RGB | None = (0.15, 0.15, 0.18)
    skin_rgb: RGB = (0.78, 0.58, 0.45)
    hair_rgb: RGB = (0.55, 0.38, 0.18)
    trousers_rgb: RGB = (0.30, 0.33, 0.25)
    upper_arm_width: float = 0.23
    elbow_width: float = 0.19
    wrist_width: float = 0.13
    torso_depth: float = 0.55
    outline_rgb: RGB | None = (0.08, 0.06, 0.05)
    hands: str = "mitten"
    wall_low: RGB = (0.22, 0.28, 0.36)
    wall_high: RGB = (0.62, 0.66, 0.70)
    n_clutter: int = 18
    lighting_drift: float = 0.15
    lighting_period: float = 90.0
    tint_drift: float = 0.05
    side_light: float = 0.15
    blur_sigma: float = 1.0
    noise_std: float = 0.03
    jpeg_quality: int | None = 70

    def __post_init__(self) -> None:
        if self.pattern not in _PATTERNS:
            raise ConfigError(
                f"SketchStyle.pattern must be one of {_PATTERNS}, got {self.pattern!r}"
            )
        if self.hands not in _HANDS:
            raise ConfigError(f"SketchStyle.hands must be one of {_HANDS}, got {self.hands!r}")
        for name in ("upper_arm_width", "elbow_width", "wrist_width", "pattern_period"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"SketchStyle.{name} must be > 0, got {getattr(self, name)}")
        for name in ("lighting_drift", "tint_drift", "side_light", "blur_sigma", "noise_std"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"SketchStyle.{name} must be >= 0, got {getattr(self, name)}")
        if self.n_clutter < 0 or not self.lighting_period > 0:
            raise ConfigError("SketchStyle.n_clutter must be >= 0 and lighting_period > 0")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(
                f"SketchStyle.jpeg_quality must be in [1, 100], got {self.jpeg_quality}"
            )


#: Named sketch styles: ``"sketch"`` (rust sweater with cream bands, thick arms, blue
#: room, mittens) and ``"sketch_dusk"`` (teal dotted sweater, thin arms, warm dim
#: room, strong drift and noise, fists).
SKETCH_STYLES: dict[str, SketchStyle] = {
    "sketch": SketchStyle(),
    "sketch_dusk": SketchStyle(
        sleeve_rgb=(0.10, 0.42, 0.40),
        pattern_rgb=(0.85, 0.85, 0.80),
        pattern="dots",
        pattern_period=0.07,
        cuff_rgb=None,
        skin_rgb=(0.45, 0.30, 0.22),
        hair_rgb=(0.05, 0.05, 0.05),
        trousers_rgb=(0.12, 0.10, 0.20),
        upper_arm_width=0.15,
        elbow_width=0.12,
        wrist_width=0.09,
        outline_rgb=None,
        hands="fist",
        wall_low=(0.30, 0.20, 0.12),
        wall_high=(0.70, 0.55, 0.38),
        n_clutter=26,
        lighting_drift=0.25,
        lighting_period=60.0,
        tint_drift=0.08,
        side_light=0.25,
        blur_sigma=1.4,
        noise_std=0.05,
        jpeg_quality=55,
    ),
}


def get_sketch_style(style: str | SketchStyle) -> SketchStyle:
    """Resolve a name of :data:`SKETCH_STYLES` (a :class:`SketchStyle` passes through).

    Raises:
        ConfigError: for an unknown name (the message lists the valid ones).
    """
    return lookup(SKETCH_STYLES, style, "sketch style", "sketch styles", SketchStyle)


def _rgb(c: RGB | np.ndarray) -> np.ndarray:
    return np.asarray(c, dtype=np.float32)


def _background(h: int, w: int, st: SketchStyle, rng: np.random.Generator) -> np.ndarray:
    """A cluttered room, float32 ``(H, W, 3)`` RGB in [0, 1] (drawn in uint8)."""
    t = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    grad = (_rgb(st.wall_high) * (1 - t) + _rgb(st.wall_low) * t) * 255.0
    img = np.ascontiguousarray(np.broadcast_to(grad, (h, w, 3)).astype(np.uint8))
    floor = int(h * rng.uniform(0.78, 0.9))
    img[floor:] = (_rgb(st.wall_low) * 0.7 * 255).astype(np.uint8)
    cv2.line(img, (0, floor), (w - 1, floor), (25, 25, 25), 2, cv2.LINE_AA)
    scale = max(h, w)
    for _ in range(st.n_clutter):
        kind = rng.integers(0, 5)
        c = rng.uniform(0.05, 0.95, 3)
        col = tuple(int(255 * x) for x in c)
        dark = tuple(int(127 * x) for x in c)
        inv = tuple(int(255 * (1 - x)) for x in c)
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        size = int(rng.uniform(0.04, 0.18) * scale)
        if kind == 0:  # a box with a darker frame
            x2, y2 = x + size, y + int(size * rng.uniform(0.5, 1.5))
            cv2.rectangle(img, (x, y), (x2, y2), col, -1)
            cv2.rectangle(img, (x, y), (x2, y2), dark, 2)
        elif kind == 1:  # a disc (lamp, clock)
            cv2.circle(img, (x, y), size // 2, col, -1, cv2.LINE_AA)
            cv2.circle(img, (x, y), size // 4, inv, 1, cv2.LINE_AA)
        elif kind == 2:  # a cable or shelf edge
            ang = rng.uniform(0, math.pi)
            dx, dy = int(2 * size * math.cos(ang)), int(2 * size * math.sin(ang))
            cv2.line(img, (x - dx, y - dy), (x + dx, y + dy), col, int(rng.integers(1, 4)))
        elif kind == 3:  # a poster with text
            text = "".join(chr(int(k)) for k in rng.integers(65, 91, 4))
            cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, size / 60.0, col, 2,
                        cv2.LINE_AA)
        else:  # a plant: a fan of lines
            for k in range(5):
                ang = -math.pi / 2 + (k - 2) * 0.35
                tip = (int(x + size * math.cos(ang)), int(y + size * math.sin(ang)))
                cv2.line(img, (x, y), tip, col, 2, cv2.LINE_AA)
    return img.astype(np.float32) / 255.0


class _Canvas:
    """One frame: paint shapes with a soft (anti-aliased) mask and a colour field."""

    def __init__(self, img: np.ndarray, outline: RGB | None, grid: np.ndarray) -> None:
        self.img = img
        self.h, self.w = img.shape[:2]
        self.outline = None if outline is None else _rgb(outline)
        self.yy, self.xx = grid

    def paint(self, mask: np.ndarray, colour: np.ndarray | RGB) -> None:
        """Alpha-blend ``colour`` ((3,) or (H, W, 3)) where ``mask`` (uint8) is set."""
        if self.outline is not None:
            ring = cv2.dilate(mask, np.ones((3, 3), np.uint8)).astype(np.float32) / 255.0
            self.img += ring[..., None] * (self.outline - self.img)
        a = mask.astype(np.float32)[..., None] / 255.0
        self.img += a * (np.asarray(colour, np.float32) - self.img)

    def mask(self) -> np.ndarray:
        return np.zeros((self.h, self.w), np.uint8)


def _limb_mask(canvas: _Canvas, p0: np.ndarray, p1: np.ndarray, r0: float, r1: float) -> np.ndarray:
    """A tapered capsule from ``p0`` (radius ``r0``) to ``p1`` (radius ``r1``)."""
    m = canvas.mask()
    d = p1 - p0
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-6)
    quad = np.array([p0 + n * r0, p1 + n * r1, p1 - n * r1, p0 - n * r0])
    cv2.fillConvexPoly(m, np.round(quad * 16).astype(np.int32), 255, cv2.LINE_AA, 4)
    for p, r in ((p0, r0), (p1, r1)):
        cv2.circle(m, tuple(int(v) for v in np.round(p * 16)), int(round(r * 16)), 255, -1,
                   cv2.LINE_AA, 4)
    return m


def _sleeve_colour(
    canvas: _Canvas, p0: np.ndarray, p1: np.ndarray, radius: float, st: SketchStyle,
    arm_px: float, offset: float,
) -> np.ndarray:
    """Pattern and cylinder shading in limb coordinates, ``(H, W, 3)``."""
    d = p1 - p0
    length = max(float(np.hypot(*d)), 1e-6)
    u = d / length
    dx, dy = canvas.xx - p0[0], canvas.yy - p0[1]
    along = dx * u[0] + dy * u[1] + offset
    across = (-dx * u[1] + dy * u[0]) / max(radius, 1e-6)
    period = st.pattern_period * arm_px
    if st.pattern == "stripes":
        on = np.sin(2 * np.pi * along / period) > 0.3
    elif st.pattern == "dots":
        on = (np.mod(along, period) - period / 2) ** 2 + (
            (np.mod(across * radius + 2 * period, period) - period / 2) ** 2
        ) < (0.28 * period) ** 2
    elif st.pattern == "zigzag":
        zig = 0.6 * period * np.abs(np.mod(across, 1.0) - 0.5)
        on = np.sin(2 * np.pi * (along + zig) / period) > 0
    else:
        on = np.zeros_like(along, dtype=bool)
    base = np.where(on[..., None], _rgb(st.pattern_rgb), _rgb(st.sleeve_rgb))
    shade = 1.0 - 0.35 * np.clip(np.abs(across), 0.0, 1.0) ** 2 + 0.1 * np.clip(-across, 0, 1)
    return base * shade[..., None]


def _draw_arm(
    canvas: _Canvas, kp: np.ndarray, st: SketchStyle, arm_px: float, hand_px: float
) -> None:
    """Upper arm, forearm, cuff and hand of one arm; ``kp`` (3, 2) shoulder, elbow, wrist."""
    s, e, w = kp
    r_s, r_e, r_w = (0.5 * f * arm_px for f in (st.upper_arm_width, st.elbow_width, st.wrist_width))
    upper = _limb_mask(canvas, s, e, r_s, r_e)
    canvas.paint(upper, _sleeve_colour(canvas, s, e, r_s, st, arm_px, 0.0))
    fore = _limb_mask(canvas, e, w, r_e, r_w)
    offset = float(np.hypot(*(e - s)))
    canvas.paint(fore, _sleeve_colour(canvas, e, w, r_e, st, arm_px, offset))
    fdir = w - e
    flen = float(np.hypot(*fdir))
    u = fdir / flen if flen > 1.0 else np.array([0.0, 1.0])
    if st.cuff_rgb is not None:
        cuff = _limb_mask(canvas, w - u * 0.05 * arm_px, w, r_w * 1.05, r_w * 1.05)
        canvas.paint(cuff, st.cuff_rgb)
    if st.hands == "none":
        return
    hand = canvas.mask()
    if st.hands == "mitten":
        c = w + u * 0.5 * hand_px
        ang = math.degrees(math.atan2(u[1], u[0]))
        axes = (int(round(0.55 * hand_px * 16)), int(round(0.24 * hand_px * 16)))
        cv2.ellipse(hand, tuple(int(v) for v in np.round(c * 16)), axes, ang, 0, 360, 255, -1,
                    cv2.LINE_AA, 4)
    else:
        c = w + u * 0.3 * hand_px
        cv2.circle(hand, tuple(int(v) for v in np.round(c * 16)), int(round(0.35 * hand_px * 16)),
                   255, -1, cv2.LINE_AA, 4)
    canvas.paint(hand, st.skin_rgb)


def _draw_body(
    canvas: _Canvas, shoulders: np.ndarray, st: SketchStyle, body: ArmBody, camera: Camera,
    arm_px: float,
) -> None:
    """Trousers, torso, neck, head and hair from the two projected shoulders."""
    sc = camera.scale
    neck = shoulders.mean(0)
    half = 0.5 * float(abs(shoulders[1, 0] - shoulders[0, 0]))
    side = abs(math.sin(camera.yaw)) * st.torso_depth * body.torso_half_width * sc
    half_w = half + 0.3 * side
    down = body.torso_height * sc
    hip = neck + np.array([0.0, down])
    waist_half = 0.85 * half_w
    trousers = canvas.mask()
    legs = np.array([hip + [-waist_half, 0], hip + [waist_half, 0],
                     hip + [waist_half * 1.1, 0.6 * down], hip + [-waist_half * 1.1, 0.6 * down]])
    cv2.fillConvexPoly(trousers, np.round(legs * 16).astype(np.int32), 255, cv2.LINE_AA, 4)
    canvas.paint(trousers, st.trousers_rgb)
    torso = canvas.mask()
    top = 0.05 * arm_px
    poly = np.array([neck + [-half_w - 0.06 * arm_px, top], neck + [half_w + 0.06 * arm_px, top],
                     hip + [waist_half, 0.02 * down], hip + [-waist_half, 0.02 * down]])
    cv2.fillConvexPoly(torso, np.round(poly * 16).astype(np.int32), 255, cv2.LINE_AA, 4)
    for s in shoulders:  # round shoulder caps
        cv2.circle(torso, tuple(int(v) for v in np.round(s * 16)),
                   int(round(0.5 * st.upper_arm_width * arm_px * 16 * 1.1)), 255, -1,
                   cv2.LINE_AA, 4)
    colour = np.broadcast_to(_rgb(st.sleeve_rgb), canvas.img.shape)
    if st.pattern == "stripes":  # horizontal bands across the chest
        band = np.sin(2 * np.pi * (canvas.yy - neck[1]) / (st.pattern_period * arm_px)) > 0.6
        colour = np.where(band[..., None], _rgb(st.pattern_rgb), _rgb(st.sleeve_rgb))
    canvas.paint(torso, colour)
    r_head = body.head_radius * sc
    head_c = neck - np.array([0.0, 0.35 * r_head + r_head])
    neck_m = _limb_mask(canvas, neck + [0, top], head_c, 0.35 * r_head, 0.35 * r_head)
    canvas.paint(neck_m, st.skin_rgb)
    head = canvas.mask()
    cv2.ellipse(head, tuple(int(v) for v in np.round(head_c * 16)),
                (int(round(0.85 * r_head * 16)), int(round(r_head * 16))), 0, 0, 360, 255, -1,
                cv2.LINE_AA, 4)
    canvas.paint(head, st.skin_rgb)
    hair = canvas.mask()
    cv2.ellipse(hair, tuple(int(v) for v in np.round(head_c * 16)),
                (int(round(0.9 * r_head * 16)), int(round(1.05 * r_head * 16))), 0, 180, 360,
                255, -1, cv2.LINE_AA, 4)
    canvas.paint(hair, st.hair_rgb)


def render_sketch(
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    height: int = 240,
    width: int = 320,
    seed: int = 0,
    style: str | SketchStyle = "sketch",
) -> torch.Tensor:
    """Sketch a video of the dancer's upper body from its projected keypoints.

    Args:
        angles: joint angles in radians with shape :math:`(T, A=2, J=4)`.
        body: the body model (lengths; the drawn widths are the style's own).
        camera: the scaled orthographic camera (see :meth:`Camera.fit_to_image`).
        height: image height ``H``.
        width: image width ``W``.
        seed: seeds the background clutter, lighting phases and noise.
        style: a name of :data:`SKETCH_STYLES` or a :class:`SketchStyle`.

    Returns:
        float32 RGB frames in [0, 1], :math:`(T, 3, H, W)`; the truth is
        ``keypoints_2d(angles, body, camera)``.

    Raises:
        ShapeError: when ``angles`` is not ``(T, 2, 4)`` with ``T >= 1``.
        ValueRangeError: for NaN or infinite angles (names the frame).
        ConfigError: for a bad size or style.

    Example:
        >>> body = ArmBody()
        >>> cam = Camera.fit_to_image(body, 48, 64)
        >>> render_sketch(torch.zeros(2, 2, 4), body, cam, height=48, width=64).shape
        torch.Size([2, 3, 48, 64])
    """
    angles = check_angle_frames(angles)
    check_size(height, width)
    st = get_sketch_style(style)
    rng = np.random.default_rng(int(seed))
    with torch.no_grad():
        a = angles.detach().float().cpu()
        kp = keypoints_2d(a, body, camera).numpy().astype(np.float64)  # (T, 2, 3, 2)
        depth = (forward_kinematics(a, body) @ camera.rotation().T)[..., 2].numpy()  # (T, 2, 3)
    arm_px = body.arm_length * camera.scale
    hand_px = body.hand_length * camera.scale
    bg = _background(height, width, st, rng)
    phase = rng.uniform(0, 2 * np.pi, 3)
    tint_dir = rng.normal(size=3).astype(np.float32)
    tint_dir /= np.linalg.norm(tint_dir)
    xs = np.linspace(-1.0, 1.0, width, dtype=np.float32)[None, :]
    grid = np.mgrid[0:height, 0:width].astype(np.float32)
    out = np.empty((angles.shape[0], 3, height, width), np.float32)
    for t in range(angles.shape[0]):
        canvas = _Canvas(bg.copy(), st.outline_rgb, grid)
        # far arm first; an arm well behind the torso goes behind it
        order = np.argsort(depth[t, :, 1:].mean(-1))
        behind = [int(i) for i in order if depth[t, i, 1:].mean() < -0.08]
        for i in behind:
            _draw_arm(canvas, kp[t, i], st, arm_px, hand_px)
        _draw_body(canvas, kp[t, :, 0], st, body, camera, arm_px)
        for i in order:
            if int(i) not in behind:
                _draw_arm(canvas, kp[t, int(i)], st, arm_px, hand_px)
        img = canvas.img
        # lighting drift: gain, colour tint and a side light sweeping left-right
        ang = 2 * np.pi * t / st.lighting_period
        gain = 1.0 + st.lighting_drift * math.sin(ang + phase[0])
        tint = 1.0 + st.tint_drift * math.sin(0.5 * ang + phase[1]) * tint_dir
        side = 1.0 + st.side_light * math.sin(0.7 * ang + phase[2]) * xs
        img = img * (gain * side)[..., None] * tint
        if st.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), st.blur_sigma)
        if st.noise_std > 0:
            img = img + rng.normal(0.0, st.noise_std, img.shape).astype(np.float32)
        img8 = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
        if st.jpeg_quality is not None:
            quality = [cv2.IMWRITE_JPEG_QUALITY, int(st.jpeg_quality)]
            ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(img8[..., ::-1]), quality)
            decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else None
            assert decoded is not None, "OpenCV JPEG round trip failed"
            img8 = decoded[..., ::-1]
        out[t] = img8.transpose(2, 0, 1).astype(np.float32) / 255.0
    return torch.from_numpy(out)
