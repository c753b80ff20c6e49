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
from torchballet.evaluate.metrics import LOST_FRACTION, arm_length_px

__all__ = [
    "GloveConfig",
    "glove_centroids",
    "glove_track",
    "hand_points",
    "glove_errors",
    "cmu_model",
    "evaluate_real_video",
    "write_overlays",
]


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

    A frame counts as off when its error exceeds ``LOST_FRACTION`` of the arm length
    (:mod:`torchballet.evaluate.metrics`).
    """

    yellow_low: tuple[int, int, int] = (18, 35, 60)
    yellow_high: tuple[int, int, int] = (45, 255, 255)
    red_low: tuple[tuple[int, int, int], ...] = ((0, 200, 40), (170, 200, 40))
    red_high: tuple[tuple[int, int, int], ...] = ((8, 255, 255), (179, 255, 255))
    min_area: int = 25
    floor: float = 0.85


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
        config: the thresholds (unused; kept for symmetry with :func:`glove_track`).

    Returns:
        per arm and for both, for the wrist and the hand centre: the median error,
        the share of frames above ``LOST_FRACTION`` of the arm and the frames where the
        glove was seen.
    """
    del config
    check_shape(angles, ("T", 2, 4), "angles")
    check_shape(gloves, (angles.shape[0], 2, 2), "gloves")
    pts = hand_points(angles.float(), body, camera)  # (T, A, 2, 2)
    arm_px = arm_length_px(body, camera)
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
                "share_over_pct": round(float((e > 100 * LOST_FRACTION).float().mean()), 3),
                "seen": int(e.numel()),
            }
    out["lost_threshold_pct"] = 100 * LOST_FRACTION
    return out


def evaluate_real_video(
    video: str | Any,
    model: Any,
    *,
    frames: int = 300,
    particles: int = 256,
    keypoints: torch.Tensor | None = None,
    body: ArmBody | None = None,
    seed: int = 0,
    snapshots: int = 5,
    config: GloveConfig | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Initialise on frame 0, track, and check the wrists against the gloves.

    Args:
        video: the video file.
        model: the motion model.
        frames: frames tracked from the start.
        particles: tracker particles ``P``.
        keypoints: clicked shoulder/elbow/wrist pixels of frame 0 :math:`(A=2, 3, 2)`
            (:func:`~torchballet.initialize.initialize_from_keypoints`); ``None``
            initialises automatically.
        body: the body model; adult defaults when ``None``.
        seed: the tracker's seed.
        snapshots: frames drawn for the overlay pictures (evenly spaced).
        config: the glove thresholds.

    Returns:
        ``(summary, artefacts)``: the summary dict (initialisation, timings, glove errors
        of the tracked wrists and of the baseline that holds the first pose) and the
        tensors behind it (``angles``, ``gloves``, ``camera``, ``result``,
        ``snapshot_frames``, ``init``).
    """
    import itertools
    import time

    from torchballet.data.video import iter_frames
    from torchballet.initialize import initialize, initialize_from_keypoints
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.track import Tracker

    body = body or ArmBody()
    first = next(iter(iter_frames(video)))
    h, w = int(first.shape[1]), int(first.shape[2])
    t0 = time.perf_counter()
    if keypoints is None:
        init = initialize(first, model, body)
        method = "auto"
    else:
        init = initialize_from_keypoints(keypoints, body, (h, w), model=model)
        method = "keypoints"
    init_s = time.perf_counter() - t0
    lik = ImageLikelihood(body, init.camera)
    t0 = time.perf_counter()
    res = Tracker(model, lik, n_particles=particles, seed=seed).track(
        itertools.islice(iter_frames(video), frames), init.angles, progress=False)
    track_s = time.perf_counter() - t0
    angles = res.angles[0]
    n = int(angles.shape[0])
    gloves = glove_track(iter_frames(video), config, n_frames=n)
    held = init.angles.expand(n, 2, 4)
    summary = {
        "frames": n,
        "size": [h, w],
        "particles": particles,
        "init": {"method": method, "score": round(init.score, 3), "low_score": init.low_score,
                 "camera": {"scale": round(init.camera.scale, 1),
                            "center": [round(c, 1) for c in init.camera.center]},
                 "seconds": round(init_s, 1)},
        "track_seconds": round(track_s, 1),
        "frames_per_second": round(n / track_s, 2),
        "glove_seen_share": [round(float(torch.isfinite(gloves[:, a, 0]).float().mean()), 3)
                             for a in range(2)],
        "tracked": glove_errors(angles, gloves, body, init.camera, config),
        "baseline_first_pose_held": glove_errors(held, gloves, body, init.camera, config),
    }
    if res.confidence is not None:
        summary["mean_confidence"] = [round(float(v), 3) for v in res.confidence[0].mean(0)]
    picks = torch.linspace(0, n - 1, max(1, snapshots)).round().long().tolist()
    chosen = {t: f for t, f in enumerate(itertools.islice(iter_frames(video), n)) if t in picks}
    artefacts = {"angles": angles, "gloves": gloves, "camera": init.camera, "result": res,
                 "snapshot_frames": chosen, "init": init}
    return summary, artefacts


def cmu_model(cmu_dir: str | Any, cache: Any = None) -> Any:
    """The motion model learned on CMU 05_02-05_06 (as the initialisation study uses)."""
    from torchballet.evaluate.mocap import MOCAP_TRAIN
    from torchballet.evaluate.tracking import cmu_motions

    return cmu_motions(cmu_dir, ["05_07"], 1, train=MOCAP_TRAIN, cache=cache)[0].model


def write_overlays(out: Any, artefacts: dict[str, Any], body: ArmBody | None = None) -> list[str]:
    """PNGs of the snapshot frames: the model, the glove centroids joined to its hands.

    Args:
        out: the folder (created).
        artefacts: the second value :func:`evaluate_real_video` returns.
        body: the body model; adult defaults when ``None``.

    Returns:
        the paths written.
    """
    from pathlib import Path

    from torchballet.render.overlay import draw_overlay

    body = body or ArmBody()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    cam = artefacts["camera"]
    written = []
    for t, frame in artefacts["snapshot_frames"].items():  # a handful of frames
        img = draw_overlay(frame[None], artefacts["angles"][t], body, cam)[0]
        bgr = np.ascontiguousarray(
            (img.permute(1, 2, 0).numpy()[:, :, ::-1] * 255).astype(np.uint8))
        hands = hand_points(artefacts["angles"][t], body, cam)
        for a, colour in enumerate(((0, 230, 255), (40, 40, 255))):  # yellow, red
            g = artefacts["gloves"][t, a]
            if bool(torch.isfinite(g).all()):
                cv2.circle(bgr, (int(g[0]), int(g[1])), 7, colour, 2, cv2.LINE_AA)
                h = hands[a, 1]
                cv2.line(bgr, (int(g[0]), int(g[1])), (int(h[0]), int(h[1])), colour, 1)
        cv2.putText(bgr, f"frame {t}", (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (255, 255, 255), 1, cv2.LINE_AA)
        path = folder / f"real_frame_{t:04d}.png"
        cv2.imwrite(str(path), bgr)
        written.append(str(path))
    return written
