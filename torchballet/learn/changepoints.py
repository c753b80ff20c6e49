"""Kernel change points: the segmentation machinery of the behaviour level.

Steps 2 to 4 of :func:`torchballet.learn.behaviours.find_behaviours` (see
:mod:`torchballet.learn.behaviours` for the method and why):

* :func:`rbf_gram`: Gaussian kernel with the median heuristic bandwidth;
* :func:`kernel_changepoints`: the exact dynamic programme of kernel change-point
  detection (Harchaoui and Cappe 2007; Arlot, Celisse and Harchaoui, JMLR 2019),
  for every number of segments ``D``;
* :func:`shuffle_penalty`: the penalty constant calibrated on block-shuffled copies;
* :func:`cluster_segments`: Ward clustering of the segments in the kernel's
  feature space.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from torchballet.errors import ConfigError, ShapeError

__all__ = [
    "rbf_gram",
    "kernel_changepoints",
    "longrun_variance",
    "shuffle_penalty",
    "cluster_segments",
]


def rbf_gram(features: torch.Tensor) -> torch.Tensor:
    """Gaussian kernel matrix with the median heuristic bandwidth.

    ``k(s, t) = exp(-||f_s - f_t||^2 / h)`` with ``h`` the median squared distance
    between distinct rows (1 when all rows coincide).

    Args:
        features: shape :math:`(N, F)`.

    Returns:
        float64 Gram matrix of shape :math:`(N, N)`, ones on the diagonal.

    Example:
        >>> rbf_gram(torch.randn(5, 3)).shape
        torch.Size([5, 5])
    """
    f = features.to(torch.float64)
    d2 = torch.cdist(f, f).square()
    n = f.shape[0]
    iu = torch.triu_indices(n, n, 1)
    off = d2[iu[0], iu[1]]
    h = float(off.median()) if off.numel() else 1.0
    return torch.exp(-d2 / (h if h > 1e-12 else 1.0))


def kernel_changepoints(
    gram: torch.Tensor, max_segments: int, min_size: int = 1
) -> tuple[torch.Tensor, list[list[int]]]:
    """Exact kernel change-point detection for every number of segments.

    Dynamic programming over the segment cost
    ``c(s, e) = sum_{s<=t<e} k(t, t) - (1 / (e - s)) sum_{s<=u,t<e} k(u, t)``
    (all ``c(s, e)`` at once from the 2-D cumulative sum of the Gram matrix).

    Args:
        gram: kernel matrix, shape :math:`(N, N)`, symmetric.
        max_segments: the largest ``D``; reduced to ``N // min_size``.
        min_size: shortest segment in steps.

    Returns:
        ``(scatter, boundaries)``: ``scatter[D - 1]`` the least total cost with
        ``D`` segments, float64 of shape :math:`(D_{max},)` (non-increasing);
        ``boundaries[D - 1]`` its ``D - 1`` interior boundaries (step indices,
        increasing).

    Raises:
        ShapeError: ``gram`` is not square.
        ConfigError: ``max_segments`` or ``min_size`` below 1.

    Example:
        >>> f = torch.cat([torch.zeros(10, 1), torch.ones(10, 1)])
        >>> scatter, bounds = kernel_changepoints(rbf_gram(f + 0.01 * torch.randn(20, 1)), 3)
        >>> bounds[1]
        [10]
    """
    if gram.dim() != 2 or gram.shape[0] != gram.shape[1]:
        raise ShapeError(f"gram must be a square (N, N) matrix, got {tuple(gram.shape)}")
    if max_segments < 1 or min_size < 1:
        raise ConfigError(f"max_segments and min_size must be >= 1, got {max_segments}, {min_size}")
    scatter, arg = _kcp(gram.to(torch.float64), max_segments, min_size, with_args=True)
    assert arg is not None
    n = int(gram.shape[0])
    bounds: list[list[int]] = []
    arg_l = arg.tolist()
    for d in range(1, int(scatter.shape[0]) + 1):
        out: list[int] = []
        e = n
        for dd in range(d, 1, -1):
            e = arg_l[dd][e]
            out.append(e)
        bounds.append(sorted(out))
    return scatter, bounds


def _kcp(
    g: torch.Tensor, max_segments: int, min_size: int, *, with_args: bool
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The dynamic programme of :func:`kernel_changepoints` (float64 ``g``)."""
    n = int(g.shape[0])
    d_max = max(1, min(max_segments, n // min_size))
    cum = torch.zeros(n + 1, n + 1, dtype=torch.float64)
    torch.cumsum(g, 0, out=cum[1:, 1:])
    cum[1:, 1:] = cum[1:, 1:].cumsum(1)
    cd = cum.diagonal().clone()
    diag = torch.cat([torch.zeros(1, dtype=torch.float64), g.diagonal().cumsum(0)])
    idx = torch.arange(n + 1, dtype=torch.float64)
    length = idx[None, :] - idx[:, None]  # e - s
    # cost(s, e) = sum of k(t, t) - (block sum) / (e - s), built in place
    cost = cum.mul_(-2.0).add_(cd[None, :]).add_(cd[:, None])
    cost.div_(length.clamp(min=1.0)).neg_().add_(diag[None, :] - diag[:, None])
    cost.masked_fill_(length < min_size, math.inf)
    best = torch.full((d_max + 1, n + 1), math.inf, dtype=torch.float64)
    arg = torch.zeros(d_max + 1, n + 1, dtype=torch.long) if with_args else None
    best[1] = cost[0]
    for d in range(2, d_max + 1):  # a loop over the number of segments
        total = cost + best[d - 1][:, None]
        if arg is not None:
            best[d], arg[d] = total.min(dim=0)
        else:
            best[d] = total.amin(dim=0)
    # numerical safety: more segments never cost more
    return torch.cummin(best[1:, n], dim=0).values, arg


def _log_binom(n: int, k: torch.Tensor) -> torch.Tensor:
    k = k.to(torch.float64)
    return torch.lgamma(torch.tensor(n + 1.0)) - torch.lgamma(k + 1) - torch.lgamma(n - k + 1)


def _shape(d: torch.Tensor, n: int, c1: float, c2: float) -> torch.Tensor:
    return c1 * _log_binom(n - 1, d - 1) + c2 * d.to(torch.float64)


def shuffle_penalty(
    gram: torch.Tensor,
    max_segments: int,
    min_size: int,
    *,
    c1: float = 2.0,
    c2: float = 5.0,
    n_shuffles: int = 5,
    seed: int = 0,
    edges: Sequence[int] | None = None,
    block: int | None = None,
    quantile: float = 1.0,
) -> float:
    """Penalty constant that finds no change point in block-shuffled copies.

    The time steps are cut into blocks of ``block`` steps (shorter than a
    behaviour) and the blocks put in random order: what is inside a block
    (sub-behaviour detail: a move, a cycle) survives, any behaviour-scale
    structure does not. ``C`` is the smallest constant for which the penalised
    criterion ``scatter(D) + C s(D)`` picks ``D = 1`` on every shuffled copy.
    With ``edges`` each segment is shuffled and tested on its own (the null is
    then "stationary inside each segment", free of the contrasts between them).

    Args:
        gram: kernel matrix, shape :math:`(N, N)`.
        max_segments: largest ``D`` tried.
        min_size: shortest segment, in steps.
        c1: weight of the log-binomial term of the penalty shape ``s(D)``.
        c2: weight of its linear term.
        n_shuffles: shuffled copies (the largest constant over them is kept).
        seed: seed of the shuffles' ``torch.Generator``.
        edges: optional segment edges ``0 < ... < N`` (step indices).
        block: block length in steps; ``None`` uses ``min_size``.
        quantile: the constant is this quantile of the per-copy constants (1: the
            largest, every copy stays unsegmented).

    Returns:
        The constant ``C >= 0``.
    """
    n = int(gram.shape[0])
    spans = [(0, n)] if edges is None else list(zip(list(edges)[:-1], list(edges)[1:]))
    gen = torch.Generator().manual_seed(seed)
    gains: list[float] = []
    for lo, hi in spans:  # a few segments
        m = hi - lo
        d_max = min(max_segments, m // min_size)
        if d_max < 2:
            continue
        blk = block or min_size
        n_blocks = math.ceil(m / blk)
        d = torch.arange(1, d_max + 1)
        shape = _shape(d, n, c1, c2)  # the full problem's penalty shape
        sub = gram[lo:hi, lo:hi].to(torch.float64)
        which = torch.arange(m) // blk  # block of each step
        for _ in range(n_shuffles):  # a handful of copies
            rank = torch.randperm(n_blocks, generator=gen)[which]
            perm = torch.argsort(rank * m + torch.arange(m))
            sc, _ = _kcp(sub[perm][:, perm], d_max, min_size, with_args=False)
            k = int(sc.shape[0])
            gain = (sc[0] - sc[1:]) / (shape[1:k] - shape[0])
            if gain.numel():
                gains.append(float(gain.max()))
    if not gains:
        return 0.0
    return float(torch.tensor(gains).quantile(quantile))


def longrun_variance(gram: torch.Tensor, block: int) -> float:
    """Long-run variance of the kernel features, robust to change points.

    The steps are cut into consecutive blocks of ``block`` steps with kernel mean
    embeddings ``mu_j``; the long-run variance (the variance of a block mean times
    the block length: what the scatter gain of a chance split grows with when
    neighbouring steps are correlated) is estimated from the differences of
    *neighbouring* blocks, ``block / 2 * median_j ||mu_j - mu_{j+1}||^2``: a change
    point touches the differences of the block it falls in, and the median
    ignores them while they are fewer than half, so the contrasts between
    behaviours do not enter (a difference-based estimator, as in the change-point
    literature).

    Args:
        gram: kernel matrix, shape :math:`(N, N)`.
        block: block length in steps (at least the correlation time of the steps).

    Returns:
        The estimate (``0.0`` with fewer than two blocks).

    Example:
        >>> g = rbf_gram(torch.randn(200, 3, generator=torch.Generator().manual_seed(0)))
        >>> 0.5 < longrun_variance(g, 10) < 1.5  # i.i.d. steps: about the variance
        True
    """
    g = gram.to(torch.float64)
    n = int(g.shape[0])
    b = max(1, int(block))
    n_b = n // b
    if n_b < 2:
        return 0.0
    cum = torch.zeros(n + 1, n + 1, dtype=torch.float64)
    cum[1:, 1:] = g.cumsum(0).cumsum(1)
    a0 = torch.arange(n_b - 1) * b  # first block of every neighbouring pair
    a1, b1 = a0 + b, a0 + 2 * b

    def box(r0: torch.Tensor, r1: torch.Tensor, c0: torch.Tensor, c1: torch.Tensor) -> torch.Tensor:
        return cum[r1, c1] - cum[r0, c1] - cum[r1, c0] + cum[r0, c0]

    d2 = (box(a0, a1, a0, a1) + box(a1, b1, a1, b1) - 2.0 * box(a0, a1, a1, b1)) / b**2
    return float(b * d2.median() / 2.0)


def _select(scatter: torch.Tensor, n: int, c1: float, c2: float, c: float) -> int:
    d = torch.arange(1, scatter.shape[0] + 1)
    return int(torch.argmin(scatter.to(torch.float64) + c * _shape(d, n, c1, c2))) + 1


def cluster_segments(gram: torch.Tensor, edges: Sequence[int], penalty: float) -> list[int]:
    """Ward clustering of segments in the kernel feature space.

    Merging clusters ``a`` and ``b`` raises the scatter by
    ``n_a n_b / (n_a + n_b) * MMD^2(a, b)``; the cheapest merge is made while that
    rise is at most ``penalty`` (the price of one more segment model).

    Args:
        gram: kernel matrix, shape :math:`(N, N)`.
        edges: segment edges ``0 = e_0 < e_1 < ... < e_S = N`` (step indices).
        penalty: largest scatter rise a merge may cost.

    Returns:
        Per segment its cluster index, numbered by first appearance.

    Example:
        >>> f = torch.cat([torch.zeros(5, 1), torch.ones(5, 1), torch.zeros(5, 1)])
        >>> cluster_segments(rbf_gram(f), [0, 5, 10, 15], penalty=1.0)
        [0, 1, 0]
    """
    g = gram.to(torch.float64)
    e = torch.as_tensor(list(edges))
    s_n = int(e.numel()) - 1
    which = torch.repeat_interleave(torch.arange(s_n), e[1:] - e[:-1])
    z = torch.zeros(s_n, g.shape[0], dtype=torch.float64)
    z[which, torch.arange(g.shape[0])] = 1.0
    sums = z @ g @ z.T  # (S, S) block sums
    sizes = z.sum(1)
    member = torch.eye(s_n, dtype=torch.float64)  # (clusters, segments)
    while member.shape[0] > 1:
        n_c = member @ sizes
        b = member @ sums @ member.T
        within = b.diagonal() / n_c.square()
        mmd = within[:, None] + within[None, :] - 2.0 * b / (n_c[:, None] * n_c[None, :])
        rise = n_c[:, None] * n_c[None, :] / (n_c[:, None] + n_c[None, :]) * mmd
        rise.fill_diagonal_(math.inf)
        flat = int(torch.argmin(rise))
        i, j = divmod(flat, member.shape[0])
        if float(rise[i, j]) > penalty:
            break
        i, j = min(i, j), max(i, j)
        member[i] += member[j]
        member = torch.cat([member[:j], member[j + 1 :]])
    raw = member.argmax(0).tolist()
    order: dict[int, int] = {}
    return [order.setdefault(c, len(order)) for c in raw]
