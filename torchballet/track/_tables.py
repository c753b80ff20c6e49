"""Row lookups and categorical draws shared by the mixture and its proposals."""

from __future__ import annotations

import torch

__all__ = ["rows", "categorical"]


def rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` for a long ``index`` of any shape, via ``index_select``.

    Advanced indexing of a 2-D+ table by a multi-dimensional index is orders of
    magnitude slower on CPU with several threads; ``index_select`` is not.
    """
    out = table.index_select(0, index.reshape(-1))
    return out.reshape(*index.shape, *table.shape[1:])


def categorical(probs: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    """One draw per row of ``probs`` :math:`(N, C)` by inverse CDF, long :math:`(N,)`.

    Cheaper than ``torch.multinomial`` for many categories (one uniform per row).
    """
    cdf = probs.cumsum(-1)
    u = torch.rand(probs.shape[0], 1, generator=generator, dtype=probs.dtype) * cdf[:, -1:]
    idx = torch.searchsorted(cdf, u, right=True).squeeze(-1)
    return idx.clamp(max=probs.shape[-1] - 1)
