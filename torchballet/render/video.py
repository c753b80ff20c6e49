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

The pieces: :mod:`~torchballet.render.styles` (materials and looks),
:mod:`~torchballet.render.geometry` (the shapes), :mod:`~torchballet.render.rasteriser`
(z-buffered super-sampled drawing) and :mod:`~torchballet.render.backgrounds` (the
room).  The loops are over frames and the dozen shapes only.  Rendering runs with
whatever torch thread count the caller set: the many small per-shape tensors are
fastest with one thread (``torch.set_num_threads(1)``), which the library leaves to
the caller.
"""

from __future__ import annotations

import math
from dataclasses import replace

import kornia
import torch
import torch.nn.functional as F

from torchballet._checks import check_angle_frames
from torchballet._warp import interp_rows
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError
from torchballet.render.backgrounds import background, check_size, rand
from torchballet.render.geometry import arm_shapes, torso_shapes
from torchballet.render.rasteriser import SS, rasterise
from torchballet.render.styles import STYLES, Material, RenderStyle, get_style

__all__ = ["Material", "RenderStyle", "STYLES", "get_style", "render_video"]


def gaussian_blur(img: torch.Tensor, sigma: float) -> torch.Tensor:
    """Gaussian blur of ``img (C, H, W)``, kernel radius ``ceil(3 sigma)``, reflect padding."""
    rad = max(1, int(math.ceil(3 * sigma)))
    size = 2 * rad + 1
    out = kornia.filters.gaussian_blur2d(
        img.unsqueeze(0), (size, size), (sigma, sigma), border_type="reflect"
    )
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
    angles = check_angle_frames(angles)
    if not isinstance(body, ArmBody):
        raise ConfigError(f"body must be an ArmBody, got {type(body).__name__}")
    if not isinstance(camera, Camera):
        raise ConfigError(f"camera must be a Camera, got {type(camera).__name__}")
    check_size(height, width)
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

    with torch.no_grad():
        return _render(
            angles.detach().to(torch.float32).cpu(),
            body,
            camera,
            height,
            width,
            int(seed),
            st,
            motion_blur,
            float(noise_std),
            blur_subframes,
            float(shutter),
        )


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
    bg = background(height, width, seed, st)
    bg_ss = bg.repeat_interleave(SS, dim=1).repeat_interleave(SS, dim=2)
    # Slow lighting variation: a global gain and a slight colour drift.
    period = rand(g, 80.0, 200.0)
    phase = rand(g, 0.0, 2 * math.pi)
    tint_phase = torch.rand(3, generator=g) * 2 * math.pi
    n_sub = blur_subframes if motion_blur else 1
    offsets = ((torch.arange(n_sub, dtype=torch.float32) + 0.5) / n_sub - 0.5) * shutter
    frames = torch.empty(n_frames, 3, height, width)
    # Torso, legs, shoulder yoke, neck and head do not move: draw them once.
    static_rgb = bg_ss.clone()
    static_z = torch.full((height * SS, width * SS), -math.inf)
    for shape in torso_shapes(body, camera, st):
        rasterise(shape, static_rgb, static_z, st.shade_ambient)
    for t in range(n_frames):
        acc = torch.zeros(3, height * SS, width * SS)
        for off in offsets.tolist():
            fk = forward_kinematics(_angles_at(angles, t + off), body)
            rgb, zbuf = static_rgb.clone(), static_z.clone()
            for shape in arm_shapes(fk, body, camera, st):
                rasterise(shape, rgb, zbuf, st.shade_ambient)
            acc += rgb
        img = F.avg_pool2d((acc / n_sub).unsqueeze(0), SS)[0]
        ang = 2 * math.pi * t / period
        gain = 1.0 + st.lighting_amplitude * math.sin(ang + phase)
        tint = 1.0 + 0.02 * torch.sin(ang * 0.7 + tint_phase).view(3, 1, 1)
        img = img * gain * tint
        if st.blur_sigma > 0:
            img = gaussian_blur(img, st.blur_sigma)
        if noise_std > 0:
            img = img + noise_std * torch.randn(3, height, width, generator=g)
        frames[t] = img.clamp(0.0, 1.0)
    return frames


def _angles_at(angles: torch.Tensor, time: float) -> torch.Tensor:
    """Angles ``(2, 4)`` at fractional frame ``time`` (clamped to the clip)."""
    pos = min(max(time, 0.0), angles.shape[0] - 1.0)
    return interp_rows(angles, torch.tensor(pos, dtype=angles.dtype))
