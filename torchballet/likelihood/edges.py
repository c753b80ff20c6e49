"""Image edges as straight line segments: Canny, then a fast line detector.

Once per frame (seed paper, section 3.2): the Canny edge map (``kornia.filters.canny``)
is fed to OpenCV's ``FastLineDetector`` (``cv2.ximgproc``) as an edge image, and the
segments longer than a minimum are kept, longest first, padded to a common ``S``.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import kornia
import numpy as np
import torch

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError, ShapeError

__all__ = ["SegmentSet", "canny_edges", "detect_segments"]


class SegmentSet(NamedTuple):
    """Line segments of a batch of frames, padded to a common count ``S``.

    Attributes:
        segments: end points ``(x1, y1, x2, y2)`` in pixels, shape :math:`(B, S, 4)`;
            padding rows are zero.
        mask: ``True`` for real segments, shape :math:`(B, S)`.
    """

    segments: torch.Tensor
    mask: torch.Tensor

    @property
    def lengths(self) -> torch.Tensor:
        """Segment lengths in pixels (zero for padding), shape :math:`(B, S)`."""
        d = self.segments[..., 2:] - self.segments[..., :2]
        return torch.linalg.vector_norm(d, dim=-1) * self.mask


def _check_frames(frames: torch.Tensor) -> None:
    check_shape(frames, (None, 3, None, None), "frames")
    if frames.shape[0] == 0 or frames.shape[2] < 3 or frames.shape[3] < 3:
        raise ShapeError(
            f"frames must be a non-empty (B, 3, H, W) batch with H, W >= 3, "
            f"got {tuple(frames.shape)}"
        )
    check_finite(frames, "frames", frame_dim=0)


def canny_edges(
    frames: torch.Tensor, low_threshold: float = 0.08, high_threshold: float = 0.2,
    sigma: float = 1.0,
) -> torch.Tensor:
    """Canny edge map of RGB frames.

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        low_threshold: hysteresis low threshold on the gradient magnitude.
        high_threshold: hysteresis high threshold.
        sigma: standard deviation of the Gaussian smoothing, pixels.

    Returns:
        binary edge map (0. or 1.) with shape :math:`(B, 1, H, W)`.

    Example:
        >>> canny_edges(torch.rand(2, 3, 32, 48)).shape
        torch.Size([2, 1, 32, 48])
    """
    _check_frames(frames)
    if not 0.0 < low_threshold < high_threshold:
        raise ConfigError(
            f"need 0 < low_threshold < high_threshold, got {low_threshold}, {high_threshold}"
        )
    _, edges = kornia.filters.canny(
        frames.float(), low_threshold=low_threshold, high_threshold=high_threshold,
        sigma=(sigma, sigma),
    )
    return edges


def detect_segments(
    frames: torch.Tensor,
    *,
    low_threshold: float = 0.08,
    high_threshold: float = 0.2,
    sigma: float = 1.0,
    min_length: float = 8.0,
    max_segments: int = 300,
    distance_threshold: float = 1.5,
    edges: torch.Tensor | None = None,
) -> SegmentSet:
    """Straight line segments of each frame (Canny edges, then FastLineDetector).

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        low_threshold: Canny hysteresis low threshold.
        high_threshold: Canny hysteresis high threshold.
        sigma: Canny Gaussian smoothing, pixels.
        min_length: segments shorter than this (pixels) are dropped.
        max_segments: at most this many segments per frame are kept, longest first.
        distance_threshold: the line detector's outlier distance, pixels.
        edges: a precomputed edge map :math:`(B, 1, H, W)`; computed when ``None``.

    Returns:
        the padded :class:`SegmentSet`, ``S = max(1, most segments in a frame)``.

    Example:
        >>> img = torch.zeros(1, 3, 60, 80)
        >>> img[:, :, 15:45, 20:60] = 1.0
        >>> seg = detect_segments(img)
        >>> seg.segments.shape[0], bool(seg.mask.any())
        (1, True)
    """
    _check_frames(frames)
    if max_segments < 1 or min_length <= 0:
        raise ConfigError(
            f"need max_segments >= 1 and min_length > 0, got {max_segments}, {min_length}"
        )
    if edges is None:
        edges = canny_edges(frames, low_threshold, high_threshold, sigma)
    # aperture 0: the input is taken as an edge image (no second Canny inside OpenCV).
    fld = cv2.ximgproc.createFastLineDetector(
        int(np.ceil(min_length)), float(distance_threshold), 50.0, 50.0, 0, False
    )
    maps = (edges[:, 0] > 0.5).to(torch.uint8).mul_(255).cpu().numpy()
    found: list[np.ndarray] = []
    for edge_map in maps:  # one call per frame
        lines = fld.detect(np.ascontiguousarray(edge_map))
        arr = np.zeros((0, 4), np.float32) if lines is None else lines.reshape(-1, 4)
        length = np.hypot(arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1])
        keep = np.argsort(-length, kind="stable")
        keep = keep[length[keep] >= min_length][:max_segments]
        found.append(arr[keep])
    s_max = max(1, max(len(a) for a in found))
    segments = torch.zeros(len(found), s_max, 4, dtype=torch.float32)
    mask = torch.zeros(len(found), s_max, dtype=torch.bool)
    for b, arr in enumerate(found):
        segments[b, : len(arr)] = torch.from_numpy(arr)
        mask[b, : len(arr)] = True
    return SegmentSet(segments=segments.to(frames.device), mask=mask.to(frames.device))
