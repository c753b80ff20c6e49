"""The result of an initialisation: :class:`Initialization` (pose, camera, score)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from torchballet.body.camera import Camera

__all__ = ["Initialization"]


@dataclass(frozen=True)
class Initialization:
    """The first frame's pose and camera found by :func:`initialize`.

    Attributes:
        angles: joint angles, radians, shape :math:`(A=2, J=4)` (arm 0 right, arm 1
            left mirrored).
        camera: the camera of the video.
        score: agreement of the fitted silhouette with the foreground times its colour
            contrast, in ``[0, 1]`` (see the module docstring).
        low_score: ``score`` is below the threshold: check the pose before tracking.
        keypoints: shoulder, elbow and wrist pixels, shape :math:`(A=2, 3, 2)`.
        terms: the parts of the fit (silhouette, edge, precision, recall, ...).
        foreground: the border colour model's log-odds map (a diagnostic), shape
            :math:`(H, W)`, or ``None``.
    """

    angles: torch.Tensor
    camera: Camera
    score: float
    low_score: bool
    keypoints: torch.Tensor
    terms: dict[str, float] = field(default_factory=dict)
    foreground: torch.Tensor | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``init.json`` content (angles in radians, pixels)."""
        return {
            "angles": self.angles.tolist(),
            "units": "rad",
            "score": round(self.score, 4),
            "low_score": self.low_score,
            "keypoints": self.keypoints.tolist(),
            "terms": {k: round(v, 4) for k, v in self.terms.items()},
        }
