"""The options of the learning pipeline: :class:`FitConfig` and their resolution.

:func:`~torchballet.learn.estimator.fit` and
:func:`~torchballet.learn.estimator.fit_clips` take a :class:`FitConfig` and/or
keyword options; :func:`resolve` merges the two, rejecting unknown names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from torchballet.errors import ConfigError
from torchballet.learn.behaviours import BehaviourConfig

__all__ = ["FitConfig", "resolve"]


@dataclass(frozen=True)
class FitConfig:
    """Options of :func:`~torchballet.learn.estimator.fit` (its keyword arguments override these).

    Attributes:
        n_clusters: fuzzy C-means clusters before merging (paper: 30).
        n_symbols: pose symbols after merging (paper: 21).
        min_dwell: shortest symbol run in frames (anti-chatter).
        symbol_refine_iter: FCM iterations from the merged centres (see
            :func:`~torchballet.learn.quantize.symbolize` for the trade-off; ``0``
            keeps the merged resolution).
        screening: screen candidate words in the MDL search.
        static_min_s: a run at a word boundary longer than this (seconds) becomes a
            static primitive (paper: 0.5 s).
        trim_static: trim each static instance to its held core before refining
            (see :func:`~torchballet.learn.instances.initial_segments`).
        group_moves: merge the word instances between two held poses into one move
            primitive named by the poses it connects (see
            :func:`~torchballet.learn.instances.initial_segments`); ``False`` keeps
            every MDL word as its own primitive (the paper's setting, which needs a
            vocabulary whose words are whole moves).
        hold_speed: a symbol run whose smoothed speed drops below this fraction of
            the 95th percentile speed is a (short) hold too; ``0`` disables.
        pose_merge_distance: static primitives with mean poses closer than this
            (radians) are merged into one; ``0`` disables.
        node_limit: search-node cap of the MDL vocabulary search (``None``: none).
        alpha: weight of the total mean-trajectory length in the energy ``E`` (eq. 1).
        beta: weight of the number of segments in ``E`` (radians^2 per segment).
        window: frames a boundary may move per segmental K-means iteration.
        max_iter: segmental K-means iterations at most.
        min_length: shortest segment in frames.
        ridge: pull of each dynamics matrix ``A`` towards ``I``.
        noise_floor: standard deviation added to every noise factor ``B`` (radians).
        static_rho: mean reversion ``A = rho I`` of static primitives.
        smoothing: additive pseudo-count of the transition matrix.
        seed: seed of the FCM initialisation when no generator is given.
        merge: after segmental K-means, merge same-kind primitives while that lowers
            the energy ``E`` of eq. (1), then refine again (repeated until no merge
            is accepted); see :func:`~torchballet.learn.merge.merge_primitives`.
            Counters the over-fragmentation of real mocap (moves seen once).
        merge_alpha: price of one stored mean frame in the merge's ``E``;
            ``None`` takes the description-length price ``J sigma^2 log N`` from the
            data before merging (:func:`~torchballet.learn.merge.mdl_alpha`), no
            free constant.
            ``alpha`` (0.01) would merge only exact duplicates.
        symbol_holds: held poses get symbols of their own (one letter per held
            pose, moves spelt by the moving frames' FCM symbols only; see
            :func:`~torchballet.learn.quantize.symbolize`, holds by ``hold_speed``).
        lexicon_bits: price each lexicon letter of the MDL vocabulary at
            ``log2(alphabet size)`` bits, the code's own unit, instead of 1 (the
            paper's count; see :func:`~torchballet.learn.vocabulary.mdl_vocabulary`).
        readable_names: name each primitive by the poses it connects
            (:func:`~torchballet.learn.naming.primitive_names`: ballet positions when
            the held poses are ballet, otherwise arm directions); ``False`` keeps
            the symbol names (``"move:f->g"``, ``"static:f"``).
        behaviours: :func:`~torchballet.learn.estimator.fit_clips` also finds each
            training clip's behaviours
            (:func:`~torchballet.learn.behaviours.find_behaviours`), stored in
            ``model.behaviour_segments``; :func:`~torchballet.learn.estimator.fit`
            ignores it.
        behaviour_config: options of the behaviour level (``None``: defaults).
    """

    n_clusters: int = 30
    n_symbols: int = 21
    min_dwell: int = 3
    symbol_refine_iter: int = 20
    screening: bool = True
    static_min_s: float = 0.5
    trim_static: bool = True
    group_moves: bool = True
    hold_speed: float = 0.1
    pose_merge_distance: float = 0.3
    node_limit: int | None = 3000
    alpha: float = 0.01
    beta: float = 0.1
    window: int = 4
    max_iter: int = 20
    min_length: int = 3
    ridge: float = 1e-2
    noise_floor: float = 1e-3
    static_rho: float = 0.9
    smoothing: float = 0.1
    seed: int = 0
    merge: bool = True
    merge_alpha: float | None = None
    symbol_holds: bool = False
    lexicon_bits: bool = False
    readable_names: bool = True
    behaviours: bool = True
    behaviour_config: BehaviourConfig | None = None


def resolve(config: FitConfig | None, options: dict[str, Any]) -> FitConfig:
    """``config`` (or the defaults) with the keyword ``options`` applied."""
    names = {f.name for f in dataclasses.fields(FitConfig)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ConfigError(f"unknown fit option(s) {unknown}; valid: {sorted(names)}")
    return dataclasses.replace(config or FitConfig(), **options)
