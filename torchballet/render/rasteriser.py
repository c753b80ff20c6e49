"""Rasterising capsules into a super-sampled, z-buffered RGB image.

Torch over the pixels of each shape's bounding box at ``SS x SS`` super-sampling
(anti-aliasing by averaging after); the loop is over the dozen shapes only.  Pixel
centres sit at integer coordinates (OpenCV's convention), the frame of
:func:`~torchballet.body.keypoints_2d`.  Each pixel is shaded across the limb
(Lambert, lit from the upper left) and modulated by the material's texture.
"""

from __future__ import annotations

import math

import torch

from torchballet.render.geometry import Capsule
from torchballet.render.styles import texture

__all__ = ["SS", "rasterise"]

SS = 2  # super-sampling factor per axis

# Light direction in camera coordinates (x right, y up, z towards the camera).
_LIGHT = (-0.45, 0.5, 0.74)


def rasterise(shape: Capsule, rgb: torch.Tensor, zbuf: torch.Tensor, ambient: float) -> None:
    """Draw one capsule into the super-sampled ``rgb (3, Hs, Ws)`` and ``zbuf (Hs, Ws)``."""
    hs, ws = zbuf.shape
    (u0, v0, z0), (u1, v1, z1) = shape.p0, shape.p1
    rmax = max(shape.r0, shape.r1) + 1.0
    # Sub-pixel index j has image coordinate (j + 0.5) / SS - 0.5.
    j0 = max(0, int(math.floor((min(u0, u1) - rmax + 0.5) * SS - 0.5)))
    j1 = min(ws, int(math.ceil((max(u0, u1) + rmax + 0.5) * SS - 0.5)) + 1)
    i0 = max(0, int(math.floor((min(v0, v1) - rmax + 0.5) * SS - 0.5)))
    i1 = min(hs, int(math.ceil((max(v0, v1) + rmax + 0.5) * SS - 0.5)) + 1)
    if j0 >= j1 or i0 >= i1:
        return
    x = (torch.arange(j0, j1, dtype=torch.float32) + 0.5) / SS - 0.5
    y = (torch.arange(i0, i1, dtype=torch.float32) + 0.5) / SS - 0.5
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
    tex = texture(shape.material, along, across)
    out = colour * (shade * (1.0 + tex)).unsqueeze(0)
    region = rgb[:, i0:i1, j0:j1]
    rgb[:, i0:i1, j0:j1] = torch.where(visible.unsqueeze(0), out, region)
    zbuf[i0:i1, j0:j1] = torch.where(visible, depth, zbuf[i0:i1, j0:j1])
