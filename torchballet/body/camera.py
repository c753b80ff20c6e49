"""Scaled orthographic camera and 2-D keypoints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torchballet._checks import check_shape
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ConfigError

__all__ = ["Camera", "keypoints_2d", "project_points"]


@dataclass(frozen=True)
class Camera:
    """Scaled orthographic camera looking at the dancer.

    A body-frame point ``p`` is turned by ``yaw`` about the vertical axis (yaw 0 =
    frontal, the dancer faces the camera; ``pi/4`` = the paper's 45-degree view), then
    ``u = cx + scale * x'`` and ``v = cy - scale * y'`` in pixels (image ``v`` grows
    downwards). Depth ``z'`` is kept for ordering only.

    Attributes:
        scale: pixels per metre.
        center: pixel position ``(cx, cy)`` of the body-frame origin (neck base).
        yaw: rotation about the vertical axis in radians.
    """

    scale: float
    center: tuple[float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if not (self.scale > 0 and math.isfinite(self.scale)):
            raise ConfigError(f"Camera.scale must be a positive finite number, got {self.scale}")
        if not math.isfinite(self.yaw):
            raise ConfigError(f"Camera.yaw must be finite radians, got {self.yaw}")
        if len(self.center) != 2 or not all(math.isfinite(c) for c in self.center):
            raise ConfigError(f"Camera.center must be two finite pixels, got {self.center}")

    def rotation(
        self, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """The yaw rotation as a ``(3, 3)`` matrix."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return torch.tensor(
            [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=dtype, device=device
        )

    @staticmethod
    def fit_to_image(
        body: ArmBody, height: int, width: int, yaw: float = 0.0, margin: float = 0.08
    ) -> Camera:
        """A camera that frames the upper body with raised arms inside ``height x width``.

        The box framed holds every point within ``arm_length + hand_length`` of a
        shoulder (arms stretched sideways, forwards, overhead or hanging) as seen
        after the ``yaw`` turn, and reaches down to the hips.

        Args:
            body: the body to frame.
            height: image height ``H`` in pixels.
            width: image width ``W`` in pixels.
            yaw: the camera's yaw in radians.
            margin: free border as a fraction of each image side.

        Returns:
            the camera.

        Raises:
            ConfigError: for a non-positive image size or a margin outside ``[0, 0.5)``.
        """
        if height <= 0 or width <= 0:
            raise ConfigError(f"image size must be positive, got {height}x{width}")
        if not math.isfinite(yaw):
            raise ConfigError(f"yaw must be finite radians, got {yaw}")
        if not 0 <= margin < 0.5:
            raise ConfigError(f"margin must be in [0, 0.5), got {margin}")
        reach = body.arm_length + body.hand_length
        top = reach
        # Finger tips of hanging arms may be lower than the hips.
        bottom = max(body.torso_height, reach)
        # After the yaw turn a shoulder is at |cos(yaw)| * half width from the axis and
        # the arm adds at most its reach in any direction.
        span_x = 2 * (abs(math.cos(yaw)) * body.shoulder_half_width + reach)
        span_y = top + bottom
        scale = min(width * (1 - 2 * margin) / span_x, height * (1 - 2 * margin) / span_y)
        cy = height * margin + scale * top
        return Camera(scale=float(scale), center=(width / 2.0, float(cy)), yaw=yaw)


def project_points(points: torch.Tensor, camera: Camera) -> torch.Tensor:
    """Project body-frame points to pixels.

    Args:
        points: metres with shape :math:`(..., 3)`.
        camera: the camera.

    Returns:
        pixels ``(u, v)`` with shape :math:`(..., 2)`.
    """
    check_shape(points, ("...", 3), "points")
    r = camera.rotation(points.dtype, points.device)
    q = points @ r.T
    u = camera.center[0] + camera.scale * q[..., 0]
    v = camera.center[1] - camera.scale * q[..., 1]
    return torch.stack([u, v], dim=-1)


def keypoints_2d(angles: torch.Tensor, body: ArmBody, camera: Camera) -> torch.Tensor:
    """Pixel positions of shoulder, elbow and wrist of both arms.

    Args:
        angles: radians with shape :math:`(..., A=2, J=4)`.
        body: the body model.
        camera: the camera.

    Returns:
        pixels with shape :math:`(..., A=2, 3, 2)`.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 240, 320)
        >>> keypoints_2d(torch.zeros(7, 2, 4), ArmBody(), cam).shape
        torch.Size([7, 2, 3, 2])
    """
    return project_points(forward_kinematics(angles, body), camera)
