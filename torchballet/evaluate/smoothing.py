"""Offline smoothing study: filling gaps in and denoising real mocap, against baselines.

Real CMU dance (leave-one-trial-out: each trial's model is learned on the other
subject-05 trials, :func:`~torchballet.evaluate.tracking.cmu_motions`) gets Gaussian
noise on every angle and loses a share of its frames in gaps of a few frames up to a
second (:class:`~torchballet.evaluate.corruption.Condition`). Every method then
estimates all frames from the same corrupted copy, in the same run:

* interpolation across the gaps of the noisy observations: ``hold_last`` (causal),
  ``linear``, ``cubic_spline`` (SciPy's not-a-knot cubic spline through the seen
  frames) and ``smoothing_spline`` (SciPy's cubic smoothing spline, its smoothing
  chosen per joint by generalised cross-validation: a strong generic smoother);
* particle filters with the angle likelihood, online: ``cv_filter`` (constant
  velocity) and ``mixture_filter`` (the learned primitives);
* their offline smoothing by :func:`~torchballet.track.smoother.smooth`:
  ``cv_smoother`` and ``mixture_smoother`` (the Gaussian two-filter smoother's
  angles), ``mixture_smoother_particles`` (the mixture's particles re-weighted by the
  smoother: where the primitives' own paths would bridge a gap).

Errors are the mean elbow and wrist distance in centimetres with the subject's own
skeleton (:func:`~torchballet.evaluate.metrics.joint_errors_cm`, free of the angle
convention), on the missing frames (``gap_cm``) and on the seen ones (``seen_cm``,
beside the raw observations' own error). Settings are chosen on the tuning trials
(:data:`TUNING_TRIALS`, 05_02-05_04) only; the others are held out.

The corruptions are :mod:`torchballet.evaluate.corruption`, the interpolation
baselines :mod:`torchballet.evaluate.gap_fill`; this module runs the study and the
tuning, makes the tables, and re-exports the public names of the other two.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.data.amc import cmu_trial_files
from torchballet.errors import ConfigError
from torchballet.evaluate.corruption import CONDITIONS, Condition, corrupt, gap_mask, hash_seed
from torchballet.evaluate.gap_fill import (
    cubic_spline_fill,
    hold_last,
    linear_fill,
    smoothing_spline_fill,
)
from torchballet.evaluate.metrics import joint_errors_cm
from torchballet.evaluate.tables import markdown_table
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    MixtureConfig,
    MixtureDynamics,
    Tracker,
)
from torchballet.track.rts import rts_smooth
from torchballet.track.smoother import SmootherConfig, smooth

__all__ = [
    "Condition",
    "CONDITIONS",
    "TUNING_TRIALS",
    "HELD_OUT_TRIALS",
    "METHODS",
    "CV_CONFIG",
    "gap_mask",
    "corrupt",
    "hold_last",
    "linear_fill",
    "cubic_spline_fill",
    "smoothing_spline_fill",
    "observation_smoother",
    "smoothing_study",
    "hash_seed",
    "tune_smoother",
    "tune_constant_velocity",
    "smoothing_markdown",
]

#: Trials the settings are chosen on.
TUNING_TRIALS = ("05_02", "05_03", "05_04")
#: Trials reported as results (86_01: another subject, walking and boxing).
HELD_OUT_TRIALS = ("05_05", "05_06", "05_07", "05_08", "86_01")
#: Every method of :func:`smoothing_study`, in table order.
METHODS = (
    "hold_last",
    "linear",
    "cubic_spline",
    "smoothing_spline",
    "cv_filter",
    "cv_smoother",
    "mixture_filter",
    "mixture_smoother",
    "mixture_smoother_particles",
)
#: Constant velocity for real dance (the default's 0.03 rad per frame cannot follow
#: 0.2 rad per frame and loses the arms); chosen on the tuning trials
#: (:func:`tune_constant_velocity`, lowest mean error over all frames).
CV_CONFIG = ConstantVelocityConfig(position_std=0.2, velocity_std=0.05, damping=0.5)

Log = Callable[[str], None]


# --------------------------------------------------------------------------- on observations


def observation_smoother(
    obs: torch.Tensor, noise_std: float, fps: float, config: SmootherConfig
) -> torch.Tensor:
    """The smoother's Gaussian pass run on the observations themselves (for tuning).

    With a Gaussian angle likelihood the pseudo-observations that
    :func:`~torchballet.track.smoother.smooth` recovers from a filter run are the
    observations with precision ``1 / noise_std^2`` (``tests/track/test_smoother.py``
    checks this), so the Gaussian pass can be tuned without running a filter.

    Args:
        obs: :math:`(T, A, J)`, NaN missing.
        noise_std: radians.
        fps: frame rate.
        config: the smoother's settings.

    Returns:
        the smoothed angles :math:`(T, A, J)`.
    """
    t_len, a, j = obs.shape
    x = obs.double().permute(1, 0, 2)  # (A, T, J)
    seen = ~torch.isnan(x)
    prec = seen.double() / noise_std**2
    lam = torch.diag_embed(prec)
    eta = torch.where(seen, x, torch.zeros_like(x)) * prec
    first = x[:, int(torch.nonzero(seen.all(-1).all(0))[0])]
    g = rts_smooth(
        lam,
        eta,
        first,
        dt=1.0 / fps,
        accel_std=config.accel_std,
        init_std=config.init_std,
        init_velocity_std=config.init_velocity_std,
        velocity_damping=config.velocity_damping,
        position_std=config.position_std,
    )
    return g.mean.permute(1, 0, 2).to(torch.float32)


# --------------------------------------------------------------------------- the study


def _errors(est: torch.Tensor, truth: torch.Tensor, miss: torch.Tensor, body: Any) -> dict:
    e = joint_errors_cm(est.float(), truth.float(), body)
    return {"gap_cm": float(e[miss].mean()), "seen_cm": float(e[~miss].mean())}


def _track(
    model: Any,
    dynamics: Any,
    obs: torch.Tensor,
    noise: float,
    n_particles: int,
    seed: int,
    fps: float,
    config: SmootherConfig,
) -> tuple[torch.Tensor, Any]:
    res = Tracker(
        model, AngleLikelihood(noise), n_particles=n_particles, dynamics=dynamics, seed=seed
    ).track(obs, obs[0], progress=False, keep_history=True)
    return res.angles[0], smooth(res, dynamics, fps, config)


def _body(cmu: Path, trial: str) -> Any:
    from torchballet.data import body_from_asf

    return body_from_asf(cmu_trial_files(cmu, trial)[0])


def smoothing_study(
    cmu_dir: str | Path,
    trials: Sequence[str] = TUNING_TRIALS + HELD_OUT_TRIALS,
    conditions: Sequence[Condition] = CONDITIONS,
    *,
    n_particles: int = 256,
    repeats: int = 1,
    max_frames: int | None = 500,
    fps: float = 25.0,
    smoother: SmootherConfig | None = None,
    mixture: MixtureConfig | None = None,
    constant_velocity: ConstantVelocityConfig = CV_CONFIG,
    methods: Sequence[str] = METHODS,
    cache: Path | None = None,
    log: Log | None = None,
) -> dict[str, Any]:
    """Every method on every trial, condition and repeat; per-row and summary errors.

    Args:
        cmu_dir: the CMU samples folder.
        trials: test trials (leave-one-trial-out models).
        conditions: the corruptions.
        n_particles: ``P`` of the particle filters.
        repeats: corruptions per trial and condition (seeds ``0..repeats-1``; the
            tracker seed is the repeat).
        max_frames: first frames kept of each trial (``None``: all).
        fps: the rate the capture is resampled to (the models are learned at it).
        smoother: the smoother's settings (defaults when ``None``).
        mixture: the mixture's settings (``None``: ``MixtureConfig.for_mocap()``,
            which gave the better smoothed particles on the tuning trials).
        constant_velocity: the constant-velocity filter's settings.
        methods: the methods to run (a subset of :data:`METHODS`).
        cache: model cache folder (``None``: learn every model).
        log: progress lines (``None``: silent).

    Returns:
        ``{"settings", "rows", "summary"}``: per trial, condition, repeat and method
        the gap and seen errors (cm) and the raw observations' seen error; per
        condition, role (tuning / held out) and method the mean over trials, with
        the ratios of the gap error to the baselines'.

    Raises:
        ConfigError: for an unknown method or missing data.
    """
    from torchballet.evaluate.tracking import cmu_motions

    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ConfigError(f"unknown methods {unknown}; valid: {', '.join(METHODS)}")
    cfg = smoother or SmootherConfig()
    mix_cfg = mixture or MixtureConfig.for_mocap()
    cmu = Path(cmu_dir)
    motions = cmu_motions(cmu, trials, max_frames, fps=fps, cache=cache)
    rows: list[dict[str, Any]] = []
    for motion in motions:
        trial = motion.name.removeprefix("cmu_")
        role = "tuning" if trial in TUNING_TRIALS else "held-out"
        body = _body(cmu, trial)
        truth = motion.angles
        for ci, cond in enumerate(conditions):
            for rep in range(repeats):
                gen = torch.Generator().manual_seed(hash_seed(trial, ci, rep))
                obs, miss = corrupt(truth, cond, gen)
                noise = math.radians(cond.noise_deg)
                t0 = time.perf_counter()
                est: dict[str, torch.Tensor] = {}
                fills = {
                    "hold_last": hold_last,
                    "linear": linear_fill,
                    "cubic_spline": cubic_spline_fill,
                    "smoothing_spline": smoothing_spline_fill,
                }
                for name, fill in fills.items():
                    if name in methods:
                        est[name] = fill(obs)
                if {"cv_filter", "cv_smoother"} & set(methods):
                    dyn = ConstantVelocityDynamics(constant_velocity)
                    filt, sm = _track(motion.model, dyn, obs, noise, n_particles, rep, fps, cfg)
                    est["cv_filter"], est["cv_smoother"] = filt, sm.angles[0]
                mix_names = {"mixture_filter", "mixture_smoother", "mixture_smoother_particles"}
                if mix_names & set(methods):
                    dyn_m = MixtureDynamics(motion.model, mix_cfg)
                    filt, sm = _track(motion.model, dyn_m, obs, noise, n_particles, rep, fps, cfg)
                    est["mixture_filter"] = filt
                    est["mixture_smoother"] = sm.angles[0]
                    est["mixture_smoother_particles"] = sm.particle_angles[0]
                raw = joint_errors_cm(torch.nan_to_num(obs)[~miss], truth[~miss], body)
                row: dict[str, Any] = {
                    "trial": trial,
                    "role": role,
                    "condition": cond.name,
                    "repeat": rep,
                    "frames": int(truth.shape[0]),
                    "missing_frames": int(miss.sum()),
                    "raw_seen_cm": float(raw.mean()),
                    "seconds": 0.0,
                }
                for name in methods:
                    row[name] = _errors(est[name], truth, miss, body)
                row["seconds"] = round(time.perf_counter() - t0, 1)
                rows.append(row)
                if log is not None:
                    short = " ".join(
                        f"{n}={row[n]['gap_cm']:.1f}/{row[n]['seen_cm']:.1f}" for n in methods
                    )
                    log(f"{trial} {cond.name} r{rep}: raw {row['raw_seen_cm']:.1f} {short}")
    return {
        "settings": {
            "trials": list(trials),
            "conditions": [asdict(c) for c in conditions],
            "n_particles": n_particles,
            "repeats": repeats,
            "max_frames": max_frames,
            "fps": fps,
            "smoother": asdict(cfg),
            "mixture": asdict(mix_cfg),
            "constant_velocity": asdict(constant_velocity),
            "tuning_trials": list(TUNING_TRIALS),
            "methods": list(methods),
        },
        "rows": rows,
        "summary": _summarize(rows, conditions, methods),
    }


def _summarize(
    rows: list[dict[str, Any]], conditions: Sequence[Condition], methods: Sequence[str]
) -> list[dict[str, Any]]:
    """Per condition and role: mean over trials (and repeats) of each method's errors."""
    out = []
    for cond in conditions:
        for role in ("tuning", "held-out"):
            sel = [r for r in rows if r["condition"] == cond.name and r["role"] == role]
            if not sel:
                continue
            trials = sorted({r["trial"] for r in sel})

            def trial_mean(
                key: str, field: str | None, sel: list = sel, trials: list = trials
            ) -> float:
                per = []
                for t in trials:
                    vals = [
                        r[key] if field is None else r[key][field] for r in sel if r["trial"] == t
                    ]
                    per.append(sum(vals) / len(vals))
                return sum(per) / len(per)

            entry: dict[str, Any] = {
                "condition": cond.name,
                "role": role,
                "trials": trials,
                "raw_seen_cm": round(trial_mean("raw_seen_cm", None), 2),
            }
            for m in methods:
                entry[m] = {
                    "gap_cm": round(trial_mean(m, "gap_cm"), 2),
                    "seen_cm": round(trial_mean(m, "seen_cm"), 2),
                }
            if "mixture_smoother" in methods:
                sm = trial_mean("mixture_smoother", "gap_cm")
                entry["smoother_gap_ratio"] = {
                    b: round(sm / trial_mean(b, "gap_cm"), 3)
                    for b in ("hold_last", "linear", "cubic_spline", "smoothing_spline")
                    if b in methods
                }
            out.append(entry)
    return out


# --------------------------------------------------------------------------- tuning


def _refuse_held_out(trials: Sequence[str]) -> None:
    """Raise :class:`ConfigError` when a tuning run asks for a held-out trial."""
    bad = sorted(set(trials) & set(HELD_OUT_TRIALS))
    if bad:
        raise ConfigError(f"tuning on held-out trials {bad} is not allowed")


def tune_smoother(
    cmu_dir: str | Path,
    grid: Sequence[SmootherConfig],
    conditions: Sequence[Condition] = CONDITIONS,
    *,
    trials: Sequence[str] = TUNING_TRIALS,
    repeats: int = 2,
    max_frames: int | None = 500,
    fps: float = 25.0,
    log: Log | None = None,
) -> dict[str, Any]:
    """Mean gap and seen error of each smoother setting on the tuning trials.

    The Gaussian pass runs on the observations (:func:`observation_smoother`),
    which is what it sees from a run with the angle likelihood; no model is needed.

    Args:
        cmu_dir: the CMU samples folder.
        grid: the settings to compare.
        conditions: the corruptions (each trial, condition and repeat as in the study).
        trials: where to tune (refused: any held-out trial).
        repeats: corruptions per trial and condition.
        max_frames: first frames kept of each trial.
        fps: the resampling rate.
        log: progress lines.

    Returns:
        ``{"rows": per setting the mean gap and seen cm over trials x conditions x
        repeats (conditions weighted equally), "best": the setting with the lowest
        mean gap error}``.

    Raises:
        ConfigError: when a held-out trial is asked for.
    """
    from torchballet import load_amc

    _refuse_held_out(trials)
    cmu = Path(cmu_dir)
    data = []
    for trial in trials:
        truth = load_amc(*cmu_trial_files(cmu, trial)).resample(fps).angles[:max_frames]
        body = _body(cmu, trial)
        for ci, cond in enumerate(conditions):
            for rep in range(repeats):
                gen = torch.Generator().manual_seed(hash_seed(trial, ci, rep))
                obs, miss = corrupt(truth, cond, gen)
                data.append((truth, obs, miss, body, math.radians(cond.noise_deg)))
    rows = []
    for cfg in grid:
        gaps, seens = [], []
        for truth, obs, miss, body, noise in data:
            e = _errors(observation_smoother(obs, noise, fps, cfg), truth, miss, body)
            gaps.append(e["gap_cm"])
            seens.append(e["seen_cm"])
        row = {**asdict(cfg), "gap_cm": round(float(np.mean(gaps)), 3)}
        row["seen_cm"] = round(float(np.mean(seens)), 3)
        rows.append(row)
        if log is not None:
            log(str(row))
    best = min(rows, key=lambda r: r["gap_cm"])
    return {"trials": list(trials), "repeats": repeats, "rows": rows, "best": best}


def tune_constant_velocity(
    cmu_dir: str | Path,
    grid: Sequence[ConstantVelocityConfig],
    conditions: Sequence[Condition] = CONDITIONS,
    *,
    trials: Sequence[str] = TUNING_TRIALS,
    n_particles: int = 256,
    max_frames: int | None = 500,
    cache: Path | None = None,
    log: Log | None = None,
) -> dict[str, Any]:
    """The constant-velocity filter's error per setting on the tuning trials.

    Args:
        cmu_dir: the CMU samples folder.
        grid: the settings to compare.
        conditions: the corruptions.
        trials: where to tune (refused: any held-out trial).
        n_particles: ``P``.
        max_frames: first frames kept of each trial.
        cache: model cache folder.
        log: progress lines.

    Returns:
        ``{"rows": per setting the mean error over all frames, the gaps and the seen
        frames (cm), "best": the lowest over all frames}``.

    Raises:
        ConfigError: when a held-out trial is asked for.
    """
    _refuse_held_out(trials)
    rows = []
    for cv in grid:
        res = smoothing_study(
            cmu_dir,
            trials,
            conditions,
            n_particles=n_particles,
            max_frames=max_frames,
            constant_velocity=cv,
            methods=("cv_filter",),
            cache=cache,
        )
        every, gaps, seens = [], [], []
        for r in res["rows"]:
            e, n_miss, n = r["cv_filter"], r["missing_frames"], r["frames"]
            every.append((e["gap_cm"] * n_miss + e["seen_cm"] * (n - n_miss)) / n)
            gaps.append(e["gap_cm"])
            seens.append(e["seen_cm"])
        row = {**asdict(cv), "all_cm": round(float(np.mean(every)), 2)}
        row.update(gap_cm=round(float(np.mean(gaps)), 2), seen_cm=round(float(np.mean(seens)), 2))
        rows.append(row)
        if log is not None:
            log(str(row))
    return {"trials": list(trials), "rows": rows, "best": min(rows, key=lambda r: r["all_cm"])}


# --------------------------------------------------------------------------- tables


def smoothing_markdown(result: dict[str, Any]) -> str:
    """Markdown tables of :func:`smoothing_study`'s result (gap and seen errors)."""
    methods = result["settings"]["methods"]
    lines = []
    for what, field in (("missing", "gap_cm"), ("seen", "seen_cm")):
        rows = []
        for e in result["summary"]:
            r = {"condition": e["condition"], "role": e["role"], "raw": e["raw_seen_cm"]}
            for m in methods:
                r[m] = e[m][field]
            rows.append(r)
        cols = [("condition", "condition"), ("role", "trials")]
        if field == "seen_cm":
            cols.append(("raw", "raw obs"))
        cols += [(m, m) for m in methods]
        lines += [
            f"Mean elbow/wrist error (cm) on the {what} frames, mean over trials:",
            "",
            markdown_table(rows, cols),
            "",
        ]
    ratio_rows = [
        {"condition": e["condition"], "role": e["role"], **e["smoother_gap_ratio"]}
        for e in result["summary"]
        if "smoother_gap_ratio" in e
    ]
    if ratio_rows:
        keys = [k for k in ratio_rows[0] if k not in ("condition", "role")]
        lines += [
            "mixture_smoother gap error as a multiple of each baseline's:",
            "",
            markdown_table(
                ratio_rows,
                [("condition", "condition"), ("role", "trials")] + [(k, f"x {k}") for k in keys],
            ),
            "",
        ]
    return "\n".join(lines)
