"""What each frame's observation said, recovered from a stored filter run.

The offline smoother (:func:`~torchballet.track.smoother.smooth`) works on Gaussian
*pseudo-observations*: the ratio of a particle's posterior to its prior weight is its
likelihood, the dynamics' proposal correction removed (:func:`history_log_likelihoods`),
and a least-squares quadratic fit of those values over the particles gives per block
a precision ``Lambda_t`` and an information vector ``eta_t``
(:func:`likelihood_information`): exact for a Gaussian angle likelihood, a local
(Laplace-type) approximation for others, and no information at all (``Lambda_t = 0``)
where the quadratic does not describe the values. :func:`unwrap_information` puts the
frames' modes on one branch of the periodic angles.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from torchballet.body.angles import wrap_angle
from torchballet.errors import ShapeError
from torchballet.track.contracts import DynamicsModel
from torchballet.track.filter import StepResult
from torchballet.track.resampling import normalize_log_weights

__all__ = ["history_log_likelihoods", "likelihood_information", "unwrap_information"]


def history_log_likelihoods(
    history: list[StepResult], dynamics: DynamicsModel[Any] | None = None
) -> list[torch.Tensor]:
    """Each frame's log-likelihood at its particles, up to a constant, from a stored run.

    The filter's posterior log-weight of a particle is its prior log-weight plus its
    log-likelihood plus the dynamics' proposal correction, minus a normaliser; so the
    likelihood is recovered as ``posterior - prior - correction``. Degenerate frames
    (every likelihood ``-inf``) kept the prior weights and come out flat.

    Args:
        history: ``TrackResult.history``.
        dynamics: the dynamics the run used, to remove its
            :meth:`~torchballet.track.contracts.DynamicsModel.log_weight_correction`
            (``None``: taken as the prior itself).

    Returns:
        per frame a float64 tensor shaped like its ``log_weights``, :math:`(B, P, A)`
        or :math:`(B, P)`; ``-inf`` for particles with zero likelihood.
    """
    out: list[torch.Tensor] = []
    prior: torch.Tensor | None = None
    for step in history:
        post = step.log_weights.to(torch.float64)
        if prior is None:
            prior = torch.full_like(post, -math.log(post.shape[1]))
        pr = _normalize_rows(prior.to(torch.float64))
        inc = post - pr
        if dynamics is not None:
            fix = dynamics.log_weight_correction(step.state)
            if fix is not None:
                fix = fix.to(torch.float64)
                inc = inc - (fix if inc.dim() == 3 else fix.sum(-1))
        out.append(torch.nan_to_num(inc, nan=-math.inf, posinf=-math.inf))
        prior = step.next_log_weights
    return out


def _normalize_rows(lw: torch.Tensor) -> torch.Tensor:
    """Normalise over the particle dim 1 of :math:`(B, P)` or :math:`(B, P, A)`."""
    if lw.dim() == 2:
        return normalize_log_weights(lw)
    b, p, a = lw.shape
    flat = lw.permute(0, 2, 1).reshape(b * a, p)
    return normalize_log_weights(flat).reshape(b, a, p).permute(0, 2, 1)


def unwrap_information(
    precision: torch.Tensor, information: torch.Tensor, informative: torch.Tensor
) -> torch.Tensor:
    """Shift each frame's pseudo-observation by whole turns onto the previous one's branch.

    Each joint's mode is moved by a multiple of ``2 pi`` to lie within half a turn of
    the last informative frame's mode, so the Gaussian smoother sees one continuous
    track even where the filter's particles changed branch (same poses).

    Args:
        precision: :math:`(N, T, D, D)`.
        information: :math:`(N, T, D)`.
        informative: bool :math:`(N, T)`.

    Returns:
        the information vectors :math:`(N, T, D)` of the shifted modes.
    """
    n, t_len, d = information.shape
    out = information.clone()
    prev = torch.zeros(n, d, dtype=information.dtype)
    seen = torch.zeros(n, dtype=torch.bool)
    eye = torch.eye(d, dtype=information.dtype)
    for t in range(t_len):
        ok = informative[:, t]
        if not bool(ok.any()):
            continue
        # Blocks without information get the identity (their shift is multiplied by 0).
        lam = torch.where(ok.view(n, 1, 1), precision[:, t], eye)
        # The mode on the curved directions (a pseudo-inverse through a tiny ridge).
        scale = lam.diagonal(dim1=1, dim2=2).amax(-1).view(n, 1, 1)
        mode = torch.linalg.solve(lam + 1e-12 * scale * eye, information[:, t].unsqueeze(-1))
        mode = mode.squeeze(-1)
        turns = torch.where(
            (seen & ok).unsqueeze(-1),
            torch.round((prev - mode) / (2 * math.pi)),
            torch.zeros_like(mode),
        )
        shift = 2 * math.pi * turns
        out[:, t] = information[:, t] + (precision[:, t] @ shift.unsqueeze(-1)).squeeze(-1)
        prev = torch.where(ok.unsqueeze(-1), mode + shift, prev)
        seen = seen | ok
    return out


def _quadratic_features(z: torch.Tensor) -> torch.Tensor:
    """``[1, z_d, z_d z_e (d <= e)]`` of :math:`(N, P, D)` -> :math:`(N, P, F)`."""
    d = z.shape[-1]
    iu = torch.triu_indices(d, d)
    quad = z[..., iu[0]] * z[..., iu[1]]
    return torch.cat([torch.ones_like(z[..., :1]), z, quad], dim=-1)


def _weighted_quadratic_fit(z: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Least-squares coefficients :math:`(N, F)` of ``y ~ [1, z, z z]`` over rows with ``w = 1``."""
    phi = _quadratic_features(z) * w.unsqueeze(-1)  # rows of excluded particles zeroed
    n_feat = phi.shape[-1]
    gram = phi.transpose(1, 2) @ phi
    ridge = 1e-9 * gram.diagonal(dim1=1, dim2=2).mean(-1).clamp_min(1e-12)
    gram = gram + ridge.view(-1, 1, 1) * torch.eye(n_feat, dtype=z.dtype)
    return torch.linalg.solve(gram, (phi * (y * w).unsqueeze(-1)).sum(1))


def likelihood_information(
    angles: torch.Tensor,
    log_likelihood: torch.Tensor,
    *,
    max_precision: float = 1e6,
    fit_range: float = 20.0,
    wrap: bool = True,
    max_misfit: float = 0.05,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A Gaussian pseudo-observation from log-likelihood values at particles.

    Fits ``l(x) ~ c + eta^T x - x^T Lambda x / 2`` by least squares, locally around
    the best particle: over the half of the particles nearest to it in angle space
    (a wrapped likelihood scores a particle a turn away like a near one; those must
    not bend the fit), of those the ones within ``fit_range`` nats of the best (at
    least twice as many as the fit has coefficients), then once more without the
    points the first fit explains worst (beyond three robust standard deviations).
    This is exact where ``l`` is quadratic, as a Gaussian angle likelihood is near
    its observation, and a local (Laplace-type) approximation elsewhere. ``Lambda``
    is then projected onto eigenvalues in ``[0, max_precision]``, the directions
    without curvature carrying no information. Blocks whose values are flat carry
    none at all, and neither do blocks the quadratic does not describe (the
    unexplained share of the values' spread above ``max_misfit``: typically a filter
    whose particles are all far from the observation, where a wrapped likelihood is
    not quadratic): a wrong pseudo-observation would be worse than none.

    Args:
        angles: particle angles :math:`(N, P, D)` (``N`` independent blocks).
        log_likelihood: their log-likelihoods up to a constant per block,
            :math:`(N, P)`; ``-inf`` (and NaN) are left out.
        max_precision: largest eigenvalue of ``Lambda`` (``1 / min_std^2``).
        fit_range: nats below the best particle that still enter the fit.
        wrap: the angles are periodic: fit on the best particle's branch (the
            returned mode lies within half a turn of the best particle).
        max_misfit: largest ``sqrt(residual / total sum of squares)`` of an
            informative fit.

    Returns:
        ``(Lambda (N, D, D), eta (N, D), informative (N,) bool)``, float64.

    Example:
        >>> x = torch.randn(1, 64, 2, dtype=torch.float64)
        >>> lam, eta, ok = likelihood_information(x, -0.5 * ((x - 1.0) ** 2).sum(-1) / 0.01)
        >>> [round(v, 3) for v in torch.linalg.solve(lam[0], eta[0]).tolist()]
        [1.0, 1.0]
    """
    if angles.dim() != 3 or log_likelihood.shape != angles.shape[:2]:
        raise ShapeError(
            f"angles must be (N, P, D) and log_likelihood (N, P), got {tuple(angles.shape)} "
            f"and {tuple(log_likelihood.shape)}"
        )
    x = angles.to(torch.float64)
    ll = torch.nan_to_num(
        log_likelihood.to(torch.float64), nan=-math.inf, posinf=-math.inf, neginf=-math.inf
    )
    n, p, d = x.shape
    n_feat = 1 + d + d * (d + 1) // 2
    finite = torch.isfinite(ll)  # (N, P)
    # 1. The half of the particles nearest the best one (at least 2 F of them), each
    # taken on the best one's branch (a joint angle a turn away is the same pose).
    best_i = ll.argmax(-1)
    best_x = torch.gather(x, 1, best_i.view(n, 1, 1).expand(n, 1, d))
    if wrap:
        x = best_x + wrap_angle(x - best_x)
    dist = ((x - best_x) ** 2).sum(-1).masked_fill(~finite, math.inf)
    m = min(p, max(2 * n_feat, p // 2))
    near = torch.zeros_like(finite).scatter_(1, torch.topk(dist, m, largest=False).indices, True)
    near &= finite
    # 2. Of those, the ones within fit_range nats of the best (at least 2 F).
    ll_near = ll.masked_fill(~near, -math.inf)
    k = min(m, 2 * n_feat)
    kth = torch.topk(ll_near, k, dim=-1).values[:, -1:]
    best = ll_near.amax(-1, keepdim=True)
    ok = near & (ll_near >= torch.minimum(best - fit_range, kth))
    w = ok.to(x.dtype)
    count = w.sum(-1).clamp_min(1).unsqueeze(-1)  # (N, 1)
    # Centre and scale the particles for a well-conditioned fit.
    c = (x * w.unsqueeze(-1)).sum(1) / count
    var = (((x - c.unsqueeze(1)) ** 2) * w.unsqueeze(-1)).sum(1) / count
    s = var.sqrt().clamp_min(1e-9)  # (N, D)
    z = (x - c.unsqueeze(1)) / s.unsqueeze(1)
    safe = torch.where(ok, ll, torch.zeros_like(ll))
    y = torch.where(ok, safe - (safe * w).sum(-1, keepdim=True) / count, torch.zeros_like(ll))
    spread = y.abs().amax(-1)  # (N,)
    beta = _weighted_quadratic_fit(z, y, w)
    # 3. Refit without the points explained worst (a likelihood that is not quadratic).
    resid = ((_quadratic_features(z) * beta.unsqueeze(1)).sum(-1) - y).abs()
    big = torch.finfo(x.dtype).max
    med = resid.masked_fill(~ok, big).nanquantile(0.5, dim=-1, keepdim=True)
    med = torch.where(med >= big, torch.zeros_like(med), med)
    tol = 3.0 * 1.4826 * med + 1e-6 * (1.0 + spread.unsqueeze(-1))
    ok2 = ok & (resid <= tol)
    refit = (ok2.sum(-1) >= n_feat) & (ok2 != ok).any(-1)
    if bool(refit.any()):
        beta2 = _weighted_quadratic_fit(z, y, ok2.to(x.dtype))
        beta = torch.where(refit.unsqueeze(-1), beta2, beta)
        ok = torch.where(refit.unsqueeze(-1), ok2, ok)
    count_fit = ok.sum(-1)
    # How much of the values' spread the quadratic leaves unexplained.
    fitted = ok.to(x.dtype)
    resid = (_quadratic_features(z) * beta.unsqueeze(1)).sum(-1) - y
    rss = (resid**2 * fitted).sum(-1)
    yc = y - (y * fitted).sum(-1, keepdim=True) / fitted.sum(-1, keepdim=True).clamp_min(1)
    tss = (yc**2 * fitted).sum(-1).clamp_min(1e-300)
    misfit = (rss / tss).sqrt()
    grad = beta[:, 1 : 1 + d]  # in z units
    iu = torch.triu_indices(d, d)
    h = torch.zeros(n, d, d, dtype=x.dtype)
    h[:, iu[0], iu[1]] = beta[:, 1 + d :]
    h = -(h + h.transpose(1, 2))  # l = ... - z^T H z / 2
    inv_s = 1.0 / s
    lam = h * inv_s.unsqueeze(-1) * inv_s.unsqueeze(-2)
    eta = grad * inv_s + (lam @ c.unsqueeze(-1)).squeeze(-1)
    # Keep the curved directions only: Lambda = U diag(l) U^T, l in [0, max].
    lam = 0.5 * (lam + lam.transpose(1, 2))
    evals, evecs = torch.linalg.eigh(lam)
    scale = evals.abs().amax(-1, keepdim=True).clamp_min(1e-300)
    keep = evals > 1e-9 * scale
    proj = (evecs.transpose(1, 2) @ eta.unsqueeze(-1)).squeeze(-1)  # (N, D)
    mode = torch.where(keep, proj / evals.clamp_min(1e-300), torch.zeros_like(evals))
    clipped = torch.where(keep, evals.clamp(max=max_precision), torch.zeros_like(evals))
    lam = evecs @ torch.diag_embed(clipped) @ evecs.transpose(1, 2)
    eta = (evecs @ (clipped * mode).unsqueeze(-1)).squeeze(-1)
    informative = (count_fit >= n_feat) & (spread > 1e-9) & keep.any(-1) & (misfit <= max_misfit)
    zero = ~informative
    lam = lam.masked_fill(zero.view(n, 1, 1), 0.0)
    eta = eta.masked_fill(zero.view(n, 1), 0.0)
    return lam, eta, informative
