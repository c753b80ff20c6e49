import cv2
import numpy as np
import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.likelihood.edges import SegmentSet, canny_edges, detect_segments


def rectangle_frame(h=120, w=160, box=(40, 30, 120, 90), noise=0.0, seed=0):
    img = np.full((h, w, 3), 0.2, np.float32)
    x1, y1, x2, y2 = box
    cv2.rectangle(img, (x1, y1), (x2, y2), (0.9, 0.8, 0.7), thickness=-1)
    if noise:
        img += np.random.default_rng(seed).normal(0, noise, img.shape).astype(np.float32)
    return torch.from_numpy(np.clip(img, 0, 1)).permute(2, 0, 1)


def test_smoke_cardinality():
    frames = torch.stack([rectangle_frame(), torch.full((3, 120, 160), 0.5)])
    seg = detect_segments(frames)
    assert isinstance(seg, SegmentSet)
    assert seg.segments.shape[0] == 2 and seg.segments.shape[2] == 4
    assert seg.mask.shape == seg.segments.shape[:2]
    assert bool(seg.mask[0].any()) and not bool(seg.mask[1].any())
    assert canny_edges(frames).shape == (2, 1, 120, 160)


def test_exception():
    with pytest.raises(ShapeError):
        detect_segments(torch.zeros(3, 10, 10))
    with pytest.raises(ShapeError):
        detect_segments(torch.zeros(0, 3, 10, 10))
    with pytest.raises(ShapeError):
        detect_segments(torch.zeros(1, 3, 0, 10))
    bad = torch.zeros(2, 3, 10, 10)
    bad[1, 0, 2, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="frame 1"):
        detect_segments(bad)
    with pytest.raises(ConfigError):
        detect_segments(torch.zeros(1, 3, 10, 10), max_segments=0)


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_finds_rectangle_sides(noise, seed):
    box = (40, 30, 120, 90)
    seg = detect_segments(rectangle_frame(box=box, noise=noise, seed=seed)[None], min_length=15)
    s = seg.segments[0][seg.mask[0]]
    x1, y1, x2, y2 = box
    sides = {
        "top": lambda q: (q[:, 1] - y1).abs().max() < 3 and (q[:, 3] - y1).abs().max() < 3,
        "bottom": lambda q: (q[:, 1] - y2).abs().max() < 3 and (q[:, 3] - y2).abs().max() < 3,
        "left": lambda q: (q[:, 0] - x1).abs().max() < 3 and (q[:, 2] - x1).abs().max() < 3,
        "right": lambda q: (q[:, 0] - x2).abs().max() < 3 and (q[:, 2] - x2).abs().max() < 3,
    }
    for name, on_side in sides.items():
        lengths = [float(torch.hypot(r[2] - r[0], r[3] - r[1])) for r in s if on_side(r[None])]
        full = (x2 - x1) if name in ("top", "bottom") else (y2 - y1)
        # noise may break a side into a few pieces; together they cover it
        assert lengths and sum(lengths) > 0.7 * full, (name, lengths)
        assert sum(lengths) < 1.3 * full, (name, lengths)
    assert bool((seg.lengths[0][seg.mask[0]] >= 15).all())


def test_max_segments_longest_first():
    frame = rectangle_frame()[None]
    all_seg = detect_segments(frame, min_length=5)
    two = detect_segments(frame, min_length=5, max_segments=2)
    assert two.segments.shape[1] == 2
    top = all_seg.lengths[0].sort(descending=True).values[:2]
    torch.testing.assert_close(two.lengths[0], top)


@pytest.mark.parametrize("detector", ["opencv", "kornia"])
def test_both_detectors_find_rectangle_lines(detector):
    box = (40, 30, 120, 90)
    frame = rectangle_frame(box=box)[None]
    edges = canny_edges(frame, detector=detector)
    assert edges.shape == (1, 1, 120, 160)
    assert set(edges.unique().tolist()) <= {0.0, 1.0}
    seg = detect_segments(frame, min_length=15, detector=detector)
    s = seg.segments[0][seg.mask[0]]
    x1, y1, x2, y2 = box
    horizontal = (s[:, 1] - s[:, 3]).abs() < 2
    vertical = (s[:, 0] - s[:, 2]).abs() < 2
    # each side of the box is found by a segment within 2 px of it
    for y in (y1, y2):
        assert bool((horizontal & ((s[:, 1] - y).abs() < 2)).any()), (detector, y)
    for x in (x1, x2):
        assert bool((vertical & ((s[:, 0] - x).abs() < 2)).any()), (detector, x)


def test_detectors_agree():
    frame = rectangle_frame(noise=0.02)[None]
    a = canny_edges(frame, detector="opencv")
    b = canny_edges(frame, detector="kornia")
    # the same edge pixels up to a one-pixel shift
    near_a = torch.nn.functional.max_pool2d(a, 3, 1, 1)
    near_b = torch.nn.functional.max_pool2d(b, 3, 1, 1)
    assert float((b * near_a).sum() / b.sum()) > 0.95
    assert float((a * near_b).sum() / a.sum()) > 0.95


def test_unknown_detector():
    with pytest.raises(ConfigError, match="opencv, kornia"):
        canny_edges(rectangle_frame()[None], detector="sobel")
    with pytest.raises(ConfigError, match="opencv, kornia"):
        detect_segments(rectangle_frame()[None], detector="sobel")


def test_contrast_weights_keep_silhouette_edges_only():
    from torchballet.likelihood.edges import contrast_weights

    prob = torch.zeros(1, 1, 60, 60)
    prob[..., 10:50, 20:40] = 1.0  # a foreground bar
    segs = torch.tensor([[
        [19.5, 15.0, 19.5, 45.0],  # the bar's left silhouette edge
        [25.0, 30.0, 35.0, 30.0],  # an edge inside the bar (clothing texture)
        [45.0, 5.0, 55.0, 55.0],  # an edge in the background (clutter)
        [0.0, 0.0, 0.0, 0.0],  # padding
    ]])
    mask = torch.tensor([[True, True, True, False]])
    w = contrast_weights(SegmentSet(segs, mask), prob, offset=3.0)
    assert w.shape == (1, 4)
    assert float(w[0, 0]) > 0.9
    assert float(w[0, 1:].max()) < 1e-6
    with pytest.raises(ConfigError):
        contrast_weights(SegmentSet(segs, mask), prob, offset=0.0)
    with pytest.raises(ShapeError):
        contrast_weights(SegmentSet(segs, mask), prob[0])
