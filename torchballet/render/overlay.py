"""Overlays on video: the body model's cylinder outlines, stick figures, a top view.

Drawing is OpenCV on float RGB images (one frame at a time, a handful of lines each);
inputs and outputs are tensors ``(T, 3, H, W)`` in [0, 1]. Inputs are never modified.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_angle_frames, check_finite, check_shape
from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.body.projection import limb_silhouettes
from torchballet.errors import ConfigError, ShapeError

__all__ = ["draw_overlay", "top_view", "side_by_side", "limb_outlines"]

Color = tuple[float, float, float]
_SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << _SHIFT
#: Right arm, left arm colours of stick figures.
ARM_COLORS: tuple[Color, Color] = ((0.95, 0.25, 0.15), (0.15, 0.45, 0.95))


def _check_angles(angles: object, name: str = "angles") -> torch.Tensor:
    return check_angle_frames(angles, name).detach().cpu().to(torch.float32)


def _check_color(color: object, name: str) -> Color:
    try:
        c = tuple(float(x) for x in color)  # type: ignore[attr-defined]
    except TypeError as exc:
        raise ConfigError(f"{name} must be an (r, g, b) tuple in [0, 1], got {color!r}") from exc
    if len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
        raise ConfigError(f"{name} must be an (r, g, b) tuple in [0, 1], got {color!r}")
    return (c[0], c[1], c[2])


def limb_outlines(
    angles: torch.Tensor, body: ArmBody, camera: Camera, thickness_scale: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The projected truncated-cylinder outlines of the four arm limbs.

    The lines of :func:`~torchballet.body.projection.limb_silhouettes` (the ones the
    likelihood scores), limbs ordered right upper arm, right forearm, left upper
    arm, left forearm.

    Args:
        angles: radians with shape :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.
        thickness_scale: factor on the radii.

    Returns:
        ``(axes, lines, radii)``: axis end points ``(..., 4, 2, 2)`` (limb, end, uv),
        silhouette lines ``(..., 4, 2, 2, 2)`` (limb, side, end, uv) and the radii in
        pixels ``(4, 2)`` (limb, end).

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 240, 320)
        >>> axes, lines, radii = limb_outlines(torch.zeros(3, 2, 4), ArmBody(), cam)
        >>> lines.shape
        torch.Size([3, 4, 2, 2, 2])
    """
    return limb_silhouettes(angles, body, camera, thickness_scale)


def _p(x: float, y: float) -> tuple[int, int]:
    return (int(round(x * _ONE)), int(round(y * _ONE)))


def draw_overlay(
    frames: torch.Tensor,
    angles: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    *,
    color: Color = (0.1, 1.0, 0.25),
    stick_color: Color | None = None,
    line_width: int = 1,
    outlines: bool = True,
    stick: bool = True,
    thickness_scale: float = 1.0,
) -> torch.Tensor:
    """Draw the body model at ``angles`` over video frames.

    Args:
        frames: float RGB in [0, 1] with shape :math:`(T, 3, H, W)`.
        angles: radians with shape :math:`(T, A=2, J=4)`, or :math:`(A=2, J=4)` for
            the same pose on every frame.
        body: the body model.
        camera: the camera the frames were taken with.
        color: RGB of the cylinder outlines (silhouette lines and joint caps).
        stick_color: RGB of the stick figure; ``None`` colours the right arm red and
            the left arm blue.
        line_width: line thickness in pixels.
        outlines: draw the cylinder outlines.
        stick: draw the stick figure (shoulders, elbows, wrists and their links).
        thickness_scale: factor on the cylinder radii (e.g. 1.2 for ``style="alt"``).

    Returns:
        a new float32 tensor with shape :math:`(T, 3, H, W)`.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 48, 64)
        >>> draw_overlay(torch.zeros(2, 3, 48, 64), torch.zeros(2, 4), ArmBody(), cam).shape
        torch.Size([2, 3, 48, 64])
    """
    check_shape(frames, ("T", 3, "H", "W"), "frames")
    check_finite(frames, "frames", frame_dim=0)
    a = as_float_tensor(angles, "angles")
    if a.dim() == 2:
        check_shape(a, (2, 4), "angles")
        a = a.unsqueeze(0).expand(frames.shape[0], 2, 4)
    a = _check_angles(a)
    if a.shape[0] != frames.shape[0]:
        raise ShapeError(
            f"angles has {a.shape[0]} frames but frames has {frames.shape[0]}; they must match"
        )
    if not (isinstance(line_width, int) and line_width >= 1):
        raise ConfigError(f"line_width must be an int >= 1, got {line_width!r}")
    if not (math.isfinite(thickness_scale) and thickness_scale > 0):
        raise ConfigError(f"thickness_scale must be positive, got {thickness_scale}")
    col = _check_color(color, "color")
    sticks = (
        (_check_color(stick_color, "stick_color"),) * 2 if stick_color is not None else ARM_COLORS
    )
    axes, lines, radii = limb_outlines(a, body, camera, thickness_scale)
    kp = project_points(forward_kinematics(a, body), camera)  # (T, 2, 3, 2)
    aa = cv2.LINE_AA
    out = frames.detach().cpu().to(torch.float32).permute(0, 2, 3, 1).contiguous().numpy()
    for t in range(out.shape[0]):
        img = out[t]
        if outlines:
            for limb in range(4):
                for side in range(2):
                    (x0, y0), (x1, y1) = lines[t, limb, side].tolist()
                    cv2.line(img, _p(x0, y0), _p(x1, y1), col, line_width, aa, _SHIFT)
                for end in range(2):
                    cx, cy = axes[t, limb, end].tolist()
                    rr = int(round(float(radii[limb, end]) * _ONE))
                    cv2.circle(img, _p(cx, cy), rr, col, line_width, aa, _SHIFT)
        if stick:
            (sx0, sy0), (sx1, sy1) = kp[t, 0, 0].tolist(), kp[t, 1, 0].tolist()
            cv2.line(img, _p(sx0, sy0), _p(sx1, sy1), sticks[0], line_width, aa, _SHIFT)
            for arm in range(2):
                pts = kp[t, arm].tolist()
                for k in range(2):
                    cv2.line(img, _p(*pts[k]), _p(*pts[k + 1]), sticks[arm], line_width + 1, aa,
                             _SHIFT)
                for k in range(3):
                    cv2.circle(img, _p(*pts[k]), 2 * _ONE, sticks[arm], -1, aa, _SHIFT)
    return torch.from_numpy(out).permute(0, 3, 1, 2).clamp(0, 1).contiguous()


def top_view(
    angles: torch.Tensor,
    body: ArmBody,
    size: tuple[int, int] = (160, 160),
    *,
    background: Color = (1.0, 1.0, 1.0),
    camera_yaw: float | None = None,
) -> torch.Tensor:
    """A stick figure of the arms seen from above (as in the paper's Fig. 7).

    The dancer faces the image bottom; the body's ``x`` (the dancer's left) is the
    image's right and its ``z`` (forward) points down the image. The torso is an
    ellipse, the head a circle with a nose tick; right arm red, left arm blue, darker
    beyond the elbow. The height of each joint is shown by the size of its dot
    (bigger = higher).

    Args:
        angles: radians with shape :math:`(T, A=2, J=4)`.
        body: the body model.
        size: ``(h, w)`` of the output images in pixels.
        background: RGB of the background.
        camera_yaw: if given, an arrow shows where that camera looks from.

    Returns:
        float32 RGB in [0, 1] with shape :math:`(T, 3, h, w)`.

    Example:
        >>> top_view(torch.zeros(4, 2, 4), ArmBody(), size=(64, 80)).shape
        torch.Size([4, 3, 64, 80])
    """
    a = _check_angles(angles)
    h, w = (int(size[0]), int(size[1])) if len(size) == 2 else (0, 0)
    if h < 16 or w < 16:
        raise ConfigError(f"size must be (h, w) with both >= 16 pixels, got {size!r}")
    bg = _check_color(background, "background")
    reach = body.shoulder_half_width + body.arm_length + body.hand_length
    scale = 0.9 * min(h, w) / (2 * reach)
    cx, cy = w / 2.0, h / 2.0
    fk = forward_kinematics(a, body)  # (T, 2, 3, 3)
    aa = cv2.LINE_AA
    out = np.empty((a.shape[0], h, w, 3), np.float32)
    base = np.empty((h, w, 3), np.float32)
    base[:] = bg
    tw, td = body.torso_half_width, 0.62 * body.torso_half_width
    cv2.ellipse(base, _p(cx, cy), (int(scale * tw * _ONE), int(scale * td * _ONE)), 0, 0, 360,
                (0.75, 0.75, 0.78), -1, aa, _SHIFT)
    hr = body.head_radius * scale
    cv2.circle(base, _p(cx, cy), int(hr * _ONE), (0.55, 0.55, 0.6), 1, aa, _SHIFT)
    cv2.line(base, _p(cx, cy + hr), _p(cx, cy + hr * 1.5), (0.55, 0.55, 0.6), 1, aa, _SHIFT)
    if camera_yaw is not None:
        # The camera sits on the +z side rotated by yaw: direction (-sin, cos) in (x, z).
        dx, dz = -math.sin(camera_yaw), math.cos(camera_yaw)
        r0, r1 = 0.46 * min(h, w), 0.34 * min(h, w)
        cv2.arrowedLine(base, _p(cx + r0 * dx, cy + r0 * dz), _p(cx + r1 * dx, cy + r1 * dz),
                        (0.3, 0.6, 0.3), 1, aa, _SHIFT, 0.3)
    ymax = body.arm_length + body.hand_length
    for t in range(a.shape[0]):
        img = base.copy()
        pts = fk[t].tolist()  # (2, 3, 3)
        (x0, _, z0), (x1, _, z1) = pts[0][0], pts[1][0]
        cv2.line(img, _p(cx + scale * x0, cy + scale * z0), _p(cx + scale * x1, cy + scale * z1),
                 (0.3, 0.3, 0.3), 2, aa, _SHIFT)
        for arm in range(2):
            c = ARM_COLORS[arm]
            dark = (0.6 * c[0], 0.6 * c[1], 0.6 * c[2])
            uv = [(cx + scale * p[0], cy + scale * p[2]) for p in pts[arm]]
            cv2.line(img, _p(*uv[0]), _p(*uv[1]), c, 2, aa, _SHIFT)
            cv2.line(img, _p(*uv[1]), _p(*uv[2]), dark, 2, aa, _SHIFT)
            for k in (1, 2):
                # dot size shows the height y of the joint
                rad = 1.5 + 2.5 * (pts[arm][k][1] + ymax) / (2 * ymax)
                cv2.circle(img, _p(*uv[k]), int(rad * _ONE), dark, -1, aa, _SHIFT)
        out[t] = img
    return torch.from_numpy(out).permute(0, 3, 1, 2).clamp(0, 1).contiguous()


def side_by_side(*videos: torch.Tensor, gap: int = 4, fill: float = 1.0) -> torch.Tensor:
    """Put videos of the same length next to each other, top-aligned.

    Args:
        videos: tensors with shapes :math:`(T, 3, H_i, W_i)`.
        gap: pixels between neighbours.
        fill: grey level of the gaps and of the padding below shorter videos.

    Returns:
        float32 with shape ``(T, 3, max H_i, sum W_i + gap * (n - 1))``.

    Example:
        >>> side_by_side(torch.zeros(2, 3, 10, 20), torch.zeros(2, 3, 16, 8), gap=2).shape
        torch.Size([2, 3, 16, 30])
    """
    if not videos:
        raise ConfigError("side_by_side needs at least one video")
    if not (isinstance(gap, int) and gap >= 0):
        raise ConfigError(f"gap must be an int >= 0, got {gap!r}")
    for i, v in enumerate(videos):
        check_shape(v, ("T", 3, "H", "W"), f"videos[{i}]")
    n_frames = videos[0].shape[0]
    for i, v in enumerate(videos):
        if v.shape[0] != n_frames:
            raise ShapeError(
                f"videos[{i}] has {v.shape[0]} frames but videos[0] has {n_frames}; "
                "all must have the same number of frames"
            )
    height = max(int(v.shape[2]) for v in videos)
    width = sum(int(v.shape[3]) for v in videos) + gap * (len(videos) - 1)
    out = torch.full((n_frames, 3, height, width), float(fill))
    x = 0
    for v in videos:
        out[:, :, : v.shape[2], x : x + v.shape[3]] = v.detach().cpu().to(torch.float32)
        x += int(v.shape[3]) + gap
    return out
