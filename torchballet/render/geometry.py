"""The dancer as shapes in camera pixel space: tapered capsules, discs and elliptic cylinders.

The figure is drawn from the body model itself: arms are the truncated cylinders of
:class:`~torchballet.body.ArmBody` with the radii of
:func:`~torchballet.body.projection.limb_radii` (spherical caps at the joints round
the ends), the torso a vertical elliptic cylinder, plus a shoulder yoke, the neck,
the head and the hands.  Every point is ``(u, v, z)`` pixels with ``z`` towards the
camera, for the z-buffer of :mod:`torchballet.render.rasteriser`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import limb_radii
from torchballet.render.styles import Material, RenderStyle

__all__ = ["Capsule", "camera_points", "torso_shapes", "arm_shapes"]


@dataclass(frozen=True)
class Capsule:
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


def camera_points(points: torch.Tensor, camera: Camera) -> torch.Tensor:
    """Body-frame metres ``(..., 3)`` -> ``(u, v, z)`` pixels ``(..., 3)``."""
    q = points @ camera.rotation(points.dtype).T
    u = camera.center[0] + camera.scale * q[..., 0]
    v = camera.center[1] - camera.scale * q[..., 1]
    return torch.stack([u, v, camera.scale * q[..., 2]], dim=-1)


def torso_shapes(body: ArmBody, camera: Camera, style: RenderStyle) -> list[Capsule]:
    """The shapes that do not move: torso, legs, shoulder yoke, neck and head."""
    s = camera.scale
    mpp = 1.0 / s
    cloth, skin = style.clothing, style.skin
    shapes: list[Capsule] = []

    def cam(p: torch.Tensor) -> tuple[float, float, float]:
        u, v, z = camera_points(p, camera).tolist()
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
        Capsule(
            cam(top),
            cam(hips),
            s * half_w,
            s * half_w,
            cloth,
            caps=False,
            depth_ratio=half_d / half_w,
            m_per_px=mpp,
        )
    )
    shapes.append(
        Capsule(
            cam(hips),
            cam(feet),
            s * half_w * 0.95,
            s * half_w * 0.8,
            style.legs,
            caps=False,
            depth_ratio=half_d / half_w,
            m_per_px=mpp,
        )
    )
    # Shoulder yoke: rounds the shoulders and hides the torso's flat top.
    yoke_r = 1.1 * body.upper_arm_radius
    shoulders = body.shoulders()
    shapes.append(
        Capsule(cam(shoulders[0]), cam(shoulders[1]), s * yoke_r, s * yoke_r, cloth, m_per_px=mpp)
    )
    # Neck and head (skin; hair on top of the head).
    neck_top = torch.tensor([0.0, 0.07, 0.0])
    shapes.append(
        Capsule(cam(torch.zeros(3)), cam(neck_top), s * 0.045, s * 0.042, skin, m_per_px=mpp)
    )
    head = torch.tensor([0.0, 0.07 + 0.85 * body.head_radius, 0.0])
    hc = cam(head)
    shapes.append(
        Capsule(
            hc,
            hc,
            s * body.head_radius,
            s * body.head_radius,
            skin,
            m_per_px=mpp,
            hair=style.hair,
            hair_above=0.25,
        )
    )
    return shapes


def arm_shapes(
    fk: torch.Tensor, body: ArmBody, camera: Camera, style: RenderStyle
) -> list[Capsule]:
    """Upper arms, forearms and hands from the forward kinematics ``fk (2, 3, 3)``."""
    s = camera.scale
    mpp = 1.0 / s
    cloth, skin = style.clothing, style.skin
    th = style.thickness_scale
    shapes: list[Capsule] = []

    def cam(p: torch.Tensor) -> tuple[float, float, float]:
        u, v, z = camera_points(p, camera).tolist()
        return (u, v, z)

    # Radii (limb, end) in metres, the ones the likelihood's projection uses.
    radii = limb_radii(body, torch.float64).tolist()
    for arm in range(2):
        sh, el, wr = fk[arm, 0], fk[arm, 1], fk[arm, 2]
        (u0, u1), (f0, f1) = radii[2 * arm], radii[2 * arm + 1]
        shapes.append(Capsule(cam(sh), cam(el), s * th * u0, s * th * u1, cloth, m_per_px=mpp))
        shapes.append(Capsule(cam(el), cam(wr), s * th * f0, s * th * f1, cloth, m_per_px=mpp))
        # Hand: a skin disc just beyond the wrist along the forearm.
        d = wr - el
        d = d / d.norm().clamp_min(1e-9)
        hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end)
        hand = cam(wr + d * 0.55 * body.hand_length)
        shapes.append(Capsule(hand, hand, s * hand_r, s * hand_r, skin, m_per_px=mpp))
    return shapes
