"""The tuning data of the behaviour level and its studies.

:func:`ballet_behaviour_clips` joins stretches of synthetic ballet danced in changing
styles (:data:`BALLET_STYLES`), with the behaviour labels ``synthetic_ballet`` itself
lacks; :func:`eval_ballet_behaviours` runs the behaviour level on them (each clip
learned from itself) with ruptures in the same run; :func:`behaviour_sweep` compares
settings. CMU 86_01 and the exercise family
(:mod:`torchballet.evaluate.segmentation`) are held out. Re-exported by
:mod:`torchballet.evaluate.learning`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from torchballet.data import LabeledClip
from torchballet.data.synthetic import STANDARD_POSES, SyntheticBalletConfig, synthetic_ballet
from torchballet.evaluate.segmentation import (
    _peers,
    boundaries_of,
    boundary_scores,
    frame_accuracy,
    frame_labels,
    pool_scores,
)
from torchballet.learn import fit_clips
from torchballet.learn.behaviours import BehaviourConfig

__all__ = [
    "BALLET_STYLES",
    "BEHAVIOUR_CONFIGS",
    "BehaviourClip",
    "ballet_behaviour_clips",
    "behaviour_sweep",
    "eval_ballet_behaviours",
]


# ------------------------------------------------- tuning data of the behaviour level
#: Behaviour-level settings compared in the studies: the defaults, and the
#: previous defaults (shuffle-calibrated penalty on pose and primitive occupancy).
BEHAVIOUR_CONFIGS: dict[str, BehaviourConfig] = {
    "default": BehaviourConfig(),
    "previous": BehaviourConfig(
        context_s=0.1,
        features=("pose", "primitives"),
        calibration="shuffle",
        block_s=1.0,
    ),
}

#: The styles of :func:`ballet_behaviour_clips`: one synthetic ballet dancer
#: (:class:`~torchballet.data.synthetic.SyntheticBalletConfig` fields) per
#: behaviour; ``"solo"``: the arm (0 right, 1 left) that dances alone while the
#: other holds the preparatory position; ``"shrink"``: ``(pose, f)``, every angle
#: drawn to ``pose`` by the factor ``f`` (the arms dance small, low around the
#: preparatory position or high around 3rd). They differ in tempo, holds, which
#: arm moves, how the arms go together and where the arms are (every pair in at
#: least one of these); all share the ballet grammar.
BALLET_STYLES: dict[str, dict[str, Any]] = {
    "port_de_bras": {"copy_prob": 1.0},
    "adagio": {
        "move_duration": 2.4,
        "hold_short": (0.5, 1.0),
        "hold_long": (1.0, 2.0),
        "copy_prob": 1.0,
    },
    "allegro": {
        "move_duration": 0.6,
        "speed_variation": 0.15,
        "hold_short": (0.08, 0.2),
        "hold_long": (0.2, 0.4),
        "via_bulge": 0.2,
        "copy_prob": 1.0,
    },
    "canon": {"copy_prob": 0.0},
    "right_solo": {"copy_prob": 1.0, "solo": 0},
    "left_solo": {"copy_prob": 1.0, "solo": 1},
    "demi_bras": {"copy_prob": 1.0, "shrink": ("prep", 0.5)},
    "en_haut": {"copy_prob": 1.0, "shrink": ("3rd", 0.5)},
}


@dataclass
class BehaviourClip:
    """A clip with behaviour labels (the tuning data of the behaviour level).

    Attributes:
        clip: the motion, angles :math:`(T, A, J)`, with per-arm true primitives.
        behaviours: ``(start, end, style)`` covering the clip, end exclusive.
        windows: per behaviour boundary the inclusive frame window ``(lo, hi)`` a
            predicted boundary must fall in.
    """

    clip: LabeledClip
    behaviours: list[tuple[int, int, str]]
    windows: list[tuple[int, int]]


def ballet_behaviour_clips(
    n_clips: int = 8,
    *,
    seed: int = 1000,
    fps: float = 25.0,
    n_behaviours: tuple[int, int] = (4, 5),
    n_moves: tuple[int, int] = (3, 8),
    blend_s: float = 0.5,
    window_s: float = 1.0,
    noise_std: float = 0.01,
) -> list[BehaviourClip]:
    """Synthetic ballet with behaviour labels: stretches danced in different styles.

    Each clip joins a few stretches of :func:`~torchballet.data.synthetic.synthetic_ballet`,
    each in one of :data:`BALLET_STYLES` (never the same style twice in a row; a
    style may come back) and of a few moves, so that a behaviour is moves that keep
    coming back whatever its tempo. A stretch starts in the pose the right arm
    ended the previous one in, and its first ``blend_s`` seconds blend from the
    previous last frame (minimum jerk), so no boundary is a jump. A boundary
    matches within ``+-window_s`` seconds of the join.

    Args:
        n_clips: clips.
        seed: seeds the ``torch.Generator`` of the plan and each stretch's seed.
        fps: frame rate.
        n_behaviours: range ``(low, high)`` of the stretches per clip (inclusive).
        n_moves: range of the moves per stretch (inclusive).
        blend_s: length of the blend into a stretch.
        window_s: half width of a boundary's window.
        noise_std: sensor noise of the stretches (radians).

    Returns:
        ``n_clips`` :class:`BehaviourClip`.

    Example:
        >>> clips = ballet_behaviour_clips(1, n_behaviours=(2, 2))
        >>> clips[0].clip.angles.shape[1:], len(clips[0].windows)
        (torch.Size([2, 4]), 1)
    """
    g = torch.Generator().manual_seed(seed)
    names = list(BALLET_STYLES)

    def draw(lo: int, hi: int) -> int:
        return lo + int(torch.randint(hi - lo + 1, (), generator=g))

    out: list[BehaviourClip] = []
    for ci in range(n_clips):
        parts: list[torch.Tensor] = []
        arm_segs: list[list[tuple[int, int, str]]] = [[], []]
        behs: list[tuple[int, int, str]] = []
        style, pose, t0 = -1, "prep", 0
        for _ in range(draw(*n_behaviours)):
            style = [i for i in range(len(names)) if i != style][draw(0, len(names) - 2)]
            opts = dict(BALLET_STYLES[names[style]])
            solo = opts.pop("solo", None)
            shrink = opts.pop("shrink", None)
            cfg = dataclasses.replace(SyntheticBalletConfig(**opts), start_pose=pose)
            sub = int(torch.randint(2**31 - 1, (), generator=g))
            c = synthetic_ballet(
                1, fps, sub, n_moves=draw(*n_moves), noise_std=noise_std, config=cfg
            )[0]
            x = c.angles.double().clone()
            segs = [list(c.segments[0]), list(c.segments[1])]
            n = int(x.shape[0])
            if shrink is not None:  # the arms dance small, near one pose
                centre = STANDARD_POSES[shrink[0]].double()
                x = centre + shrink[1] * (x - centre)
            if solo is not None:  # the other arm holds the preparatory position
                still = 1 - solo
                x[:, still] = STANDARD_POSES["prep"].double() + noise_std * torch.randn(
                    n, 4, generator=g, dtype=torch.float64
                )
                segs[still] = [(0, n, "hold:prep")]
            if parts:
                m = min(n, max(1, round(blend_s * fps)))
                tau = torch.arange(1, m + 1, dtype=torch.float64) / (m + 1)
                s = (tau**3 * (10 - 15 * tau + 6 * tau**2))[:, None, None]
                x[:m] = (1 - s) * parts[-1][-1] + s * x[:m]
            parts.append(x)
            for a in range(2):
                arm_segs[a].extend((s0 + t0, e0 + t0, lab) for s0, e0, lab in segs[a])
            behs.append((t0, t0 + n, names[style]))
            pose = segs[0][-1][2].split(":")[-1]
            t0 += n
        windows = _transition_windows(behs, arm_segs, round(window_s * fps), t0)
        clip = LabeledClip(
            angles=torch.cat(parts).float(),
            fps=float(fps),
            name=f"ballet_behaviours_s{seed}_{ci:03d}",
            segments=arm_segs,
        )
        out.append(BehaviourClip(clip=clip, behaviours=behs, windows=windows))
    return out


def _transition_windows(
    behaviours: list[tuple[int, int, str]],
    arm_segments: list[list[tuple[int, int, str]]],
    half: int,
    n_frames: int,
) -> list[tuple[int, int]]:
    """Per boundary the frames where neither style shows: the holds around the join.

    From the start of the last hold of every dancing arm before the join to the end
    of the first hold of every dancing arm after it (an arm dances a stretch when
    it has more than one segment there), and at least ``+-half`` frames.
    """
    out = []
    for (s0, e0, _), (s1, e1, _) in zip(behaviours, behaviours[1:]):
        lo, hi = e0 - half, s1 + half
        for a_segs in arm_segments:
            before = [seg for seg in a_segs if s0 <= seg[0] < e0]
            after = [seg for seg in a_segs if s1 <= seg[0] < e1]
            if len(before) > 1:
                lo = min(lo, before[-1][0])
            if len(after) > 1:
                hi = max(hi, after[0][1])
        out.append((max(0, lo), min(n_frames - 1, hi)))
    return out


def eval_ballet_behaviours(
    seed: int = 1000,
    n_clips: int = 8,
    *,
    fps: float = 25.0,
    options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The behaviour level on its tuning data, with the peers in the same run.

    Every clip of :func:`ballet_behaviour_clips` is learned from itself
    (``fit_clips([clip])``, as CMU 86_01 is); its ``model.behaviour_segments[0]``
    are scored against the styles: boundary P/R/F1 (one to one, inside the
    transition windows) pooled over the clips, and frame accuracy after
    Hungarian matching per clip (weighted by frames). ruptures (Pelt rbf penalty
    10, KernelCPD told the true count) runs on the sin and cos of the same angles.

    Args:
        seed: seed of :func:`ballet_behaviour_clips`.
        n_clips: clips.
        fps: frame rate.
        options: :func:`~torchballet.learn.fit_clips` options.

    Returns:
        A plain dict of scores, counts and times.
    """
    clips = ballet_behaviour_clips(n_clips, seed=seed, fps=fps)
    scores, peers, acc, counts, fit_s = [], [], [], [], 0.0
    frames = [bc.clip.n_frames for bc in clips]
    for bc in clips:
        t0 = time.perf_counter()
        model = fit_clips([bc.clip], **(options or {}))
        fit_s += time.perf_counter() - t0
        segs = model.behaviour_segments[0]
        true_b = boundaries_of(bc.behaviours)
        truth = frame_labels(bc.behaviours, bc.clip.n_frames)
        scores.append(boundary_scores(boundaries_of(segs), true_b, windows=bc.windows))
        acc.append(frame_accuracy([frame_labels(segs, bc.clip.n_frames)], [truth]))
        counts.append(len(segs))
        peers.append(_peers(bc.clip.angles, len(true_b), bc.windows, true_b, None, truth))
    out: dict[str, Any] = {
        "seed": seed,
        "clips": n_clips,
        "fps": fps,
        "frames": int(sum(frames)),
        "fit_s": fit_s,
        "behaviours": pool_scores(scores),
        "behaviour_counts": counts,
        "true_behaviour_counts": [len(bc.behaviours) for bc in clips],
    }
    out["behaviours"]["frame_accuracy"] = float(np.average(acc, weights=frames))
    for name in peers[0]:
        out[name] = pool_scores([p[name] for p in peers])
        out[name]["frame_accuracy"] = float(
            np.average([p[name]["frame_accuracy"] for p in peers], weights=frames)
        )
    return out


def behaviour_sweep(
    settings: dict[str, dict[str, Any]],
    *,
    seeds: tuple[int, ...] = (1000, 1001, 1002, 1003),
    n_clips: int = 8,
    fps: float = 25.0,
    stationary_seeds: tuple[int, ...] = (1000, 1001),
) -> dict[str, Any]:
    """Behaviour-level settings compared on the tuning data, the primitives learned once.

    Every clip of :func:`ballet_behaviour_clips` is learned from itself with
    ``behaviours=False``; then each setting (``BehaviourConfig`` fields over the
    defaults) runs :func:`~torchballet.learn.behaviours.find_behaviours` on it,
    as ``fit_clips`` would. Also per setting: on stationary synthetic ballet
    (``synthetic_ballet(10, seed)``, learned together, one style per clip) how
    many clips stay one behaviour.

    Args:
        settings: name -> ``BehaviourConfig`` keyword arguments.
        seeds: seeds of :func:`ballet_behaviour_clips`.
        n_clips: clips per seed.
        fps: frame rate.
        stationary_seeds: seeds of the stationary synthetic ballet.

    Returns:
        A plain dict: per setting pooled boundary scores, frame accuracy (per clip,
        weighted by frames), boundaries found, stationary clips left whole.
    """
    from torchballet.learn.behaviours import find_behaviours

    cases: list[tuple[torch.Tensor, list, int, BehaviourClip | None]] = []
    for seed in seeds:
        for styled in ballet_behaviour_clips(n_clips, seed=seed, fps=fps):
            m = fit_clips([styled.clip], behaviours=False)
            cases.append((styled.clip.angles, m.segments[:2], m.n_primitives, styled))
    for seed in stationary_seeds:
        clips = synthetic_ballet(10, fps=fps, seed=seed)
        m = fit_clips(clips, behaviours=False)
        for i, c in enumerate(clips):
            cases.append((c.angles, m.segments[2 * i : 2 * i + 2], m.n_primitives, None))
    out: dict[str, Any] = {"seeds": list(seeds), "stationary_seeds": list(stationary_seeds)}
    for name, kw in settings.items():
        cfg = BehaviourConfig(**kw)
        scores, acc, frames, whole, n_stat, t_s = [], [], [], 0, 0, 0.0
        for angles, segs, k, bc in cases:
            t0 = time.perf_counter()
            res = find_behaviours(angles, segs, k, fps, config=cfg)
            t_s += time.perf_counter() - t0
            if bc is None:
                n_stat += 1
                whole += len(res.segments) == 1
                continue
            t_n = bc.clip.n_frames
            scores.append(
                boundary_scores(
                    boundaries_of(res.segments), boundaries_of(bc.behaviours), windows=bc.windows
                )
            )
            truth = frame_labels(bc.behaviours, t_n)
            acc.append(frame_accuracy([frame_labels(res.segments, t_n)], [truth]))
            frames.append(t_n)
        out[name] = {
            "settings": kw,
            "behaviours": pool_scores(scores),
            "frame_accuracy": float(np.average(acc, weights=frames)),
            "stationary_whole": whole,
            "stationary_clips": n_stat,
            "find_behaviours_s": t_s,
        }
    return out
