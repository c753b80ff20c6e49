"""Resampling schemes for batched particle filters, and the ESS-triggered resample.

Every scheme is a plain function with one signature,
``(log_weights (B, P), generator) -> indices (B, P)``, found by name in a registry
(:func:`get_resampler`). Weights stay in log space; each row is normalised by
``logsumexp`` inside the scheme, and a row with no finite weight is treated as
uniform, so no scheme ever returns NaN-driven indices.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from torchballet._checks import check_shape
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.track.generators import Generators, first_generator, is_per_video

__all__ = [
    "Resampler",
    "systematic",
    "stratified",
    "multinomial",
    "residual",
    "RESAMPLERS",
    "get_resampler",
    "normalize_log_weights",
    "effective_sample_size",
    "resample_if_needed",
]

#: A resampling scheme: ``(log_weights (B, P), generator) -> indices (B, P)`` long.
Resampler = Callable[[torch.Tensor, "torch.Generator | None"], torch.Tensor]


def normalize_log_weights(log_weights: torch.Tensor) -> torch.Tensor:
    """Normalise each row so that ``logsumexp`` is 0; rows without a finite weight become uniform.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`; NaN is read as ``-inf``.

    Returns:
        normalised log-weights with shape :math:`(B, P)`, never NaN.
    """
    lw = torch.nan_to_num(log_weights, nan=-math.inf, posinf=-math.inf, neginf=-math.inf)
    # Shift by the row maximum first: at magnitudes like 1e30 ``lw - logsumexp(lw)``
    # loses every digit that tells the weights apart.
    top = lw.amax(dim=-1, keepdim=True)
    dead = ~torch.isfinite(top)
    shifted = lw - torch.where(dead, torch.zeros_like(top), top)
    lse = torch.logsumexp(shifted, dim=-1, keepdim=True)
    uniform = torch.full_like(lw, -math.log(lw.shape[-1]))
    return torch.where(dead, uniform, shifted - lse)


def effective_sample_size(log_weights: torch.Tensor) -> torch.Tensor:
    """Effective sample size ``1 / sum(w^2)`` of each row of normalised weights.

    Args:
        log_weights: log-weights with shape :math:`(B, P)` (need not be normalised).

    Returns:
        ESS in ``[1, P]`` with shape :math:`(B,)`.

    Example:
        >>> effective_sample_size(torch.zeros(3, 10))
        tensor([10., 10., 10.])
    """
    return ess_of_normalized(normalize_log_weights(log_weights))


def ess_of_normalized(log_weights: torch.Tensor) -> torch.Tensor:
    """``1 / sum(w^2)`` of rows of normalised log-weights, :math:`(..., P) -> (...)`."""
    return torch.exp(-torch.logsumexp(2.0 * log_weights, dim=-1))


def _weights64(log_weights: torch.Tensor) -> torch.Tensor:
    check_shape(log_weights, ("B", "P"), "log_weights")
    return normalize_log_weights(log_weights.double()).exp()


def _invert_cdf(weights: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Indices ``i`` with ``cdf[i-1] <= u < cdf[i]`` per row; ``u`` sorted ``(B, N)``."""
    cdf = torch.cumsum(weights, dim=-1)
    cdf = cdf / cdf[:, -1:]  # exact 1 at the end, guarding float drift
    idx = torch.searchsorted(cdf, u.contiguous(), right=True)
    return idx.clamp_(max=weights.shape[-1] - 1)


def systematic(log_weights: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Systematic resampling: one uniform offset per row, ``P`` evenly spaced points.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`.
        generator: source of randomness.

    Returns:
        ancestor indices with shape :math:`(B, P)`, sorted per row.

    Example:
        >>> systematic(torch.zeros(2, 5), torch.Generator().manual_seed(0)).shape
        torch.Size([2, 5])
    """
    w = _weights64(log_weights)
    b, p = w.shape
    u0 = torch.rand(b, 1, generator=generator, dtype=torch.float64, device=w.device)
    u = (u0 + torch.arange(p, dtype=torch.float64, device=w.device)) / p
    return _invert_cdf(w, u)


def stratified(log_weights: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Stratified resampling: one uniform point in each of ``P`` equal strata.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`.
        generator: source of randomness.

    Returns:
        ancestor indices with shape :math:`(B, P)`, sorted per row.
    """
    w = _weights64(log_weights)
    b, p = w.shape
    u = torch.rand(b, p, generator=generator, dtype=torch.float64, device=w.device)
    u = (u + torch.arange(p, dtype=torch.float64, device=w.device)) / p
    return _invert_cdf(w, u)


def multinomial(
    log_weights: torch.Tensor, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Multinomial resampling: ``P`` independent draws from the weights.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`.
        generator: source of randomness.

    Returns:
        ancestor indices with shape :math:`(B, P)`, sorted per row.
    """
    w = _weights64(log_weights)
    b, p = w.shape
    # Sorted uniforms by the exponential-spacings trick; inverse CDF keeps it O(P log P).
    e = -torch.log1p(
        -torch.rand(b, p + 1, generator=generator, dtype=torch.float64, device=w.device)
    )
    c = torch.cumsum(e, dim=-1)
    u = c[:, :-1] / c[:, -1:]
    return _invert_cdf(w, u)


def residual(log_weights: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Residual resampling: ``floor(P w)`` copies each, the rest drawn multinomially.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`.
        generator: source of randomness.

    Returns:
        ancestor indices with shape :math:`(B, P)`, sorted per row.
    """
    w = _weights64(log_weights)
    b, p = w.shape
    pw = p * w
    counts = torch.floor(pw)
    rest = (p - counts.sum(-1)).round().long()  # (B,) draws still to make
    res = pw - counts
    res_sum = res.sum(-1, keepdim=True)
    # Rows with nothing left over keep a harmless uniform residual (no draw is used).
    res = torch.where(
        res_sum > 1e-12, res / res_sum.clamp_min(1e-300), torch.full_like(res, 1.0 / p)
    )
    # Unsorted i.i.d. draws, so that using only the first rest[b] of them is unbiased.
    u = torch.rand(b, p, generator=generator, dtype=torch.float64, device=w.device)
    extra = _invert_cdf(res, u)
    use = torch.arange(p, device=w.device).unsqueeze(0) < rest.unsqueeze(1)
    counts = counts.long().scatter_add_(1, extra, use.long())
    cum = torch.cumsum(counts, dim=-1)
    idx = torch.searchsorted(
        cum, torch.arange(p, device=w.device).expand(b, p).contiguous(), right=True
    )
    return idx.clamp_(max=p - 1)


#: Registry of resampling schemes by name.
RESAMPLERS: dict[str, Resampler] = {
    "systematic": systematic,
    "stratified": stratified,
    "multinomial": multinomial,
    "residual": residual,
}


def get_resampler(name: str) -> Resampler:
    """The resampling scheme called ``name``.

    Args:
        name: one of ``systematic``, ``stratified``, ``multinomial``, ``residual``.

    Raises:
        ConfigError: (a ``ValueError``) for an unknown name, listing the valid names.
    """
    try:
        return RESAMPLERS[name]
    except KeyError:
        valid = ", ".join(sorted(RESAMPLERS))
        raise ConfigError(f"unknown resampling scheme {name!r}; valid names: {valid}") from None


def resample_if_needed(
    log_weights: torch.Tensor,
    threshold: float,
    scheme: str | Resampler = "systematic",
    generator: Generators = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Resample only the rows whose effective sample size is below ``threshold * P``.

    With one generator per video (:mod:`~torchballet.track.generators`) the rows are
    split evenly among the videos (``B / len(generator)`` consecutive rows each, e.g.
    a video's two arms) and each video's rows are resampled with its own generator
    when any of them needs it, exactly as they would be alone.

    Args:
        log_weights: log-weights with shape :math:`(B, P)`.
        threshold: fraction of ``P`` in ``[0, 1]``; 1 resamples every row, 0 none.
        scheme: a scheme name or function.
        generator: source of randomness: one generator, or one per video.

    Returns:
        ``(indices, log_weights, resampled)``: ancestor indices :math:`(B, P)` (identity
        for rows left alone), the new normalised log-weights :math:`(B, P)` (uniform for
        resampled rows) and a bool mask :math:`(B,)` of resampled rows.
    """
    if not 0.0 <= threshold <= 1.0:
        raise ValueRangeError(f"ess threshold must be in [0, 1], got {threshold}")
    fn = get_resampler(scheme) if isinstance(scheme, str) else scheme
    lw = normalize_log_weights(log_weights)
    b, p = lw.shape
    ess = ess_of_normalized(lw)
    # threshold 1 must always resample, even with ESS == P up to rounding.
    do = (ess < threshold * p) | torch.tensor(threshold >= 1.0).expand(b)
    ident = torch.arange(p, device=lw.device).expand(b, p)
    if not bool(do.any()):
        return ident.clone(), lw, do
    if is_per_video(generator):
        assert generator is not None and not isinstance(generator, torch.Generator)
        n_videos = len(generator)
        if b % n_videos:
            raise ShapeError(
                f"{b} rows of log-weights cannot be split among {n_videos} videos' generators"
            )
        per = b // n_videos
        need = do.reshape(n_videos, per).any(1).tolist()
        new_idx = ident.clone()
        for v, g in enumerate(generator):
            if need[v]:  # a video draws only when one of its own rows resamples
                new_idx[v * per : (v + 1) * per] = fn(lw[v * per : (v + 1) * per], g)
    else:
        new_idx = fn(lw, first_generator(generator)).to(ident.device)
    idx = torch.where(do.unsqueeze(1), new_idx, ident)
    uniform = torch.full_like(lw, -math.log(p))
    return idx, torch.where(do.unsqueeze(1), uniform, lw), do

