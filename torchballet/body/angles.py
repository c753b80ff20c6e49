"""Periodic joint angles: wrapping into ``(-pi, pi]`` and the second Euler representation.

Angles are rotations, so a difference is taken modulo ``2 pi`` (:func:`wrap_angle`):
CMU tracks are continuous and leave ``(-pi, pi]``, and a pose one turn away is the
same pose. The shoulder's ``XYZ`` Euler triple has a second exact representation of
every rotation, ``(x + pi, pi - y, z + pi)`` (:func:`euler_alias`). Both are pure
geometry of the body's angles, used by the likelihood, the smoother and the metrics.
"""

from __future__ import annotations

import math

import torch

from torchballet._checks import check_shape

__all__ = ["wrap_angle", "euler_alias"]


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """Angles wrapped into ``(-pi, pi]`` (NaN stays NaN).

    Args:
        x: radians, any shape.

    Returns:
        ``x - 2 pi n`` in ``(-pi, pi]``, same shape; the gradient is 1.

    Example:
        >>> [round(v, 4) for v in wrap_angle(torch.tensor([4.0, -math.pi, -7.0])).tolist()]
        [-2.2832, 3.1416, -0.7168]
    """
    return math.pi - torch.remainder(math.pi - x, 2 * math.pi)


def euler_alias(angles: torch.Tensor) -> torch.Tensor:
    """The other Euler representation of each shoulder rotation.

    ``Rz(z + pi) Ry(pi - y) Rx(x + pi) = Rz(z) Ry(y) Rx(x)``; for the mirrored left
    arm ``(x, -y, -z)`` the same map holds modulo ``2 pi``. The elbow is unchanged.

    Args:
        angles: radians :math:`(..., J=4)` per arm ``[rx, ry, rz, elbow]``.

    Returns:
        :math:`(..., J)` angles of the same poses (shoulder x, z wrapped to ``(-pi, pi]``).

    Example:
        >>> euler_alias(torch.zeros(2, 4))[0].tolist()
        [3.1415927410125732, 3.1415927410125732, 3.1415927410125732, 0.0]
    """
    check_shape(angles, ("...", 4), "angles")
    x, y, z, e = angles.unbind(-1)
    return torch.stack(
        [wrap_angle(x + math.pi), wrap_angle(math.pi - y), wrap_angle(z + math.pi), e], -1
    )
