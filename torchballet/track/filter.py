"""A generic batched CONDENSATION step over ``(B, P)`` particles.

``B`` independent videos times ``P`` particles move in one tensor pass:
predict (the dynamics), weight (the measurement model's log-likelihood), normalise by
``logsumexp``, and resample the rows whose effective sample size fell too low
(Isard and Blake's CONDENSATION; the paper's section 4).

Rows whose log-likelihoods are all ``-inf`` (or NaN, read as ``-inf``) are
*degenerate*: they keep their previous weights, are flagged in the result, add
nothing to the log-evidence, and the filter goes on from the predicted particles,
so no NaN ever propagates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

import torch

from torchballet.track.generators import Generators
from torchballet.track.resampling import (
    Resampler,
    ess_of_normalized,
    normalize_log_weights,
    resample_if_needed,
)

__all__ = ["StepResult", "gather_particles", "reweight", "condensation_step"]

S = TypeVar("S", bound=tuple)  # a NamedTuple of tensors with leading dims (B, P)


class StepResult(NamedTuple):
    """One filter step.

    Attributes:
        state: the weighted particles (after predict, before resampling).
        log_weights: their normalised posterior log-weights :math:`(B, P)`.
        next_state: the particles to predict from next (resampled rows gathered).
        next_log_weights: their log-weights :math:`(B, P)` (uniform where resampled).
        log_evidence: this frame's ``log p(z_t | z_{<t})`` :math:`(B,)`, 0 where degenerate.
        ess: effective sample size of ``log_weights`` :math:`(B,)`.
        degenerate: rows where every likelihood was ``-inf``/NaN :math:`(B,)` bool.
        resampled: rows that were resampled :math:`(B,)` bool.
        ancestors: ancestor index of each particle of ``next_state`` in ``state``,
            long, shaped like ``log_weights`` (identity where not resampled).
    """

    state: Any
    log_weights: torch.Tensor
    next_state: Any
    next_log_weights: torch.Tensor
    log_evidence: torch.Tensor
    ess: torch.Tensor
    degenerate: torch.Tensor
    resampled: torch.Tensor
    ancestors: torch.Tensor


def gather_particles(state: S, indices: torch.Tensor) -> S:
    """Select particles by ancestor index in every field of a particle state.

    ``indices`` covers the leading dims of each field, :math:`(B, P)` (whole
    particles) or :math:`(B, P, A)` (each arm on its own), and is broadcast over the
    rest; ``None`` fields stay ``None``.

    Args:
        state: a NamedTuple of tensors, each with leading dims :math:`(B, P, ...)`.
        indices: ancestor indices :math:`(B, P)` or :math:`(B, P, A)`.

    Returns:
        the state with ``field[b, i, a] = old_field[b, indices[b, i, a], a]``.
    """
    n = indices.dim()
    out: list[Any] = []
    for t in state:
        if t is None:  # an optional field that is not set
            out.append(None)
            continue
        idx = indices.reshape(*indices.shape, *([1] * (t.dim() - n)))
        out.append(torch.gather(t, 1, idx.expand(*indices.shape, *t.shape[n:])))
    return type(state)(*out)


def reweight(
    log_weights: torch.Tensor, log_likelihood: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Multiply weights by likelihoods in log space and normalise, guarding dead rows.

    Args:
        log_weights: prior log-weights with shape :math:`(B, P)`.
        log_likelihood: log-likelihoods with shape :math:`(B, P)`; NaN and ``+inf``
            are read as ``-inf`` (an invalid score is no evidence for a particle).

    Returns:
        ``(log_weights, log_evidence, degenerate)``: normalised posterior log-weights
        :math:`(B, P)`, the frame's log-evidence :math:`(B,)` (0 in degenerate rows),
        and the bool mask :math:`(B,)` of rows where no particle had a finite score;
        those keep the (normalised) prior weights.
    """
    prior = normalize_log_weights(log_weights)
    ll = torch.nan_to_num(
        log_likelihood.to(prior.dtype), nan=-math.inf, posinf=-math.inf, neginf=-math.inf
    )
    joint = prior + ll
    lse = torch.logsumexp(joint, dim=-1)
    degenerate = ~torch.isfinite(lse)
    safe = torch.where(degenerate, torch.zeros_like(lse), lse)
    post = torch.where(degenerate.unsqueeze(1), prior, joint - safe.unsqueeze(1))
    return post, safe, degenerate


def condensation_step(
    state: S,
    log_weights: torch.Tensor,
    *,
    log_likelihood: Callable[[S], torch.Tensor],
    predict: Callable[[S], S] | None = None,
    resampler: str | Resampler = "systematic",
    ess_threshold: float = 0.5,
    generator: Generators = None,
) -> StepResult:
    """One batched CONDENSATION step: predict, weight, normalise, resample.

    With log-weights :math:`(B, P)` whole particles are weighted. With :math:`(B, P, A)`
    each arm has its own weight: when the likelihood factorises over the arms
    (``log p(z | x) = sum_a l_a(x_a)``) and so do the dynamics, the arms are
    independent filters that share the frames, each weighted by its own term and
    resampled on its own, so ``P`` particles per arm cover ``P^2`` joint poses.

    Args:
        state: particles, a NamedTuple of tensors with leading dims :math:`(B, P)`
            (or :math:`(B, P, A)`).
        log_weights: their log-weights :math:`(B, P)` or :math:`(B, P, A)`.
        log_likelihood: scores a state, returning log values shaped like ``log_weights``.
        predict: the dynamics for one frame; ``None`` skips prediction (first frame).
        resampler: resampling scheme name or function.
        ess_threshold: resample rows (an arm of a video) with ESS below
            ``ess_threshold * P``.
        generator: source of randomness for resampling: one generator, or one per
            video (:mod:`~torchballet.track.generators`; each video's rows are then
            resampled with its own). The caller's closures use their own, usually the
            same ones.

    Returns:
        the :class:`StepResult`; ``ess``, ``degenerate`` and ``resampled`` are
        :math:`(B,)` or :math:`(B, A)`, ``log_evidence`` :math:`(B,)` (summed over arms).
    """
    if predict is not None:
        state = predict(state)
    ll = log_likelihood(state)
    per_arm = log_weights.dim() == 3
    if per_arm:
        b, p, a = log_weights.shape
        # Contiguous rows whatever B: with B = 1 the reshape is a strided view, whose
        # reductions round differently, and a video must get the same numbers alone.
        rows = log_weights.permute(0, 2, 1).contiguous().view(b * a, p)
        ll = ll.permute(0, 2, 1).contiguous().view(b * a, p)
    else:
        rows = log_weights
    post, evidence, degenerate = reweight(rows, ll)
    ess = ess_of_normalized(post)
    idx, next_lw, resampled = resample_if_needed(post, ess_threshold, resampler, generator)
    if not per_arm:
        next_state = gather_particles(state, idx) if bool(resampled.any()) else state
        return StepResult(
            state, post, next_state, next_lw, evidence, ess, degenerate, resampled, idx
        )
    next_state = state
    if bool(resampled.any()):
        next_state = gather_particles(state, idx.reshape(b, a, p).permute(0, 2, 1))

    def back(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(b, a, p).permute(0, 2, 1)

    return StepResult(
        state,
        back(post),
        next_state,
        back(next_lw),
        evidence.reshape(b, a).sum(-1),
        ess.reshape(b, a),
        degenerate.reshape(b, a),
        resampled.reshape(b, a),
        back(idx),
    )
