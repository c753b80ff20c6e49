"""Labelling new data with primitives: a semi-Markov Viterbi search.

The segmentation minimises, over segmentations of a sequence into primitives
with durations inside each primitive's bounds, the sum of each segment's
squared residual to its primitive's time-warped mean trajectory divided by
``2 * noise_var``, plus ``segment_penalty`` per segment, minus the log initial
and transition probabilities.  :meth:`torchballet.learn.model.MotionModel.segment`
calls :func:`segment_sequence` with the model's tensors.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite, check_shape
from torchballet._warp import time_warp
from torchballet.errors import ValueRangeError

__all__ = ["segment_sequence"]


def segment_sequence(
    sequence: object,
    means: Sequence[torch.Tensor],
    duration_bounds: Sequence[tuple[int, int]],
    transitions: torch.Tensor,
    initial: torch.Tensor,
    *,
    noise_var: float,
    segment_penalty: float,
    max_durations: int = 24,
) -> list[tuple[int, int, int]]:
    """Segment one sequence into primitives by a semi-Markov Viterbi search.

    Args:
        sequence: joint angles of one arm, array-like of shape :math:`(T, J)`.
        means: per primitive its mean trajectory, shape :math:`(L_k, J)`.
        duration_bounds: per primitive the shortest and longest duration (frames).
        transitions: row-stochastic :math:`(K, K)`.
        initial: start probabilities :math:`(K,)`.
        noise_var: variance scale of the residual (radians^2).
        segment_penalty: cost per segment (nats).
        max_durations: at most this many candidate durations per primitive
            (spread evenly over its bounds).

    Returns:
        ``(start, end, k)`` segments covering ``[0, T)``, ``end`` exclusive.

    Raises:
        ShapeError: when ``sequence`` is not ``(T, J)`` with the means' ``J``.
        ValueRangeError: on NaN/inf, or when ``T`` is shorter than every primitive.
    """
    n_joints = int(means[0].shape[-1])
    x = as_float_tensor(sequence, "sequence").to(torch.float64)
    check_shape(x, ("T", n_joints), "sequence")
    check_finite(x, "sequence", frame_dim=0)
    t_len = int(x.shape[0])
    k_n = len(means)
    durs, templates = [], []
    for mean, (lo, hi) in zip(means, duration_bounds):
        d = torch.unique(torch.linspace(lo, hi, max_durations).round().long())
        durs.append(d)
        m = mean.to(torch.float64)
        for di in d.tolist():
            templates.append(time_warp(m, di))
    nd = max(int(d.numel()) for d in durs)
    dur = torch.zeros(k_n, nd, dtype=torch.long)
    dvalid = torch.zeros(k_n, nd, dtype=torch.bool)
    for k, d in enumerate(durs):
        dur[k, : d.numel()] = d
        dvalid[k, : d.numel()] = True
    dmax = int(dur.max())
    # residual of every template at every start: ||x||^2 - 2 <x, m> + ||m||^2
    bank = torch.zeros(len(templates), n_joints, dmax, dtype=torch.float64)
    m2 = torch.zeros(len(templates), dtype=torch.float64)
    for q, tpl in enumerate(templates):  # one template per (primitive, duration)
        bank[q, :, : tpl.shape[0]] = tpl.T
        m2[q] = tpl.square().sum()
    xp = torch.cat([x, torch.zeros(dmax, n_joints, dtype=torch.float64)]).T.unsqueeze(0)
    cross = torch.nn.functional.conv1d(xp, bank)[0, :, :t_len]  # (Q, T) starts 0..T-1
    c2 = torch.cat([torch.zeros(1, dtype=torch.float64), x.square().sum(1).cumsum(0)])
    flat_d = dur[dvalid]  # (Q,) in template order
    s_idx = torch.arange(t_len)
    e_idx = (s_idx.view(1, -1) + flat_d.view(-1, 1)).clamp(max=t_len)
    x2 = c2[e_idx] - c2[s_idx].view(1, -1)
    res = (x2 - 2 * cross + m2.view(-1, 1)).clamp(min=0)
    res = torch.where(s_idx.view(1, -1) + flat_d.view(-1, 1) <= t_len, res, torch.inf)
    cost_q = res / (2 * noise_var) + segment_penalty
    cost = torch.full((k_n, nd, t_len), float("inf"), dtype=torch.float64)
    cost[dvalid] = cost_q
    with np.errstate(divide="ignore"):
        log_t = np.log(transitions.to(torch.float64).numpy())
        log_0 = np.log(initial.to(torch.float64).numpy())
    cost_np, dur_np, dval_np = cost.numpy(), dur.numpy(), dvalid.numpy()
    inf = np.inf
    delta = np.full((t_len + 1, k_n), inf)
    arg_d = np.zeros((t_len + 1, k_n), dtype=np.int64)
    best_in = np.full((t_len + 1, k_n), inf)
    arg_prev = np.full((t_len + 1, k_n), -1, dtype=np.int64)
    best_in[0] = -log_0
    kk = np.arange(k_n)[:, None]
    for e in range(1, t_len + 1):  # Viterbi over frames
        s = e - dur_np
        ok = dval_np & (s >= 0)
        sc = np.where(ok, s, 0)
        cand = np.where(ok, best_in[sc, kk] + cost_np[kk, np.arange(nd)[None, :], sc], inf)
        arg_d[e] = cand.argmin(1)
        delta[e] = cand[np.arange(k_n), arg_d[e]]
        if e < t_len:
            tot = delta[e][:, None] - log_t  # (K_prev, K)
            arg_prev[e] = tot.argmin(0)
            best_in[e] = tot[arg_prev[e], np.arange(k_n)]
    if not np.isfinite(delta[t_len]).any():
        shortest = min(int(d.min()) for d in durs)
        raise ValueRangeError(
            f"sequence of {t_len} frames cannot be segmented: the shortest primitive lasts "
            f"{shortest} frames"
        )
    out: list[tuple[int, int, int]] = []
    e, k = t_len, int(delta[t_len].argmin())
    while e > 0:
        s0 = e - int(dur_np[k, arg_d[e, k]])
        out.append((s0, e, k))
        k_prev = int(arg_prev[s0, k]) if s0 > 0 else -1
        e, k = s0, k_prev
    out.reverse()
    return out
