"""How well automatic initialisation finds the camera and the first pose (issue 12).

Rendered videos of known motion with the camera moved off the default framing
(scale ``0.85-1.2`` times :meth:`Camera.fit_to_image`'s, centre shifted up to
``+-15`` pixels): :func:`~torchballet.initialize.initialize` on the first
frame, pose and camera unknown; the first frame's elbow and wrist error in % of the
arm's length in the image; then the tracker (default mixture) from that
initialisation for the whole clip. Beside it, in the same run, the simple baseline a
user without ``init`` has (the default framing and the model's most likely first
pose) and the oracle (the true camera and pose). Everything is returned as plain
dicts (``scripts/eval_init.py`` prints them as JSON).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.evaluate.metrics import (
    LOST_FRACTION,
    arm_length_px,
    keypoint_errors,
    lost_share,
)
from torchballet.initialize import InitConfig
from torchballet.learn.model import MotionModel

__all__ = [
    "CMU_TEST_TRIALS",
    "study_clips",
    "InitEvalConfig",
    "perturbed_camera",
    "keypoint_error_pct",
    "baseline_pose",
    "evaluate_case",
    "evaluate_init",
    "summarise",
]


#: CMU trials tested: two held out from subject 05's training trials, one of subject 86.
CMU_TEST_TRIALS = ("05_07", "05_08", "86_01")


def study_clips(
    data: str, cases: int, frames: int, generator: torch.Generator, *,
    cmu_dir: str | None = None, seed: int = 0, cache: Any = None,
) -> tuple[MotionModel, list[torch.Tensor], list[str]] | None:
    """The model and the test clips of the study, each from a random start frame.

    Args:
        data: ``"synthetic"`` (model learned on synthetic ballet seeds 0-9, clips of
            held-out seeds ``1000 + seed + i``) or ``"cmu"`` (learned on CMU
            05_02-05_06; clips of :data:`CMU_TEST_TRIALS` in turn).
        cases: number of clips.
        frames: frames per clip.
        generator: draws the start frames.
        cmu_dir: the CMU folder (``"cmu"`` only).
        seed: offsets the synthetic clip seeds.
        cache: model cache folder of :func:`torchballet.evaluate.tracking.cached_model`.

    Returns:
        ``(model, clips (T, A, J) each, names)``, or ``None`` when the CMU files are
        absent.
    """
    from pathlib import Path

    from torchballet.evaluate.mocap import MOCAP_TRAIN
    from torchballet.evaluate.tracking import cmu_motions, synthetic_motions

    if data == "synthetic":
        motions = synthetic_motions([seed + i for i in range(cases)], frames + 400, cache=cache)
    elif data == "cmu":
        if cmu_dir is None or not (Path(cmu_dir) / "05.asf").is_file():
            return None
        motions = cmu_motions(cmu_dir, CMU_TEST_TRIALS, None, train=MOCAP_TRAIN, cache=cache)
        motions = [motions[i % len(motions)] for i in range(cases)]
    else:
        raise ConfigError(f"data must be 'synthetic' or 'cmu', got {data!r}")
    clips, names = [], []
    for m in motions:
        span = max(1, int(m.angles.shape[0]) - frames - 1)
        t0 = int(torch.randint(0, span, (1,), generator=generator))
        clips.append(m.angles[t0 : t0 + frames])
        names.append(f"{m.name}@{t0}")
    return motions[0].model, clips, names


@dataclass(frozen=True)
class InitEvalConfig:
    """Settings of the initialisation study.

    Attributes:
        height: image height ``H``.
        width: image width ``W``.
        scale_range: camera scale relative to the default framing, drawn uniformly.
        max_shift: largest centre shift in pixels along each axis, drawn uniformly.
        frames: frames tracked from the initialisation (the clip is cut to this).
        particles: tracker particles ``P``.
        style: the renderer's style (``"default"`` or ``"alt"``).
        track: also track (``False``: first frame only).
        methods: what to track from: ``"auto"`` (the initialisation), ``"baseline"``,
            ``"oracle"``.
        target_first_pct: the first-frame target of issue 12 (% of arm length).
        target_track_pct: the tracking target of issue 12 (% of arm length).
        init: the initialisation's configuration (``None``: its defaults).
    """

    height: int = 240
    width: int = 320
    scale_range: tuple[float, float] = (0.85, 1.2)
    max_shift: float = 15.0
    frames: int = 100
    particles: int = 256
    style: str = "default"
    track: bool = True
    methods: tuple[str, ...] = ("auto", "baseline", "oracle")
    target_first_pct: float = 5.0
    target_track_pct: float = 6.0
    init: InitConfig | None = None

    def __post_init__(self) -> None:
        lo, hi = self.scale_range
        if not 0 < lo <= hi:
            raise ConfigError(f"scale_range must be 0 < low <= high, got {self.scale_range}")
        if self.frames < 1 or self.particles < 1:
            raise ConfigError("frames and particles must be >= 1")
        bad = [m for m in self.methods if m not in ("auto", "baseline", "oracle")]
        if bad:
            raise ConfigError(f"unknown methods {bad}; valid: auto, baseline, oracle")


def perturbed_camera(body: ArmBody, cfg: InitEvalConfig,
                     generator: torch.Generator) -> tuple[Camera, float, tuple[float, float]]:
    """A camera off the default framing: ``(camera, relative scale, (dx, dy) pixels)``."""
    base = Camera.fit_to_image(body, cfg.height, cfg.width)
    lo, hi = cfg.scale_range
    rel = lo + (hi - lo) * float(torch.rand(1, generator=generator))
    dx, dy = ((2 * torch.rand(2, generator=generator) - 1) * cfg.max_shift).tolist()
    cam = Camera(scale=base.scale * rel, center=(base.center[0] + dx, base.center[1] + dy))
    return cam, rel, (dx, dy)


def keypoint_error_pct(pred: torch.Tensor, truth: torch.Tensor, arm_px: float) -> torch.Tensor:
    """Elbow and wrist errors of each point, in % of the arm length.

    (:func:`torchballet.evaluate.metrics.keypoint_errors` averages the four points of
    a frame; the first-frame target of issue 12 asks for each point, so the worst
    one is reported too.)

    Args:
        pred: keypoints :math:`(..., A=2, 3, 2)` pixels.
        truth: keypoints of the same shape.
        arm_px: the arm's length in pixels (shoulder to wrist, stretched).

    Returns:
        per point errors :math:`(..., A=2, 2)` (elbow, wrist), % of ``arm_px``.
    """
    return 100.0 * (pred[..., 1:, :] - truth[..., 1:, :]).norm(dim=-1) / arm_px


def baseline_pose(model: MotionModel) -> torch.Tensor:
    """The model's most likely first pose for both arms, :math:`(A=2, J)`.

    The first frame of the primitive most likely to start a sequence: what a user
    without an initialisation would start the tracker at.
    """
    k = int(torch.argmax(model.initial))
    first = model.primitives[k].mean[0].detach().to(torch.float32)
    return first.expand(2, -1).clone()


def evaluate_case(
    model: MotionModel,
    truth: torch.Tensor,
    body: ArmBody,
    cfg: InitEvalConfig,
    generator: torch.Generator,
    *,
    seed: int = 0,
) -> dict[str, Any]:
    """One clip: render off-framing, initialise, track; the row of the study.

    Args:
        model: the motion model.
        truth: true joint angles of the clip, radians :math:`(T, A=2, J)`.
        body: the body model (renderer and tracker).
        cfg: the study's settings.
        generator: draws the camera.
        seed: the render's and tracker's seed.

    Returns:
        a dict: the camera drawn and found, first-frame errors (% arm) of elbows and
        wrists for ``auto`` and ``baseline``, the score, the time, and per tracked
        method the mean error and the share of lost frames (error above
        ``LOST_FRACTION`` of the arm, :func:`torchballet.evaluate.metrics.lost_frames`).
    """
    from torchballet.initialize import initialize
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.render.video import render_video
    from torchballet.track import Tracker

    truth = truth[: cfg.frames].to(torch.float32)
    cam, rel, (dx, dy) = perturbed_camera(body, cfg, generator)
    frames = render_video(truth, body, cam, height=cfg.height, width=cfg.width, seed=seed,
                          style=cfg.style)
    truth_kp = keypoints_2d(truth, body, cam)
    arm_px = arm_length_px(body, cam)
    t0 = time.perf_counter()
    init = initialize(frames[0], model, body, config=cfg.init)
    init_s = time.perf_counter() - t0
    default = Camera.fit_to_image(body, cfg.height, cfg.width)
    base_pose = baseline_pose(model)
    starts = {
        "auto": (init.angles, init.camera),
        "baseline": (base_pose, default),
        "oracle": (truth[0], cam),
    }
    row: dict[str, Any] = {
        "frames": int(truth.shape[0]),
        "scale_rel": round(rel, 3),
        "shift_px": [round(dx, 1), round(dy, 1)],
        "found_scale_rel": round(init.camera.scale / default.scale, 3),
        "found_center_err_px": [round(init.camera.center[0] - cam.center[0], 1),
                                round(init.camera.center[1] - cam.center[1], 1)],
        "score": round(init.score, 3),
        "low_score": init.low_score,
        "init_s": round(init_s, 1),
    }
    for name in ("auto", "baseline"):
        angles, camera = starts[name]
        pred = keypoints_2d(angles, body, camera)
        err = keypoint_error_pct(pred, truth_kp[0], arm_px)
        mean = keypoint_errors(pred[None], truth_kp[:1])[0]
        row[f"{name}_first_pct"] = round(100 * float(mean) / arm_px, 2)
        row[f"{name}_first_max_pct"] = round(float(err.max()), 2)
    if cfg.track:
        for name in cfg.methods:
            angles, camera = starts[name]
            tracker = Tracker(model, ImageLikelihood(body, camera), n_particles=cfg.particles,
                              seed=seed)
            res = tracker.track(frames, angles, progress=False)
            err = keypoint_errors(keypoints_2d(res.angles[0], body, camera), truth_kp)  # (T,)
            row[f"{name}_track_pct"] = round(100 * float(err.mean()) / arm_px, 2)
            row[f"{name}_lost_pct"] = round(100 * lost_share(err, arm_px), 1)
    return row


def evaluate_init(
    model: MotionModel,
    clips: Sequence[torch.Tensor],
    cfg: InitEvalConfig | None = None,
    *,
    body: ArmBody | None = None,
    seed: int = 0,
    names: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate initialisation on each clip (one drawn camera per clip).

    Args:
        model: the motion model.
        clips: true joint angles per clip, each :math:`(T, A=2, J)`.
        cfg: the study's settings.
        body: the body model; adult defaults when ``None``.
        seed: seeds the camera draws (one generator for the run) and each case.
        names: a label per clip.

    Returns:
        one row per clip (see :func:`evaluate_case`), with ``"clip"`` and ``"case"``.
    """
    cfg = cfg or InitEvalConfig()
    body = body or ArmBody()
    gen = torch.Generator().manual_seed(seed)
    rows = []
    for i, truth in enumerate(clips):
        row = {"case": i, "clip": names[i] if names is not None else str(i)}
        row.update(evaluate_case(model, truth, body, cfg, gen, seed=seed + i))
        rows.append(row)
    return rows


def summarise(rows: Sequence[dict[str, Any]], cfg: InitEvalConfig | None = None) -> dict[str, Any]:
    """Means, medians and target hit rates over the rows of :func:`evaluate_init`."""
    cfg = cfg or InitEvalConfig()
    out: dict[str, Any] = {"cases": len(rows)}
    if not rows:
        return out

    def stats(key: str) -> dict[str, float]:
        vals = torch.tensor([float(r[key]) for r in rows if key in r])
        return {"mean": round(float(vals.mean()), 2), "median": round(float(vals.median()), 2),
                "max": round(float(vals.max()), 2)}

    for key in sorted({k for r in rows for k in r if k.endswith("_pct") or k == "init_s"}):
        out[key] = stats(key)
    for name in ("auto", "baseline"):
        key = f"{name}_first_max_pct"
        if key in rows[0]:
            hits = [float(r[key]) <= cfg.target_first_pct for r in rows]
            out[f"{name}_first_within_target"] = round(sum(hits) / len(hits), 3)
    for name in cfg.methods:
        key = f"{name}_track_pct"
        if key in rows[0]:
            hits = [float(r[key]) <= cfg.target_track_pct for r in rows]
            out[f"{name}_track_within_target"] = round(sum(hits) / len(hits), 3)
    out["low_score_share"] = round(sum(bool(r["low_score"]) for r in rows) / len(rows), 3)
    out["lost_fraction"] = LOST_FRACTION
    return out
