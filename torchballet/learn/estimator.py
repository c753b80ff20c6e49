"""Learning the motion model end to end: :func:`fit`, :func:`fit_clips` and an estimator.

The pipeline of the paper's Section 3: fuzzy C-means pose symbols
(:func:`~torchballet.learn.quantize.symbolize`), the MDL vocabulary
(:func:`~torchballet.learn.vocabulary.mdl_vocabulary`), word instances and static
primitives (:func:`~torchballet.learn.instances.initial_segments`), segmental K-means
(:func:`~torchballet.learn.refine.refine_segments`), then per-primitive dynamics,
transitions and durations (:mod:`torchballet.learn.dynamics`).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from sklearn.base import BaseEstimator

from torchballet._checks import check_sequences
from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError, NotFittedError
from torchballet.learn.behaviours import find_behaviours
from torchballet.learn.dynamics import (
    duration_stats,
    fit_linear_dynamics,
    fit_static_dynamics,
    transition_matrix,
)
from torchballet.learn.fit_config import FitConfig
from torchballet.learn.fit_config import resolve as _resolve
from torchballet.learn.instances import initial_segments
from torchballet.learn.merge import mdl_alpha, merge_primitives
from torchballet.learn.model import MotionModel, Primitive, TrainingReport, pad_means
from torchballet.learn.naming import behaviour_namer, primitive_names
from torchballet.learn.quantize import SYMBOLS, symbolize
from torchballet.learn.refine import (
    RefineResult,
    refine_segments,
    resample_segments,
    warped_residuals,
)
from torchballet.learn.vocabulary import Vocabulary, description_length, mdl_vocabulary
from torchballet.learn.vocabulary.description_length import letter_bits_of

__all__ = [
    "FitConfig",
    "fit",
    "fit_clips",
    "MotionModelEstimator",
]


def fit(
    sequences: Sequence[Any],
    fps: float = 25.0,
    *,
    config: FitConfig | None = None,
    generator: torch.Generator | None = None,
    **options: Any,
) -> MotionModel:
    """Learn a :class:`MotionModel` from joint-angle sequences.

    Args:
        sequences: one arm per sequence, each array-like of shape :math:`(T, J)`
            (the two arms of a clip enter as two sequences, the left arm mirrored).
        fps: frame rate of the data.
        config: base options; keyword ``options`` (fields of :class:`FitConfig`)
            override it.
        generator: randomness of the FCM seeding; ``None`` uses ``config.seed``.
        **options: any :class:`FitConfig` field, e.g. ``n_symbols=12``.

    Returns:
        The fitted model; ``model.training.segments`` holds the training segmentation.

    Raises:
        ConfigError: no sequences, an unknown option or an invalid value.
        ShapeError: a sequence is not 2-D or the ``J`` differ.
        ValueRangeError: NaN/inf (names sequence and frame) or a too short sequence.

    Example:
        >>> t = torch.linspace(0, 6.28, 200)
        >>> x = torch.stack([t.sin(), t.cos(), 0 * t, t.sin() ** 2], 1)
        >>> model = fit([x, x], fps=25.0, n_clusters=8, n_symbols=4)
        >>> model.transitions.shape[0] == model.n_primitives
        True
    """
    cfg = _resolve(config, options)
    if not fps > 0:
        raise ConfigError(f"fps must be positive, got {fps}")
    seqs = check_sequences(
        sequences, max(2 * cfg.min_dwell, 2 * cfg.min_length, 4), dtype=torch.float32
    )
    gen = generator if generator is not None else torch.Generator().manual_seed(cfg.seed)

    # Section 3.1-3.2: symbols and the MDL vocabulary.
    sym = symbolize(
        seqs,
        n_clusters=cfg.n_clusters,
        n_symbols=cfg.n_symbols,
        min_dwell=cfg.min_dwell,
        refine_iter=cfg.symbol_refine_iter,
        generator=gen,
        hold_speed=cfg.hold_speed if cfg.symbol_holds else 0.0,
    )
    voc = _vocabulary(sym.sentences, [SYMBOLS[k] for k in sym.hold_symbols], cfg)
    lens = [int(x.shape[0]) for x in seqs]
    init = initial_segments(
        sym.runs,
        sym.sentences,
        voc.parses,
        lens,
        fps,
        static_min_s=cfg.static_min_s,
        sequences=seqs if cfg.trim_static else None,
        group_moves=cfg.group_moves,
        hold_speed=cfg.hold_speed,
        pose_merge_distance=cfg.pose_merge_distance,
    )
    k_n = len(init.names)
    # Section 3.3: segmental K-means in the continuous domain (eq. 1).
    ref = refine_segments(
        seqs,
        init.segments,
        k_n,
        alpha=cfg.alpha,
        beta=cfg.beta,
        window=cfg.window,
        max_iter=cfg.max_iter,
        min_length=cfg.min_length,
        static=[kind == "static" for kind in init.kinds],
    )
    prim_names, prim_kinds = list(init.names), list(init.kinds)
    if cfg.merge:
        ref, prim_names, prim_kinds = _merge_and_refine(seqs, ref, prim_names, prim_kinds, cfg)
        k_n = len(prim_names)
    data = torch.cat([x.to(torch.float64) for x in seqs])
    offsets = np.cumsum([0] + lens[:-1]).tolist()
    starts = torch.tensor([o + s for segs, o in zip(ref.segments, offsets) for s, _, _ in segs])
    durs = torch.tensor([e - s for segs in ref.segments for s, e, _ in segs])
    labels = torch.tensor([k for segs in ref.segments for _, _, k in segs])
    ml = torch.tensor([int(m.shape[0]) for m in ref.means])
    # Section 3.4: dynamics per primitive on length-normalised instances.
    inst, mask = resample_segments(data, starts, durs, ml[labels])
    d_mean, d_std, s_std = duration_stats(durs, labels, ml)
    if cfg.readable_names:
        prim_names = primitive_names(ref.means, prim_kinds)
    prims: list[Primitive] = []
    for k in range(k_n):  # K is a handful
        sel = labels == k
        if prim_kinds[k] == "static":
            dyn = fit_static_dynamics(
                inst[sel], mask[sel], rho=cfg.static_rho, noise_floor=cfg.noise_floor
            )
        else:
            dyn = fit_linear_dynamics(
                inst[sel], mask[sel], ridge=cfg.ridge, noise_floor=cfg.noise_floor
            )
        dk = durs[sel]
        prims.append(
            Primitive(
                name=prim_names[k],
                kind="static" if prim_kinds[k] == "static" else "dynamic",
                mean=ref.means[k].to(torch.float32),
                A=dyn.A.to(torch.float32),
                D=dyn.D.to(torch.float32),
                B=dyn.B.to(torch.float32),
                duration_mean=float(d_mean[k]),
                duration_std=float(d_std[k]),
                speed_std=float(s_std[k]),
                duration_min=max(2, int(0.5 * int(dk.min()))),
                duration_max=int(np.ceil(1.5 * int(dk.max()))),
            )
        )
    trans, init_p = transition_matrix(
        [[k for _, _, k in segs] for segs in ref.segments], k_n, smoothing=cfg.smoothing
    )
    means_pad = pad_means(ref.means, torch.float64)
    res = warped_residuals(data, starts, durs, labels, means_pad, ml)
    noise_var = max(float(res.sum()) / (data.shape[0] * data.shape[1]), 1e-6)
    return MotionModel(
        primitives=prims,
        transitions=trans.to(torch.float32),
        initial=init_p.to(torch.float32),
        fps=float(fps),
        training=TrainingReport(
            segments=ref.segments,
            sentences=list(sym.sentences),
            vocabulary=list(voc.words),
            symbol_centers=sym.centers.to(torch.float32),
            energies=list(ref.energies),
        ),
        noise_var=noise_var,
        segment_penalty=cfg.beta / (2 * noise_var),
    )


def _vocabulary(sentences: list[str], holds: list[str], cfg: FitConfig) -> Vocabulary:
    """The MDL vocabulary; hold letters (if any) are words of their own.

    With hold symbols a held pose is a primitive by definition, so the sentences
    are cut at hold letters and the MDL search runs over the moving stretches
    between them (a word never spans a hold: on repeated cycles it would
    otherwise learn whole cycles, hold included, as one word).
    """
    bits = letter_bits_of(sentences) if cfg.lexicon_bits else 1.0
    if not holds:
        return mdl_vocabulary(
            sentences, screening=cfg.screening, node_limit=cfg.node_limit, letter_bits=bits
        )
    cut = re.compile("([" + re.escape("".join(holds)) + "])")
    parts = [[x for x in cut.split(s) if x] for s in sentences]
    pieces = [x for p in parts for x in p if x not in holds]
    inner = (
        mdl_vocabulary(pieces, screening=cfg.screening, node_limit=cfg.node_limit, letter_bits=bits)
        if pieces
        else None
    )
    it = iter(inner.parses if inner is not None else [])
    parses = [[w for x in p for w in ([x] if x in holds else next(it))] for p in parts]
    words = list(dict.fromkeys(w for p in parses for w in p))
    return Vocabulary(
        words=words,
        parses=parses,
        description_length=description_length(parses, bits),
        nodes=inner.nodes if inner is not None else 0,
        complete=inner.complete if inner is not None else True,
    )


def _merge_and_refine(
    seqs: list[torch.Tensor],
    ref: RefineResult,
    names: list[str],
    kinds: list[str],
    cfg: FitConfig,
    max_rounds: int = 5,
) -> tuple[RefineResult, list[str], list[str]]:
    """Merge primitives by ``E`` (eq. 1) and refine again, until no merge is accepted.

    Each merged primitive keeps the name of its member with the most frames.
    """
    static = [kind == "static" for kind in kinds]
    # the price is measured once, on the most detailed model (see mdl_alpha)
    alpha = (
        mdl_alpha(seqs, ref.segments, len(names), static=static, min_length=cfg.min_length)
        if cfg.merge_alpha is None
        else cfg.merge_alpha
    )
    for _ in range(max_rounds):
        static = [kind == "static" for kind in kinds]
        mr = merge_primitives(
            seqs,
            ref.segments,
            len(names),
            static=static,
            alpha=alpha,
            beta=cfg.beta,
            min_length=cfg.min_length,
        )
        if mr.n_merges == 0:
            break
        names = [names[g[0]] for g in mr.groups]
        kinds = [kinds[g[0]] for g in mr.groups]
        ref = refine_segments(
            seqs,
            mr.segments,
            len(names),
            alpha=cfg.alpha,
            beta=cfg.beta,
            window=cfg.window,
            max_iter=cfg.max_iter,
            min_length=cfg.min_length,
            static=[kind == "static" for kind in kinds],
        )
    return ref, names, kinds


def fit_clips(clips: Sequence[MotionClip], **options: Any) -> MotionModel:
    """Learn from clips: each clip's right and left arm enter as two sequences.

    Args:
        clips: the training clips, angles :math:`(T, A=2, J)`; clips at another
            frame rate than the first are resampled to it.
        **options: passed to :func:`fit` (``config``, ``generator`` or
            :class:`FitConfig` fields).

    Returns:
        The fitted model; ``model.training.segments[2 * i + a]`` is clip ``i``, arm
        ``a``; with ``behaviours`` (default) ``model.behaviour_segments[i]`` is clip
        ``i``'s behaviours, ``(start, end, label)`` at the clip's own frame rate.

    Raises:
        ConfigError: when no clips are given, or an unknown option.

    Example:
        >>> from torchballet.data.synthetic_moves import synthetic_exercises
        >>> clip = synthetic_exercises(1, seed=0, n_exercises=2)[0]
        >>> model = fit_clips([clip], n_clusters=12, n_symbols=8)
        >>> segs = model.behaviour_segments[0]
        >>> segs[0][0], segs[-1][1] == clip.n_frames
        (0, True)
    """
    clips = list(clips)
    if not clips:
        raise ConfigError("no clips given: fit_clips needs at least one MotionClip")
    config = options.pop("config", None)
    generator = options.pop("generator", None)
    cfg = _resolve(config, options)
    fps = float(clips[0].fps)
    same = [cc if abs(cc.fps - fps) < 1e-9 else cc.resample(fps) for cc in clips]
    seqs: list[torch.Tensor] = []
    for cc in same:
        seqs.extend([cc.angles[:, 0], cc.angles[:, 1]])
    model = fit(seqs, fps, config=cfg, generator=generator)
    if not cfg.behaviours:
        return model
    namer = behaviour_namer([p.name for p in model.primitives])
    found = []
    for i, (c, cc) in enumerate(zip(clips, same)):  # one clip at a time
        res = find_behaviours(
            cc.angles,
            model.segments[2 * i : 2 * i + 2],
            model.n_primitives,
            fps,
            config=cfg.behaviour_config,
            namer=namer,
        )
        found.append(_at_rate(res.segments, fps, c.fps, c.n_frames))
    return dataclasses.replace(
        model, training=dataclasses.replace(model.training, behaviour_segments=found)
    )


def _at_rate(
    segments: list[tuple[int, int, str]], fps: float, clip_fps: float, n_frames: int
) -> list[tuple[int, int, str]]:
    """Segments at ``fps`` converted to a clip's own frame rate, covering its frames."""
    scale = clip_fps / fps
    starts = [min(round(s * scale), n_frames) for s, _, _ in segments]
    out = []
    for j, (s, (_, _, lab)) in enumerate(zip(starts, segments)):
        e = n_frames if j == len(starts) - 1 else starts[j + 1]
        if e > s:
            out.append((s, e, lab))
    return out


class MotionModelEstimator(BaseEstimator):  # type: ignore[misc]
    """scikit-learn style wrapper of :func:`fit`.

    Args:
        n_clusters: see :class:`FitConfig`.
        n_symbols: see :class:`FitConfig`.
        min_dwell: see :class:`FitConfig`.
        static_min_s: see :class:`FitConfig`.
        alpha: see :class:`FitConfig`.
        beta: see :class:`FitConfig`.
        window: see :class:`FitConfig`.
        max_iter: see :class:`FitConfig`.
        fps: frame rate of the data passed to :meth:`fit`.
        random_state: seed of the FCM initialisation; ``None`` draws a fresh one.
        merge: see :class:`FitConfig`.

    Attributes:
        model_: the fitted :class:`MotionModel` (after :meth:`fit`).
        n_primitives_: ``K``.
        vocabulary_: the MDL words.
    """

    def __init__(
        self,
        n_clusters: int = 30,
        n_symbols: int = 21,
        min_dwell: int = 3,
        static_min_s: float = 0.5,
        alpha: float = 0.01,
        beta: float = 0.1,
        window: int = 4,
        max_iter: int = 20,
        fps: float = 25.0,
        random_state: int | None = 0,
        merge: bool = True,
    ) -> None:
        self.n_clusters = n_clusters
        self.n_symbols = n_symbols
        self.min_dwell = min_dwell
        self.static_min_s = static_min_s
        self.alpha = alpha
        self.beta = beta
        self.window = window
        self.max_iter = max_iter
        self.fps = fps
        self.random_state = random_state
        self.merge = merge

    def fit(self, X: Sequence[Any], y: Any = None) -> MotionModelEstimator:
        """Fit on ``X``, a list of array-likes of shape ``(n_frames, n_joints)``.

        Args:
            X: the training sequences, each :math:`(T, J)`.
            y: ignored.

        Returns:
            ``self``.
        """
        seed = self.random_state
        if seed is None:
            entropy: Any = np.random.SeedSequence().entropy
            seed = int(entropy) % (2**63)
        self.model_ = fit(
            X,
            self.fps,
            n_clusters=self.n_clusters,
            n_symbols=self.n_symbols,
            min_dwell=self.min_dwell,
            static_min_s=self.static_min_s,
            alpha=self.alpha,
            beta=self.beta,
            window=self.window,
            max_iter=self.max_iter,
            merge=self.merge,
            seed=int(seed),
        )
        self.n_primitives_ = self.model_.n_primitives
        self.vocabulary_ = list(self.model_.vocabulary)
        return self

    def predict(self, X: Sequence[Any]) -> list[list[tuple[int, int, int]]]:
        """Segment each sequence of ``X`` with the fitted model.

        Args:
            X: sequences, each array-like of shape :math:`(T, J)`.

        Returns:
            Per sequence a list of ``(start, end, k)``.

        Raises:
            NotFittedError: before :meth:`fit`.
        """
        if not hasattr(self, "model_"):
            raise NotFittedError("MotionModelEstimator is not fitted: call fit(X) first")
        seqs = check_sequences(X, 1, dtype=torch.float32)
        return [self.model_.segment(x) for x in seqs]
