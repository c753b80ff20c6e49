"""Tracking studies that return plain dicts: worlds x motions x views x presets x seeds.

:func:`world_study` renders every motion in every world (see
:mod:`torchballet.evaluate.worlds`) and view, tracks it with every preset (see
:mod:`torchballet.evaluate.presets`) and tracker seed, and reports, per run, per
video and pooled per preset and world (the tuning world apart from the held-out
ones): the mean elbow/wrist error in % of the arm length, the share of lost frames
(:func:`~torchballet.evaluate.metrics.lost_frames`), the ratio to the baseline
preset's error on the same videos, and how well each confidence signal flags the
lost frames (threshold chosen in the tuning world, applied to the held-out worlds).

Motions: synthetic ballet clips (:func:`synthetic_motions`, a model learned on
other synthetic clips) and real CMU dance (:func:`cmu_motions`, leave-one-trial-out
over subject 05: the model of a trial is learned on the other 05 trials; a trial
of another subject, e.g. 86_01, gets the model of all 05 trials). Learned models
are cached outside the repository (:func:`default_cache_dir`).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from torchballet.body.camera import Camera, keypoints_2d
from torchballet.body.kinematics import ArmBody
from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError, TorchballetError
from torchballet.evaluate.metrics import (
    arm_length_px,
    confidence_roc,
    detection_rates,
    keypoint_errors,
    lost_frames,
    tracking_scores,
)
from torchballet.evaluate.presets import build_tracker, get_preset
from torchballet.evaluate.worlds import TUNING_WORLD, get_world, render_world
from torchballet.learn.model import MotionModel
from torchballet.track import TrackResult

__all__ = [
    "VIEWS",
    "CMU_05_TRIALS",
    "CONFIDENCE_SIGNALS",
    "Motion",
    "default_cache_dir",
    "cached_model",
    "synthetic_motions",
    "cmu_motions",
    "world_study",
    "particle_sweep",
]

#: Camera yaw per view name, radians.
VIEWS: dict[str, float] = {"frontal": 0.0, "45deg": math.pi / 4}
#: The shared subject-05 dance trials (leave-one-trial-out).
CMU_05_TRIALS = ("05_02", "05_03", "05_04", "05_05", "05_06", "05_07", "05_08")

#: A per-frame confidence of one tracked video, higher = more trustworthy:
#: ``(result of B=1 video, n_particles) -> (T,)``, or ``None`` where the run has none.
ConfidenceSignal = Callable[[TrackResult, int], "torch.Tensor | None"]


def _tracker_confidence(res: TrackResult, n_particles: int) -> torch.Tensor | None:
    """``TrackResult.confidence``, the less confident arm per frame."""
    return None if res.confidence is None else res.confidence[0].float().amin(-1)


#: name -> confidence signal: the effective sample size over ``P`` and the tracker's
#: own ``TrackResult.confidence``.
CONFIDENCE_SIGNALS: dict[str, ConfidenceSignal] = {
    "ess": lambda res, p: res.ess[0].float() / p,
    "confidence": _tracker_confidence,
}

Log = Callable[[str], None]


@dataclass(frozen=True)
class Motion:
    """One test motion with the model it is tracked with.

    Attributes:
        name: e.g. ``"synthetic_1000"`` or ``"cmu_05_07"``.
        source: ``"synthetic"`` or ``"cmu"``.
        angles: true joint angles, radians, :math:`(T, A=2, J=4)`.
        model: the motion model learned without this motion.
        train: what the model was learned on.
        labels: per arm the true label of every frame (synthetic only), else ``None``.
    """

    name: str
    source: str
    angles: torch.Tensor
    model: MotionModel
    train: tuple[str, ...]
    labels: tuple[list[str], list[str]] | None = None


def default_cache_dir() -> Path:
    """``~/.cache/torchballet-eval``: learned models of the studies, outside the repo."""
    return Path.home() / ".cache" / "torchballet-eval"


def _learn(clips: Sequence[MotionClip]) -> MotionModel:
    """The model as ``torchballet learn`` makes it: primitives plus free-mode estimates."""
    from torchballet.learn import fit_clips
    from torchballet.learn.free_mode import fit_free_mode

    clips = list(clips)
    return fit_free_mode(fit_clips(clips), clips)


def _learn_code_hash() -> str:
    """A short hash of the learning code, so a cached model never outlives its code."""
    import torchballet.learn as learn

    h = hashlib.sha1()
    for p in sorted(Path(learn.__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:10]


def cached_model(key: str, make: Callable[[], MotionModel], cache: Path | None) -> MotionModel:
    """``make()``, saved under ``cache`` and loaded from there next time.

    Args:
        key: a file-name-safe description of the training data and options.
        make: learns the model.
        cache: the cache folder; ``None`` disables caching.

    Returns:
        the model.
    """
    if cache is None:
        return make()
    path = Path(cache) / f"{key}-{_learn_code_hash()}.pt"
    if path.is_file():
        try:
            return MotionModel.load(path)
        except (TorchballetError, OSError, RuntimeError, KeyError, TypeError, ValueError):
            pass  # a stale or broken file: learn again and overwrite it
    model = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return model


def synthetic_motions(
    seeds: Sequence[int],
    n_frames: int,
    *,
    fps: float = 25.0,
    n_train: int = 10,
    train_seed: int = 0,
    cache: Path | None = None,
) -> list[Motion]:
    """Held-out synthetic ballet clips and the model learned on other synthetic clips.

    Args:
        seeds: per clip, ``synthetic_ballet_clip(seed=1000 + seed)``.
        n_frames: frames per clip ``T``.
        fps: frame rate.
        n_train: training sequences of ``synthetic_ballet(seed=train_seed)``.
        train_seed: seed of the training set.
        cache: model cache folder (``None``: no caching).

    Returns:
        one :class:`Motion` per seed.
    """
    from torchballet.data.synthetic import synthetic_ballet, synthetic_ballet_clip

    model = cached_model(
        f"synthetic-n{n_train}-s{train_seed}-fps{fps:g}",
        lambda: _learn(synthetic_ballet(n_sequences=n_train, fps=fps, seed=train_seed)),
        cache,
    )
    out = []
    for s in seeds:
        clip = synthetic_ballet_clip(n_frames, fps=model.fps, seed=1000 + s)
        out.append(
            Motion(
                f"synthetic_{1000 + s}",
                "synthetic",
                clip.angles,
                model,
                (f"synthetic_ballet(n={n_train}, seed={train_seed})",),
                (clip.labels(0), clip.labels(1)),
            )
        )
    return out


def cmu_motions(
    cmu_dir: str | Path,
    trials: Sequence[str],
    n_frames: int | None,
    *,
    fps: float = 25.0,
    train: Sequence[str] | None = None,
    cache: Path | None = None,
) -> list[Motion]:
    """Real CMU motion: each trial with a model learned without it.

    Args:
        cmu_dir: folder with ``05.asf``, ``05_0*.amc`` (and e.g. ``86.asf``, ``86_01.amc``).
        trials: test trials, e.g. ``["05_07", "86_01"]``.
        n_frames: first frames of each trial kept (``None``: all).
        fps: resampling rate of the 120-fps capture.
        train: the training trials for every test trial; ``None`` is leave-one-trial-out
            over :data:`CMU_05_TRIALS` (a trial of another subject gets all of them).
        cache: model cache folder (``None``: no caching).

    Returns:
        one :class:`Motion` per trial.

    Raises:
        ConfigError: when a trial's files are missing, or a test trial is in ``train``.
    """
    from torchballet import load_amc


    cmu = Path(cmu_dir)

    def load(tid: str) -> MotionClip:
        asf, amc = cmu / f"{tid.split('_')[0]}.asf", cmu / f"{tid}.amc"
        if not (asf.is_file() and amc.is_file()):
            raise ConfigError(f"CMU trial {tid}: {asf} or {amc} not found")
        return load_amc(asf, amc).resample(fps)

    out = []
    for tid in trials:
        ids = tuple(train) if train is not None else tuple(t for t in CMU_05_TRIALS if t != tid)
        if tid in ids:
            raise ConfigError(f"test trial {tid} is also a training trial ({', '.join(ids)})")

        def make(ids: tuple[str, ...] = ids) -> MotionModel:
            return _learn([load(i) for i in ids])

        model = cached_model(f"cmu-{'+'.join(ids)}-fps{fps:g}", make, cache)
        angles = load(tid).angles
        out.append(Motion(f"cmu_{tid}", "cmu", angles[:n_frames], model, ids))
    return out


def _summary(rows: list[dict[str, Any]], errs: list[torch.Tensor], arm: list[float]) -> dict:
    """Pooled scores of several runs (errors in % of each run's own arm length)."""
    pct = torch.cat([100 * e / a for e, a in zip(errs, arm)])
    s = tracking_scores(pct, 100.0)
    run_err = [float(r["mean_error_pct_arm"]) for r in rows]
    return {
        "runs": len(rows),
        "mean_error_pct_arm": round(s["mean_error_pct_arm"], 2),
        "lost_frames_pct": round(s["lost_frames_pct"], 2),
        "runs_with_lost_frames": sum(float(r["lost_frames_pct"]) > 0 for r in rows),
        "error_range_pct_arm": [round(min(run_err), 2), round(max(run_err), 2)],
    }


def world_study(
    motions: Sequence[Motion],
    *,
    worlds: Sequence[str],
    views: Sequence[str] = ("frontal", "45deg"),
    presets: Sequence[str] = ("mixture", "constant_velocity"),
    seeds: Sequence[int] = (0, 1, 2),
    n_particles: int = 256,
    height: int = 240,
    width: int = 320,
    render_seed: int = 0,
    baseline: str | None = "constant_velocity",
    max_false_alarm: float = 0.1,
    default_threshold: float = 0.5,
    signals: dict[str, ConfidenceSignal] | None = None,
    log: Log | None = None,
) -> dict[str, Any]:
    """Track every motion in every world and view with every preset and seed.

    Args:
        motions: the test motions (:func:`synthetic_motions`, :func:`cmu_motions`).
        worlds: names of :data:`~torchballet.evaluate.worlds.WORLDS`.
        views: names of :data:`VIEWS`.
        presets: names of :data:`~torchballet.evaluate.presets.PRESETS`.
        seeds: tracker seeds (one run per seed and video).
        n_particles: ``P``.
        height: ``H``.
        width: ``W``.
        render_seed: seed of every rendering (background, lighting, noise).
        baseline: the preset every error is compared with (must be in ``presets``),
            or ``None``.
        max_false_alarm: false-alarm budget of the confidence operating point.
        default_threshold: confidence threshold used when the tuning world has no lost
            (or no kept) frames to choose one on.
        signals: confidence signals (default :data:`CONFIDENCE_SIGNALS`).
        log: called with one line per run (progress), e.g. ``print`` to stderr.

    Returns:
        a plain dict: ``settings``, ``motions``, ``runs`` (one per run), ``videos``
        (per motion, world, view and preset, over the seeds), ``table`` (per preset
        and world, pooled), ``by_role`` (per preset, source and role: tuning or
        held-out), ``segmentation`` (frame accuracy of the primitive argmax where
        labels exist) and ``confidence`` (per preset and signal).

    Raises:
        ConfigError: unknown world, view or preset, or a baseline not among the presets.
    """
    for w in worlds:
        get_world(w)
    for p in presets:
        get_preset(p)
    bad = [v for v in views if v not in VIEWS]
    if bad:
        raise ConfigError(f"unknown views {bad}; valid views: {', '.join(VIEWS)}")
    if baseline is not None and baseline not in presets:
        raise ConfigError(f"baseline preset {baseline!r} is not among the presets {list(presets)}")
    signals = CONFIDENCE_SIGNALS if signals is None else signals
    body = ArmBody()
    runs: list[dict[str, Any]] = []
    errors: list[torch.Tensor] = []  # per run, (T,) pixels
    arms: list[float] = []
    confs: list[dict[str, torch.Tensor]] = []
    seg_pred: dict[str, list[list[int]]] = {p: [] for p in presets}
    seg_true: dict[str, list[list[str]]] = {p: [] for p in presets}
    for motion in motions:
        for view in views:
            cam = Camera.fit_to_image(body, height, width, yaw=VIEWS[view])
            arm = arm_length_px(body, cam)
            truth_kp = keypoints_2d(motion.angles, body, cam)
            for world in worlds:
                frames = render_world(world, motion.angles, body, cam, height=height,
                                      width=width, seed=render_seed)
                for preset in presets:
                    for seed in seeds:
                        tracker = build_tracker(preset, motion.model, (body, cam), n_particles,
                                                seed)
                        t0 = time.perf_counter()
                        res = tracker.track(frames, motion.angles[0], progress=False)
                        took = time.perf_counter() - t0
                        err = keypoint_errors(keypoints_2d(res.angles[0], body, cam), truth_kp)
                        lost = lost_frames(err, arm)
                        s = tracking_scores(err, arm)
                        first = int(lost.nonzero()[0, 0]) if bool(lost.any()) else None
                        row = {
                            "motion": motion.name, "source": motion.source, "world": world,
                            "view": view, "preset": preset, "seed": seed,
                            "mean_error_px": round(s["mean_error"], 2),
                            "mean_error_pct_arm": round(s["mean_error_pct_arm"], 2),
                            "lost_frames_pct": round(s["lost_frames_pct"], 2),
                            "first_lost_frame": first,
                            "frames_per_s": round(err.shape[0] / took, 1),
                        }
                        runs.append(row)
                        errors.append(err)
                        arms.append(arm)
                        conf = {k: f(res, n_particles) for k, f in signals.items()}
                        confs.append({k: v for k, v in conf.items() if v is not None})
                        if (motion.labels is not None and res.primitive_probs is not None
                                and seed == seeds[0] and view == views[0] and world == worlds[0]):
                            best = res.primitive_probs[0].argmax(-1)  # (T, A)
                            for a in range(2):
                                seg_pred[preset].append(best[:, a].tolist())
                                seg_true[preset].append(motion.labels[a])
                        if log is not None:
                            log(" ".join(f"{k}={v}" for k, v in row.items()))
    return _report(
        motions, runs, errors, arms, confs, seg_pred, seg_true,
        settings={
            "worlds": list(worlds), "views": list(views), "presets": list(presets),
            "seeds": list(seeds), "n_particles": n_particles, "image": [height, width],
            "render_seed": render_seed, "baseline": baseline,
            "tuning_world": TUNING_WORLD,
            "held_out_worlds": [w for w in worlds if w != TUNING_WORLD],
            "max_false_alarm": max_false_alarm,
        },
        default_threshold=default_threshold,
    )


def _report(
    motions: Sequence[Motion],
    runs: list[dict[str, Any]],
    errors: list[torch.Tensor],
    arms: list[float],
    confs: list[dict[str, torch.Tensor]],
    seg_pred: dict[str, list[list[int]]],
    seg_true: dict[str, list[list[str]]],
    *,
    settings: dict[str, Any],
    default_threshold: float,
) -> dict[str, Any]:
    """Pool the runs of :func:`world_study` into its tables."""
    baseline = settings["baseline"]

    def select(**keys: Any) -> list[int]:
        return [
            i for i, r in enumerate(runs)
            if all((r[k] in v) if isinstance(v, (set, list, tuple)) else r[k] == v
                   for k, v in keys.items())
        ]

    def pooled(idx: list[int]) -> dict[str, Any]:
        return _summary([runs[i] for i in idx], [errors[i] for i in idx], [arms[i] for i in idx])

    def with_ratio(entry: dict[str, Any], base: dict[str, Any] | None) -> dict[str, Any]:
        if base is not None and base["mean_error_pct_arm"] > 0:
            entry["ratio_to_baseline"] = round(
                entry["mean_error_pct_arm"] / base["mean_error_pct_arm"], 3
            )
        return entry

    videos = []
    for m, w, v in dict.fromkeys((r["motion"], r["world"], r["view"]) for r in runs):
        base = pooled(select(motion=m, world=w, view=v, preset=baseline)) if baseline else None
        for p in settings["presets"]:
            e = pooled(select(motion=m, world=w, view=v, preset=p))
            videos.append(with_ratio({"motion": m, "world": w, "view": v, "preset": p, **e}, base))
    table = []
    for w in settings["worlds"]:
        role = "tuning" if w == settings["tuning_world"] else "held-out"
        base = pooled(select(world=w, preset=baseline)) if baseline else None
        for p in settings["presets"]:
            e = pooled(select(world=w, preset=p))
            e = with_ratio({"preset": p, "world": w, "role": role, **e}, base)
            ratios = [x["ratio_to_baseline"] for x in videos
                      if x["world"] == w and x["preset"] == p and "ratio_to_baseline" in x]
            if ratios:
                e["worst_video_ratio"] = max(ratios)
            table.append(e)
    by_role = []
    for src in dict.fromkeys(r["source"] for r in runs):
        roles = (("tuning", [settings["tuning_world"]]), ("held-out", settings["held_out_worlds"]))
        for role, ws in roles:
            if not select(source=src, world=ws):
                continue
            base = pooled(select(source=src, world=ws, preset=baseline)) if baseline else None
            for p in settings["presets"]:
                e = pooled(select(source=src, world=ws, preset=p))
                by_role.append(with_ratio({"preset": p, "source": src, "role": role, **e}, base))
    segmentation = {
        p: round(_frame_accuracy(seg_pred[p], seg_true[p]), 3) for p in seg_pred if seg_pred[p]
    }
    return {
        "settings": settings,
        "motions": [
            {"name": m.name, "source": m.source, "frames": int(m.angles.shape[0]),
             "train": list(m.train), "primitives": m.model.n_primitives}
            for m in motions
        ],
        "table": table,
        "by_role": by_role,
        "videos": videos,
        "segmentation_frame_accuracy": segmentation,
        "confidence": _confidence(runs, errors, arms, confs, settings, default_threshold),
        "runs": runs,
    }


def _frame_accuracy(pred: list[list[int]], true: list[list[str]]) -> float:
    from torchballet.evaluate.segmentation import frame_accuracy

    return frame_accuracy(pred, true)


def _confidence(
    runs: list[dict[str, Any]],
    errors: list[torch.Tensor],
    arms: list[float],
    confs: list[dict[str, torch.Tensor]],
    settings: dict[str, Any],
    default_threshold: float,
) -> list[dict[str, Any]]:
    """Per preset and signal: threshold from the tuning world, rates on the held-out ones."""
    out = []
    tuning = settings["tuning_world"]
    budget = settings["max_false_alarm"]
    names = list(dict.fromkeys(k for c in confs for k in c))
    for p in settings["presets"]:
        for name in names:
            if not any(r["preset"] == p and name in c for r, c in zip(runs, confs)):
                continue
            entry: dict[str, Any] = {"preset": p, "signal": name}
            parts = {}
            for role in ("tuning", "held-out"):
                idx = [i for i, r in enumerate(runs) if r["preset"] == p and name in confs[i]
                       and (r["world"] == tuning) == (role == "tuning")]
                if idx:
                    parts[role] = (
                        torch.cat([confs[i][name] for i in idx]),
                        torch.cat([lost_frames(errors[i], arms[i]) for i in idx]),
                    )
            thr, chosen = default_threshold, "default"
            if "tuning" in parts:
                c, y = parts["tuning"]
                roc = confidence_roc(c, y)
                if not math.isnan(roc.auc):
                    thr, chosen = roc.at_false_alarm(budget)["threshold"], "tuning world"
                entry["tuning_auc"] = _r(roc.auc)
            entry["threshold"] = _r(thr)
            entry["threshold_from"] = chosen
            if "held-out" in parts:
                c, y = parts["held-out"]
                roc = confidence_roc(c, y)
                rates = detection_rates(c, y, thr)
                entry.update(
                    held_out_auc=_r(roc.auc),
                    held_out_detection_rate=_r(rates["detection_rate"]),
                    held_out_false_alarm_rate=_r(rates["false_alarm_rate"]),
                    held_out_lost_frames=rates["lost"],
                    held_out_kept_frames=rates["kept"],
                    held_out_best_at_budget={
                        k: _r(v) for k, v in roc.at_false_alarm(budget).items()
                    },
                )
            out.append(entry)
    return out


def _r(x: float, n: int = 3) -> float | None:
    """Rounded, with NaN and infinities as ``None`` (valid JSON)."""
    return round(x, n) if math.isfinite(x) else None


def _first_change(labels: list[str]) -> int:
    """Index of the first frame whose label differs from frame 0's (or the length)."""
    return next((i for i, x in enumerate(labels) if x != labels[0]), len(labels))


def particle_sweep(
    motions: Sequence[Motion],
    counts: Sequence[int],
    *,
    presets: Sequence[str] = ("constant_velocity", "mixture"),
    world: str = TUNING_WORLD,
    view: str = "frontal",
    seed: int = 0,
    height: int = 240,
    width: int = 320,
    log: Log | None = None,
) -> list[dict[str, Any]]:
    """Error and first lost frame per particle count (one world, one view, one seed).

    The paper: constant velocity drifts after the first pose at any particle count;
    each row gives the first lost frame per motion beside the end of the motion's
    first primitive (where labels exist).

    Args:
        motions: the test motions.
        counts: particle counts ``P``.
        presets: presets to sweep.
        world: the world.
        view: the view.
        seed: the tracker seed.
        height: ``H``.
        width: ``W``.
        log: progress callback.

    Returns:
        one row per count and preset.
    """
    ends = [
        min(_first_change(m.labels[0]), _first_change(m.labels[1])) if m.labels else None
        for m in motions
    ]
    rows = []
    for n in counts:
        res = world_study(motions, worlds=[world], views=[view], presets=presets, seeds=[seed],
                          n_particles=n, height=height, width=width, baseline=None, signals={},
                          log=log)
        for t in res["table"]:
            rows.append({
                "particles": n,
                "preset": t["preset"],
                "mean_error_pct_arm": t["mean_error_pct_arm"],
                "lost_frames_pct": t["lost_frames_pct"],
                "first_lost_frame": [r["first_lost_frame"] for r in res["runs"]
                                     if r["preset"] == t["preset"]],
                "first_primitive_end": ends,
            })
    return rows
