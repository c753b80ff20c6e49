"""Fuzzy C-means and the merging of its clusters to a uniform resolution.

Stages 1 and 2 of symbolisation (Zhao, Wang & Shum, Sec. 3.1; see
:mod:`torchballet.learn.quantize` for the whole method):

1. **Fuzzy C-means** (:func:`fuzzy_cmeans`) over all frames of all sequences with
   ``n_clusters`` clusters (more than wanted), seeded k-means++ style from an
   explicit :class:`torch.Generator`.
2. **Merging** (:func:`merge_clusters`): the closest pair of centres is merged,
   their new centre being the mean weighted by the clusters' total membership
   ``sum_n u_nk^m``, and their memberships added, until ``n_symbols`` remain or
   the closest pair is farther apart than ``merge_distance``.  Merging the closest
   pair first evens out the resolution: dense regions of pose space, which FCM
   over-splits, lose clusters first.  A few FCM iterations from the merged centres
   then make centres and memberships consistent again.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torchballet._checks import as_float_tensor
from torchballet.errors import ConfigError, ShapeError, ValueRangeError

__all__ = ["FCMResult", "fcm_init", "fcm_memberships", "fuzzy_cmeans", "merge_clusters"]


@dataclass(frozen=True)
class FCMResult:
    """Result of :func:`fuzzy_cmeans`.

    Attributes:
        centers: cluster centres, shape :math:`(C, J)`.
        memberships: fuzzy memberships, rows sum to 1, shape :math:`(N, C)`.
        n_iter: number of iterations run.
        objective: final objective ``sum_nk u_nk^m ||x_n - c_k||^2``.
        objective_history: the objective after every iteration (non-increasing).
    """

    centers: torch.Tensor
    memberships: torch.Tensor
    n_iter: int
    objective: float
    objective_history: tuple[float, ...] = ()


def _sq_dists(X: torch.Tensor, centers: torch.Tensor) -> torch.Tensor:
    """Squared distances ``(N, C)`` between rows of ``X`` and ``centers``.

    ``|x|^2 - 2 x.c + |c|^2`` by one matrix product (8x faster than the
    broadcast difference at N = 12,000, C = 30); a point on a centre comes out at
    rounding level (~1e-16) instead of 0, where its membership is 1 all the same.
    """
    d2 = (X * X).sum(1, keepdim=True) - 2.0 * (X @ centers.T) + (centers * centers).sum(1)
    return d2.clamp_min(0.0)


def fcm_init(
    X: torch.Tensor, n_clusters: int, *, generator: torch.Generator | None = None
) -> torch.Tensor:
    """K-means++ seeding of the centres.

    Args:
        X: data, shape :math:`(N, J)`.
        n_clusters: number of centres ``C`` (``C <= N``).
        generator: source of randomness; ``None`` uses a generator seeded with 0.

    Returns:
        Initial centres, rows of ``X``, shape :math:`(C, J)`.

    Example:
        >>> fcm_init(torch.randn(50, 4), 3, generator=torch.Generator().manual_seed(0)).shape
        torch.Size([3, 4])
    """
    gen = generator if generator is not None else torch.Generator().manual_seed(0)
    n = X.shape[0]
    first = int(torch.randint(n, (1,), generator=gen))
    idx = [first]
    d2 = _sq_dists(X, X[first : first + 1])[:, 0]
    for _ in range(1, n_clusters):
        total = float(d2.sum())
        if total <= 0.0:  # all remaining points coincide with a centre: pick any unused row
            used = torch.zeros(n, dtype=torch.bool)
            used[idx] = True
            nxt = int(torch.nonzero(~used)[0])
        else:
            nxt = int(torch.multinomial(d2 / total, 1, generator=gen))
        idx.append(nxt)
        d2 = torch.minimum(d2, _sq_dists(X, X[nxt : nxt + 1])[:, 0])
    return X[idx].clone()


def fcm_memberships(X: torch.Tensor, centers: torch.Tensor, m: float = 2.0) -> torch.Tensor:
    """Fuzzy C-means memberships of points in given centres.

    ``u_nk = 1 / sum_j (d_nk / d_nj)^(2 / (m - 1))``; a point on a centre gets
    membership 1 there (shared equally between coinciding centres).

    Args:
        X: points, shape :math:`(N, J)`.
        centers: centres, shape :math:`(C, J)`.
        m: fuzzifier, ``> 1``.

    Returns:
        Memberships, rows summing to 1, shape :math:`(N, C)`.
    """
    return _memberships(_sq_dists(X, centers), m)


def _memberships(d2: torch.Tensor, m: float) -> torch.Tensor:
    """:func:`fcm_memberships` from the squared distances ``(N, C)``."""
    # u_nk proportional to d2_nk^(-1/(m-1)); computed in log space for stability.
    zero = d2 <= 1e-300
    logw = -torch.log(d2.clamp_min(1e-300)) / (m - 1.0)
    u = torch.softmax(logw, dim=1)
    has_zero = zero.any(dim=1)
    if bool(has_zero.any()):
        z = zero[has_zero].to(u.dtype)
        u[has_zero] = z / z.sum(dim=1, keepdim=True)
    return u


def fuzzy_cmeans(
    X: torch.Tensor,
    n_clusters: int,
    *,
    m: float = 2.0,
    max_iter: int = 300,
    tol: float = 1e-5,
    generator: torch.Generator | None = None,
    init: torch.Tensor | None = None,
) -> FCMResult:
    """Fuzzy C-means clustering (Bezdek's alternating optimisation).

    Each iteration computes memberships from the centres, then centres
    ``c_k = sum_n u_nk^m x_n / sum_n u_nk^m``; it stops when no centre moves more
    than ``tol`` (max absolute coordinate change) or after ``max_iter`` iterations.
    The returned memberships are those of the returned centres.

    Args:
        X: data, shape :math:`(N, J)`.
        n_clusters: number of clusters ``C``, ``1 <= C <= N``.
        m: fuzzifier, ``> 1``.
        max_iter: maximum number of iterations, ``>= 1``.
        tol: convergence tolerance on the centre change.
        generator: randomness for the k-means++ seeding (ignored when ``init`` is
            given); ``None`` uses a generator seeded with 0.
        init: optional initial centres, shape :math:`(C, J)`.

    Returns:
        :class:`FCMResult` with centres :math:`(C, J)` and memberships :math:`(N, C)`
        in the dtype of ``X`` (float32 for integer input).

    Raises:
        ShapeError: ``X`` is not 2-D or ``init`` has the wrong shape.
        ValueRangeError: ``X`` has NaN or infinite values.
        ConfigError: invalid ``n_clusters``, ``m``, ``max_iter`` or ``tol``.

    Example:
        >>> X = torch.cat([torch.zeros(20, 2), torch.ones(20, 2)]) + 0.01 * torch.randn(40, 2)
        >>> res = fuzzy_cmeans(X, 2, generator=torch.Generator().manual_seed(0))
        >>> res.centers.shape, res.memberships.shape
        (torch.Size([2, 2]), torch.Size([40, 2]))
    """
    X = as_float_tensor(X, "X")
    if X.dim() != 2:
        raise ShapeError(f"X must have shape (N, J), got {tuple(X.shape)}")
    n = X.shape[0]
    if not isinstance(n_clusters, int) or not 1 <= n_clusters <= n:
        raise ConfigError(f"n_clusters must be an int in [1, N={n}], got {n_clusters!r}")
    if not m > 1.0:
        raise ConfigError(f"fuzzifier m must be > 1, got {m}")
    if max_iter < 1:
        raise ConfigError(f"max_iter must be >= 1, got {max_iter}")
    if not tol >= 0.0:
        raise ConfigError(f"tol must be >= 0, got {tol}")
    bad = ~torch.isfinite(X)
    if bool(bad.any()):
        row = int(torch.nonzero(bad)[0, 0])
        raise ValueRangeError(f"X has a NaN or infinite value in row {row}")
    out_dtype = X.dtype
    Xd = X.to(torch.float64)
    if init is None:
        centers = fcm_init(Xd, n_clusters, generator=generator)
    else:
        init = as_float_tensor(init, "init")
        if tuple(init.shape) != (n_clusters, X.shape[1]):
            raise ShapeError(
                f"init must have shape (C={n_clusters}, J={X.shape[1]}), got {tuple(init.shape)}"
            )
        centers = init.to(torch.float64).clone()
    history: list[float] = []
    n_iter = 0
    d2 = _sq_dists(Xd, centers)  # one distance computation per iteration
    for n_iter in range(1, max_iter + 1):  # noqa: B007 - loop over iterations, not data
        u = _memberships(d2, m)
        w = u.pow(m)
        new = (w.T @ Xd) / w.sum(0).clamp_min(1e-300)[:, None]
        d2 = _sq_dists(Xd, new)
        history.append(float((w * d2).sum()))  # J(u_t, c_{t+1})
        shift = float((new - centers).abs().max())
        centers = new
        if shift <= tol:
            break
    u = _memberships(d2, m)
    obj = float((u.pow(m) * d2).sum())
    history.append(obj)
    return FCMResult(
        centers=centers.to(out_dtype),
        memberships=u.to(out_dtype),
        n_iter=n_iter,
        objective=obj,
        objective_history=tuple(history),
    )


def merge_clusters(
    centers: torch.Tensor,
    memberships: torch.Tensor,
    n_symbols: int,
    *,
    m: float = 2.0,
    merge_distance: float | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Merge the closest pair of centres until ``n_symbols`` remain.

    The merged centre is the mean of the two weighted by ``sum_n u_nk^m``; the
    merged membership is the sum of the two.  Merging stops early when the closest
    pair is farther apart than ``merge_distance`` (if given).

    Args:
        centers: centres, shape :math:`(C, J)`.
        memberships: memberships, shape :math:`(N, C)`.
        n_symbols: target number of centres (``>= 1``).
        m: fuzzifier used for the weights.
        merge_distance: optional Euclidean distance above which no pair is merged.

    Returns:
        ``(centers, memberships)`` with shapes :math:`(C', J)` and :math:`(N, C')`,
        ``n_symbols <= C' <= C``.
    """
    c = centers.to(torch.float64).clone()
    u = memberships.to(torch.float64).clone()
    weight = u.pow(m).sum(0)
    while c.shape[0] > max(n_symbols, 1):
        d = torch.cdist(c, c)
        d.fill_diagonal_(float("inf"))
        flat = int(torch.argmin(d))
        i, j = divmod(flat, c.shape[0])
        if merge_distance is not None and float(d[i, j]) > merge_distance:
            break
        i, j = min(i, j), max(i, j)
        wi, wj = weight[i], weight[j]
        tot = (wi + wj).clamp_min(1e-300)
        c[i] = (wi * c[i] + wj * c[j]) / tot
        u[:, i] = u[:, i] + u[:, j]
        weight[i] = wi + wj
        keep = torch.ones(c.shape[0], dtype=torch.bool)
        keep[j] = False
        c, u, weight = c[keep], u[:, keep], weight[keep]
    return c.to(centers.dtype), u.to(memberships.dtype)
