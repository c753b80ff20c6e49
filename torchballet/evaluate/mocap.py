"""Filtering noisy, gappy CMU mocap with the tracker: a study that returns a plain dict.

A model is learned from CMU subject-05 trials; held-out trials get Gaussian noise on
every joint angle and a share of frames removed (NaN); the tracker with
:class:`~torchballet.likelihood.AngleLikelihood` fills them in. Scores per trial,
over all frames, the seen and the missing ones: the mean elbow/wrist error in cm
(:func:`~torchballet.evaluate.metrics.joint_errors_cm`), the share of lost frames
(error above 15% of the subject's arm length,
:func:`~torchballet.evaluate.metrics.lost_frames` with
:func:`~torchballet.evaluate.metrics.arm_length_cm`) and the joint-angle RMSE,
beside the raw observations (seen frames) and the causal hold-last baseline
(missing frames).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from torchballet.body.kinematics import ArmBody
from torchballet.errors import ConfigError
from torchballet.evaluate.gap_fill import hold_last
from torchballet.evaluate.metrics import arm_length_cm, joint_errors_cm, lost_share
from torchballet.evaluate.presets import build_tracker, get_preset
from torchballet.evaluate.tracking import Log, cached_model

__all__ = ["MOCAP_TRIALS", "MOCAP_TRAIN", "hold_last", "mocap_scores", "mocap_study"]

#: Held-out trial -> role (the mocap preset was chosen on "selection" only).
MOCAP_TRIALS = {"05_07": "selection", "05_08": "held-out", "86_01": "held-out, subject 86"}
#: The training trials of the mocap study.
MOCAP_TRAIN = ("05_02", "05_03", "05_04", "05_05", "05_06")


def mocap_scores(
    est: torch.Tensor, truth: torch.Tensor, frames: torch.Tensor, body: ArmBody
) -> dict[str, float]:
    """Angle RMSE (rad), mean elbow/wrist error (cm) and lost frames (%) over ``frames``.

    The angle residual is wrapped and takes the nearer Euler representation of the
    shoulder, so it measures poses, not branches; the distance is free of any angle
    convention.

    Args:
        est: estimated angles :math:`(T, A, J)`.
        truth: true angles :math:`(T, A, J)`.
        frames: bool :math:`(T,)`, the frames scored.
        body: the subject's skeleton.

    Returns:
        ``rmse``, ``cm``, ``lost_frames_pct``.

    Example:
        >>> truth = torch.zeros(4, 2, 4)
        >>> mocap_scores(truth, truth, torch.ones(4, dtype=torch.bool), ArmBody())
        {'rmse': 0.0, 'cm': 0.0, 'lost_frames_pct': 0.0}
    """
    from torchballet.likelihood.angles import angle_residual

    if not bool(frames.any()):
        return {"rmse": float("nan"), "cm": float("nan"), "lost_frames_pct": float("nan")}
    r = angle_residual(est[frames], truth[frames], euler_alias=True)
    cm = joint_errors_cm(est[frames], truth[frames], body)
    return {
        "rmse": round(float(r.pow(2).mean().sqrt()), 4),
        "cm": round(float(cm.mean()), 2),
        "lost_frames_pct": round(100 * lost_share(cm, arm_length_cm(body)), 2),
    }


def mocap_study(
    cmu_dir: str | Path,
    *,
    trials: Sequence[str] = tuple(MOCAP_TRIALS),
    train: Sequence[str] = MOCAP_TRAIN,
    fps_values: Sequence[float] = (30.0,),
    noise: float = 0.1,
    missing: float = 0.3,
    presets: Sequence[str] = ("mixture", "constant_velocity", "mocap", "random_walk"),
    n_particles: int = 512,
    seed: int = 0,
    max_frames: int | None = None,
    cache: Path | None = None,
    log: Log | None = None,
) -> dict[str, Any]:
    """Fill in noisy, gappy held-out mocap with each preset.

    Args:
        cmu_dir: the CMU folder.
        trials: held-out trials (roles from :data:`MOCAP_TRIALS`).
        train: training trials of subject 05.
        fps_values: resampling rates; one model per rate.
        noise: observation noise std, radians (also the likelihood's).
        missing: share of frames removed.
        presets: tracker presets (names of the registry).
        n_particles: ``P``.
        seed: seeds the noise, the gaps and the trackers.
        max_frames: keep the first frames of each trial only.
        cache: model cache folder (``None``: no caching).
        log: called with one line per trial.

    Returns:
        a plain dict: settings and one row per trial and rate.

    Raises:
        ConfigError: when a file is missing or a preset is unknown.
    """
    from torchballet import load_amc
    from torchballet.data import body_from_asf
    from torchballet.data.amc import cmu_trial_files
    from torchballet.learn import fit_clips
    from torchballet.likelihood.angles import AngleLikelihood

    for p in presets:
        get_preset(p)
    cmu = Path(cmu_dir)
    if not (cmu / "05.asf").is_file():
        raise ConfigError(f"CMU samples not found at {cmu}")
    rows = []
    primitives = {}
    for fps in fps_values:

        def make(fps: float = fps) -> Any:
            return fit_clips([load_amc(cmu / "05.asf", cmu / f"{i}.amc").resample(fps)
                              for i in train])

        model = cached_model(f"cmu-{'+'.join(train)}-fps{fps:g}", make, cache)
        primitives[f"{fps:g}"] = model.n_primitives
        g = torch.Generator().manual_seed(seed)
        for tid in trials:
            asf, amc = cmu_trial_files(cmu, tid)
            body = body_from_asf(asf)
            truth = load_amc(asf, amc).resample(fps).angles[:max_frames]
            obs = truth + noise * torch.randn(truth.shape, generator=g)
            gone = torch.rand(truth.shape[0], generator=g) < missing
            obs[gone] = float("nan")
            seen, every = ~gone, torch.ones_like(gone)
            row: dict[str, Any] = {
                "trial": tid,
                "role": MOCAP_TRIALS.get(tid, "held-out"),
                "fps": fps,
                "frames": int(truth.shape[0]),
                "missing_frames": int(gone.sum()),
                "arm_length_cm": round(arm_length_cm(body), 1),
                "raw_seen": mocap_scores(torch.nan_to_num(obs), truth, seen, body),
                "hold_last_missing": mocap_scores(hold_last(obs, truth[0]), truth, gone, body),
            }
            for name in presets:
                tracker = build_tracker(name, model, AngleLikelihood(noise), n_particles, seed)
                est = tracker.track(obs, truth[0], progress=False).angles[0]
                row[name] = {
                    "all": mocap_scores(est, truth, every, body),
                    "seen": mocap_scores(est, truth, seen, body),
                    "missing": mocap_scores(est, truth, gone, body),
                }
            rows.append(row)
            if log is not None:
                log(f"mocap {tid} {fps:g} fps: {row}")
    return {
        "fps": list(fps_values),
        "noise_rad": noise,
        "missing": missing,
        "train": list(train),
        "primitives": primitives,
        "presets": {p: get_preset(p).description for p in presets},
        "rows": rows,
    }
