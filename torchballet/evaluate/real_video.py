"""An approximate check of tracked wrists on real video: coloured gloves.

The real clip in ``../shared/data/real`` has no joint annotations, but the dancer
wears a yellow glove on her right hand and a red one on her left, against a blue
backdrop: per frame, :func:`glove_centroids` finds each glove as the largest blob of
its colour (OpenCV HSV thresholds) and :func:`glove_errors` compares its centroid
with the tracked wrist (and with the model's hand centre, half a hand beyond the
wrist, where a glove's centroid actually sits), in % of the arm length in the image.
The thresholds were set by looking at that clip; they are not a general hand
detector.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch

from torchballet._checks import check_shape
from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ShapeError

__all__ = ["GloveConfig", "glove_centroids", "glove_track", "hand_points", "glove_errors"]


@dataclass(frozen=True)
class GloveConfig:
    """HSV thresholds of the two gloves (OpenCV ranges: H 0-179, S and V 0-255).

    Attributes:
        yellow_low: lower HSV bound of the yellow glove (the right hand).
        yellow_high: upper HSV bound of the yellow glove.
        red_low: lower bounds of the red glove's two hue bands (red wraps at 180).
        red_high: upper bounds of the red glove's two hue bands.
        min_area: smallest blob accepted, pixels.
        floor: blobs whose centroid is below this fraction of the frame height are
            ignored (the clip's dancer wears yellowish shoes; her hands never go there).
        lost_pct: an error above this % of the arm length counts as off.
    """

    yellow_low: tuple[int, int, int] = (18, 35, 60)
    yellow_high: tuple[int, int, int] = (45, 255, 255)
    red_low: tuple[tuple[int, int, int], ...] = ((0, 200, 40), (170, 200, 40))
    red_high: tuple[tuple[int, int, int], ...] = ((8, 255, 255), (179, 255, 255))
    min_area: int = 25
    floor: float = 0.85
    lost_pct: float = 15.0


def _largest_blob(mask: np.ndarray, min_area: int, floor: float) -> tuple[float, float] | None:
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    area = stats[1:, cv2.CC_STAT_AREA].astype(np.float64)
    area[cents[1:, 1] > floor * mask.shape[0]] = -1.0
    if n <= 1 or area.max() < 0:
        return None
    best = 1 + int(np.argmax(area))
    if stats[best, cv2.CC_STAT_AREA] < min_area:
        return None
    return float(cents[best, 0]), float(cents[best, 1])


def glove_centroids(frame: torch.Tensor, config: GloveConfig | None = None) -> torch.Tensor:
    """Pixel centroids of the yellow (right) and red (left) gloves in one frame.

    Args:
        frame: RGB in ``[0, 1]``, shape :math:`(3, H, W)`.
        config: the thresholds.

    Returns:
        ``(u, v)`` per hand, shape :math:`(A=2, 2)`; NaN where a glove is not seen.

    Example:
        >>> img = torch.zeros(3, 40, 40); img[2] = 0.8
        >>> img[:, 5:12, 5:12] = torch.tensor([0.95, 0.9, 0.1]).view(3, 1, 1)
        >>> glove_centroids(img)[0].tolist()
        [8.0, 8.0]
    """
    cfg = config or GloveConfig()
    check_shape(frame, (3, None, None), "frame")
    rgb = (frame.detach().clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(1, 2, 0).numpy()
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)
    yellow = cv2.inRange(hsv, np.array(cfg.yellow_low), np.array(cfg.yellow_high))
    red = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in zip(cfg.red_low, cfg.red_high):
        red |= cv2.inRange(hsv, np.array(lo), np.array(hi))
    out = torch.full((2, 2), float("nan"))
    for a, mask in enumerate((yellow, red)):
        c = _largest_blob(mask, cfg.min_area, cfg.floor)
        if c is not None:
            out[a] = torch.tensor(c)
    return out


def glove_track(frames: Iterable[torch.Tensor], config: GloveConfig | None = None,
                n_frames: int | None = None) -> torch.Tensor:
    """Glove centroids of every frame, :math:`(T, A=2, 2)` (NaN where not seen)."""
    rows = []
    for t, frame in enumerate(frames):
        if n_frames is not None and t >= n_frames:
            break
        rows.append(glove_centroids(frame, config))
    if not rows:
        raise ShapeError("no frames to look for gloves in")
    return torch.stack(rows)


def hand_points(angles: torch.Tensor, body: ArmBody, camera: Camera) -> torch.Tensor:
    """Wrist and hand-centre pixels ``(..., A=2, 2 points, 2)`` of poses ``(..., A, J)``.

    The hand centre is half a hand length beyond the wrist along the forearm (where
    the renderer draws the hand and where a glove's centroid sits).
    """
    fk = forward_kinematics(angles, body)  # (..., A, 3, 3)
    d = fk[..., 2, :] - fk[..., 1, :]
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    hand = fk[..., 2, :] + 0.5 * body.hand_length * d
    return project_points(torch.stack([fk[..., 2, :], hand], dim=-2), camera)


def glove_errors(
    angles: torch.Tensor, gloves: torch.Tensor, body: ArmBody, camera: Camera,
    config: GloveConfig | None = None,
) -> dict[str, Any]:
    """Tracked wrists against glove centroids, in % of the arm length.

    Args:
        angles: tracked poses, radians, :math:`(T, A=2, J)`.
        gloves: glove centroids :math:`(T, A=2, 2)` (NaN where not seen).
        body: the body model.
        camera: the camera the poses were tracked with.
        config: the thresholds (``lost_pct``).

    Returns:
        per arm and for both, for the wrist and the hand centre: the median error,
        the share of frames above ``lost_pct`` and the frames where the glove was seen.
    """
    cfg = config or GloveConfig()
    check_shape(angles, ("T", 2, 4), "angles")
    check_shape(gloves, (angles.shape[0], 2, 2), "gloves")
    pts = hand_points(angles.float(), body, camera)  # (T, A, 2, 2)
    arm_px = body.arm_length * camera.scale
    err = 100.0 * (pts - gloves.unsqueeze(-2)).norm(dim=-1) / arm_px  # (T, A, 2)
    out: dict[str, Any] = {"arm_px": round(arm_px, 1)}
    for p, point in enumerate(("wrist", "hand")):
        for a, arm in enumerate(("right", "left", "both")):
            e = err[..., p] if arm == "both" else err[:, a, p]
            e = e[torch.isfinite(e)]
            key = f"{point}_{arm}"
            if e.numel() == 0:
                out[key] = {"seen": 0}
                continue
            out[key] = {
                "median_pct": round(float(e.median()), 2),
                "mean_pct": round(float(e.mean()), 2),
                "share_over_pct": round(float((e > cfg.lost_pct).float().mean()), 3),
                "seen": int(e.numel()),
            }
    out["lost_threshold_pct"] = cfg.lost_pct
    return out
