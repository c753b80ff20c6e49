"""Image edges as straight line segments: Canny, then a fast line detector.

Once per frame (seed paper, section 3.2): the Canny edge map is fed to OpenCV's
``FastLineDetector`` (``cv2.ximgproc``) as an edge image, and the segments longer than a
minimum are kept, longest first, padded to a common ``S``.

Two Canny implementations are registered in :data:`EDGE_DETECTORS`: ``"opencv"``
(``cv2.Canny`` on the uint8 grey image after a Gaussian blur, the default: edges are
measurements of the image, not of the pose, so they need no gradient, and it is one to
two orders of magnitude faster) and ``"kornia"`` (``kornia.filters.canny``, a torch
implementation). Both take thresholds on the gradient magnitude of the grey image in
``[0, 1]`` as measured by the (unnormalised) 3x3 Sobel filter.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import cv2
import kornia
import numpy as np
import torch
import torch.nn.functional as F

from torchballet._checks import check_finite, check_shape
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.texture import pixel_grid

__all__ = [
    "EDGE_DETECTORS",
    "SegmentSet",
    "canny_edges",
    "detect_segments",
    "contrast_weights",
]

#: Names of the Canny implementations :func:`canny_edges` accepts.
EDGE_DETECTORS = ("opencv", "kornia")

# Both use the unnormalised 3x3 Sobel; OpenCV's works on grey levels 0..255.
_OPENCV_GRADIENT_SCALE = 255.0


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


def check_edge_detector(name: str) -> None:
    """Raise :class:`ConfigError` unless ``name`` is one of :data:`EDGE_DETECTORS`."""
    if name not in EDGE_DETECTORS:
        raise ConfigError(
            f"unknown edge detector {name!r}; valid names: {', '.join(EDGE_DETECTORS)}"
        )


def _grey_uint8(frames: torch.Tensor) -> np.ndarray:
    """ITU-R 601 grey levels (kornia's and OpenCV's weights) as uint8, ``(B, H, W)``."""
    rgb = frames.detach().to(torch.float32)
    # r * 0.299 + g * 0.587 + b * 0.114, summed left to right in one buffer
    grey = rgb[:, 0] * 0.299
    grey += rgb[:, 1] * 0.587
    grey += rgb[:, 2] * 0.114
    return grey.mul_(255.0).add_(0.5).clamp_(0.0, 255.0).to(torch.uint8).cpu().numpy()


def _opencv_canny(
    frames: torch.Tensor, low_threshold: float, high_threshold: float, sigma: float
) -> np.ndarray:
    """Canny of each frame with OpenCV, ``(B, H, W)`` uint8 in ``{0, 255}``."""
    low = low_threshold * _OPENCV_GRADIENT_SCALE
    high = high_threshold * _OPENCV_GRADIENT_SCALE
    out = []
    for grey in _grey_uint8(frames):  # one call per frame
        # kornia.filters.canny's default 5x5 Gaussian, same sigma.
        blurred = cv2.GaussianBlur(grey, (5, 5), sigma, borderType=cv2.BORDER_REFLECT)
        out.append(cv2.Canny(blurred, low, high, apertureSize=3, L2gradient=True))
    return np.stack(out)


def canny_edges(
    frames: torch.Tensor, low_threshold: float = 0.08, high_threshold: float = 0.2,
    sigma: float = 1.0, *, detector: str = "opencv",
) -> torch.Tensor:
    """Canny edge map of RGB frames.

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        low_threshold: hysteresis low threshold on the gradient magnitude.
        high_threshold: hysteresis high threshold.
        sigma: standard deviation of the Gaussian smoothing, pixels.
        detector: ``"opencv"`` (``cv2.Canny``, fast, no gradient) or ``"kornia"``
            (``kornia.filters.canny``).

    Returns:
        binary edge map (0. or 1.) with shape :math:`(B, 1, H, W)`.

    Raises:
        ConfigError: for bad thresholds or an unknown ``detector``.

    Example:
        >>> canny_edges(torch.rand(2, 3, 32, 48)).shape
        torch.Size([2, 1, 32, 48])
    """
    _check_frames(frames)
    check_edge_detector(detector)
    if not 0.0 < low_threshold < high_threshold:
        raise ConfigError(
            f"need 0 < low_threshold < high_threshold, got {low_threshold}, {high_threshold}"
        )
    return edge_maps(frames, low_threshold, high_threshold, sigma, detector)


def edge_maps(
    frames: torch.Tensor, low_threshold: float, high_threshold: float, sigma: float,
    detector: str,
) -> torch.Tensor:
    """:func:`canny_edges` without the input checks (for callers that made them)."""
    if detector == "opencv":
        maps = _opencv_canny(frames, low_threshold, high_threshold, sigma)
        return torch.from_numpy(maps).unsqueeze(1).to(frames.device, torch.float32).div_(255.0)
    _, edges = kornia.filters.canny(
        frames.float(), low_threshold=low_threshold, high_threshold=high_threshold,
        sigma=(sigma, sigma),
    )
    return edges


def edge_maps_uint8(
    frames: torch.Tensor, low_threshold: float, high_threshold: float, sigma: float,
    detector: str,
) -> np.ndarray:
    """:func:`edge_maps` as the line detector reads it: ``(B, H, W)`` uint8 in ``{0, 255}``.

    For ``"opencv"`` these are OpenCV's own maps (no round trip through float).
    """
    if detector == "opencv":
        return _opencv_canny(frames, low_threshold, high_threshold, sigma)
    edges = edge_maps(frames, low_threshold, high_threshold, sigma, detector)
    return _binary_maps(edges)


def _binary_maps(edges: torch.Tensor) -> np.ndarray:
    """Edge maps :math:`(B, 1, H, W)` to the detector's ``(B, H, W)`` uint8 ``{0, 255}``."""
    return (edges[:, 0] > 0.5).to(torch.uint8).mul_(255).cpu().numpy()


@functools.lru_cache(maxsize=8)
def _line_detector(length: int, distance: float) -> cv2.ximgproc.FastLineDetector:
    # aperture 0: the input is taken as an edge image (no second Canny inside OpenCV).
    return cv2.ximgproc.createFastLineDetector(length, distance, 50.0, 50.0, 0, False)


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
    detector: str = "opencv",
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
        detector: the Canny implementation used when ``edges`` is ``None``, one of
            :data:`EDGE_DETECTORS`.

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
    check_edge_detector(detector)
    if edges is None:
        edges = edge_maps(frames, low_threshold, high_threshold, sigma, detector)
    return segments_from_edges(edges, min_length, max_segments, distance_threshold)


def segments_from_edges(
    edges: torch.Tensor, min_length: float, max_segments: int, distance_threshold: float
) -> SegmentSet:
    """:func:`detect_segments` on an edge map :math:`(B, 1, H, W)`, without input checks."""
    return segments_from_maps(_binary_maps(edges), min_length, max_segments,
                              distance_threshold, device=edges.device)


def segments_from_maps(
    maps: np.ndarray, min_length: float, max_segments: int, distance_threshold: float,
    *, device: torch.device | str = "cpu",
) -> SegmentSet:
    """:func:`segments_from_edges` on uint8 maps ``(B, H, W)`` in ``{0, 255}``.

    The maps are consumed: OpenCV's line detector overwrites its input.
    """
    fld = _line_detector(int(np.ceil(min_length)), float(distance_threshold))
    found: list[np.ndarray] = []
    for edge_map in maps:  # one call per frame
        lines = fld.detect(np.ascontiguousarray(edge_map))
        arr = np.zeros((0, 4), np.float32) if lines is None else lines.reshape(-1, 4)
        length = np.hypot(arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1])
        keep = np.argsort(-length, kind="stable")
        keep = keep[length[keep] >= min_length][:max_segments]
        found.append(arr[keep])
    s_max = max(1, max(len(a) for a in found))
    segments = np.zeros((len(found), s_max, 4), np.float32)
    mask = np.zeros((len(found), s_max), bool)
    for b, arr in enumerate(found):
        segments[b, : len(arr)] = arr
        mask[b, : len(arr)] = True
    return SegmentSet(
        segments=torch.from_numpy(segments).to(device), mask=torch.from_numpy(mask).to(device)
    )


def contrast_weights(
    segments: SegmentSet, probability: torch.Tensor, *, offset: float = 3.0, n_points: int = 5,
    stride: int = 1,
) -> torch.Tensor:
    """How much each segment separates foreground from background.

    An arm's silhouette edge has the arm on one side and the background on the other;
    an edge of the clothing's own texture has the arm on both sides, an edge of the
    room's clutter the background on both. Along each segment, ``n_points`` points are
    read on the foreground probability map ``offset`` pixels to either side; the
    weight is the mean absolute difference of the two sides, in ``[0, 1]``.

    Args:
        segments: the frames' :class:`SegmentSet`, ``(B, S, 4)``.
        probability: foreground probability per pixel, shape :math:`(B, 1, H, W)`.
        offset: distance of the side points from the segment, pixels.
        n_points: points along each segment.
        stride: the map is of frames reduced ``stride`` times (averaged
            ``stride x stride`` blocks); segments and offset stay in full pixels.

    Returns:
        weights in ``[0, 1]`` with shape :math:`(B, S)` (0 for padding).

    Example:
        >>> prob = torch.zeros(1, 1, 40, 40)
        >>> prob[..., :, :20] = 1.0  # foreground on the left half
        >>> seg = SegmentSet(torch.tensor([[[19.5, 5.0, 19.5, 35.0], [5.0, 30.0, 15.0, 30.0]]]),
        ...                  torch.tensor([[True, True]]))
        >>> contrast_weights(seg, prob).round(decimals=2)
        tensor([[1., 0.]])
    """
    check_shape(probability, (segments.segments.shape[0], 1, None, None), "probability")
    if n_points < 1 or not offset > 0:
        raise ConfigError(f"need n_points >= 1 and offset > 0, got {n_points}, {offset}")
    seg = segments.segments.to(probability.dtype)
    nb, ns = seg.shape[:2]
    h, w = probability.shape[-2:]
    start, end = seg[..., :2], seg[..., 2:]
    vec = end - start
    length = torch.sqrt((vec * vec).sum(-1, keepdim=True) + 1e-6)
    normal = torch.stack([-vec[..., 1], vec[..., 0]], dim=-1) / length  # (B, S, 2)
    frac = (torch.arange(n_points, dtype=seg.dtype, device=seg.device) + 0.5) / n_points
    pts = start[:, :, None] + frac[None, None, :, None] * vec[:, :, None]  # (B, S, n, 2)
    side = torch.tensor([1.0, -1.0], dtype=seg.dtype, device=seg.device).reshape(2, 1, 1, 1, 1)
    both = pts[None] + side * offset * normal[None, :, :, None]  # (2, B, S, n, 2)
    pts_all = both.permute(1, 0, 2, 3, 4).reshape(nb, 1, 2 * ns * n_points, 2)
    grid = pixel_grid(pts_all, h, w, stride)
    vals = F.grid_sample(probability, grid, mode="bilinear", padding_mode="border",
                         align_corners=True).reshape(nb, 2, ns, n_points)
    contrast = (vals[:, 0] - vals[:, 1]).abs().mean(-1)
    return contrast * segments.mask.to(contrast.dtype)
