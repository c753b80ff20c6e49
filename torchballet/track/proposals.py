"""Proposals of the mixture that use the frame: gradient drift and image-driven re-draws.

Both are proposals, not changes of the prior: each records the exact importance factor
``log p(x) - log q(x)`` of its draw in ``MixtureState.proposal_log_weight``, which
:meth:`~torchballet.track.mixture.MixtureDynamics.log_weight_correction` returns, so
the filter stays a valid sampler of the mixture's posterior.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

from torchballet.track import generators as G
from torchballet.track._tables import rows
from torchballet.track.contracts import FrameScore
from torchballet.track.filter import gather_particles
from torchballet.track.generators import Generators
from torchballet.track.resampling import systematic

if TYPE_CHECKING:
    from torchballet.track.mixture import MixtureDynamics, MixtureState

__all__ = ["make_bank", "gradient_drift", "image_jump", "anneal"]


def make_bank(
    dyn: MixtureDynamics,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The pose bank of image jumps: ``(poses (N, J), primitive, phase, free)``.

    Half are evenly spaced points of the mean trajectories (on-model, at their
    primitive and phase); half are drawn, with a fixed seed, uniformly in the box
    of the trajectories' range widened by half its size on each side (in the free
    mode when there is one, else on-model at the primitive of the nearest point).
    """
    n = dyn.config.bank_size
    k, lmax, j = dyn.means.shape
    valid = (torch.arange(lmax).unsqueeze(0) < dyn.lengths.unsqueeze(1)).reshape(-1)
    flat = valid.nonzero().squeeze(1)
    n_model = min(n // 2, int(flat.numel()))
    pick = flat[torch.linspace(0, flat.numel() - 1, n_model).round().long()]
    prim = pick // lmax
    last = (dyn.lengths[prim] - 1).clamp_min(1).to(dyn.dtype)
    phase = (pick % lmax).to(dyn.dtype) / last
    poses = dyn._flat_means.index_select(0, pick)
    lo, hi = poses.amin(0), poses.amax(0)
    span = (hi - lo).clamp_min(0.5)
    g = torch.Generator().manual_seed(0)
    spread = lo - 0.5 * span + 2.0 * span * torch.rand(n - n_model, j, generator=g)
    k_s, ph_s = dyn._locate(spread.to(dyn.dtype), g)
    free_mode = dyn.config.free_mode
    return (
        torch.cat([poses, spread.to(dyn.dtype)]),
        torch.cat([prim, k_s]),
        torch.cat([phase.clamp(0.0, 1.0 - 1e-4), ph_s]),
        torch.cat([torch.zeros(n_model, dtype=torch.bool),
                   torch.full((n - n_model,), free_mode)]),
    )


def gradient_drift(
    dyn: MixtureDynamics,
    state: MixtureState,
    previous: MixtureState,
    log_likelihood_grad: Callable[[torch.Tensor], torch.Tensor],
) -> MixtureState:
    """Shift each free arm's proposal up the likelihood (``gradient_steps`` > 0).

    The free arm's prediction is ``v' = v + s_v e``, ``x = theta + v' + s_p n``;
    the refinement shifts both ``v'`` and ``x`` by ``mu(m)``, ``m = theta + v``,
    a few clipped ascent steps of size ``s^2 / 2`` from ``m``. As ``mu`` depends
    on the previous state only, the factor ``log N(v'; v, s_v^2) -
    log N(v'; v + mu, s_v^2) = -(|mu|^2 + 2 s_v mu . e) / (2 s_v^2)`` corrects
    the weights exactly.
    """
    c = dyn.config
    if (
        c.gradient_steps == 0
        or c.free_velocity_std == 0
        or state.free is None
        or previous.free is None
        or previous.velocity is None
        or state.velocity is None
    ):
        return state
    free = state.free & previous.free  # arms that took a free step this frame
    if not bool(free.any()):
        return state
    var = c.free_velocity_std**2 + c.free_position_std**2
    var_v = c.free_velocity_std**2
    m = previous.angles + previous.velocity
    x = m
    for _ in range(c.gradient_steps):
        g = torch.nan_to_num(log_likelihood_grad(x), nan=0.0, posinf=0.0, neginf=0.0)
        x = x + 0.5 * var * g
    mu = x - m
    norm = mu.norm(dim=-1, keepdim=True)
    limit = c.gradient_clip * c.free_velocity_std
    mu = mu * (limit / norm.clamp_min(limit))  # at most gradient_clip * s_v per arm
    mu = mu * free.unsqueeze(-1).to(mu.dtype)
    # The velocity draw v' = v + s_v e and the angles move together by mu, so the
    # factor is that of the velocity's Gaussian: N(v'; v, s_v^2) / N(v'; v + mu, s_v^2).
    e = state.velocity - previous.velocity
    logw = -((mu**2).sum(-1) + 2.0 * (mu * e).sum(-1)) / (2.0 * var_v)
    angles = state.angles + mu
    velocity = state.velocity + mu
    return state._replace(angles=angles, velocity=velocity, proposal_log_weight=logw)

def image_jump(
    dyn: MixtureDynamics, state: MixtureState, frame: FrameScore, generator: Generators
) -> MixtureState:
    """Re-draw a share of arms among the pose bank, by how well the frame supports each.

    The prior lets an arm re-enter, with probability ``r = image_jump_prior`` per
    frame, at a pose drawn uniformly from the bank (``dyn.bank``: points of the
    mean trajectories, and spread poses in the free mode), with ``init_std``
    jitter. The proposal instead re-draws a share ``f = image_jump_fraction`` of
    arms from ``q``: the bank's softmax of this frame's per-arm log-likelihood,
    mixed with 10% uniform. Labelling each arm by its component, the weight factor
    is ``r / (N q_i f)`` for a re-drawn arm (bank pose ``i`` of ``N``) and
    ``(1 - r) / (1 - f)`` for the others: exact, whatever ``q``.
    """
    c = dyn.config
    bank, bank_k, bank_ph, bank_free = dyn.bank
    n, j = bank.shape
    b, p, a = state.primitive.shape
    score = frame.proposal if c.image_proposal == "cheap" and frame.proposal else frame.arms
    ll = score(bank.view(1, n, 1, j).expand(b, n, a, j))  # (B, N, A)
    ll = torch.nan_to_num(ll.detach().float(), nan=-math.inf, posinf=-math.inf)
    soft = torch.softmax(ll.transpose(1, 2), -1)  # (B, A, N)
    soft = torch.nan_to_num(soft, nan=0.0)  # an all -inf row: uniform below
    q = 0.9 * soft + 0.1 / n
    u = G.rand((b, p, a), generator, dyn.dtype)
    redraw = u < c.image_jump_fraction
    pick = G.by_video(
        lambda rows, g: torch.multinomial(rows, p, replacement=True, generator=g),
        [a] * b, generator, q.reshape(b * a, n),
    )
    pick = pick.reshape(b, a, p).transpose(1, 2)  # (B, P, A)
    jitter = c.init_std * G.randn((b, p, a, j), generator, dyn.dtype)
    x = rows(bank, pick) + jitter
    q_pick = torch.gather(q, 2, pick.transpose(1, 2)).transpose(1, 2)  # (B, P, A)
    r, f = c.image_jump_prior, c.image_jump_fraction
    on_jump = math.log(r) - math.log(n) - math.log(f) - q_pick.clamp_min(1e-30).log()
    off_jump = (math.log1p(-r) - math.log1p(-f)) if f < 1 else -math.inf
    prev = state.proposal_log_weight
    kept = torch.full_like(on_jump, off_jump) if prev is None else prev + off_jump
    logw = torch.where(redraw, on_jump, kept)
    k = torch.where(redraw, rows(bank_k, pick), state.primitive)
    ph = torch.where(redraw, rows(bank_ph, pick), state.phase)
    speed = torch.where(redraw, dyn._draw_speed(k, generator), state.speed)
    angles = torch.where(redraw.unsqueeze(-1), x, state.angles)
    jumped = None if state.jumped is None else state.jumped & ~redraw
    free = state.free
    velocity = state.velocity
    if free is not None and velocity is not None:
        free = torch.where(redraw, rows(bank_free, pick), free)
        velocity = torch.where(redraw.unsqueeze(-1), torch.zeros_like(velocity), velocity)
    return state._replace(
        angles=angles, primitive=k, phase=ph, speed=speed, jumped=jumped, free=free,
        velocity=velocity, proposal_log_weight=logw, image_jumped=redraw,
    )


def _tempering_step(ll: torch.Tensor, room: torch.Tensor, survival: float) -> torch.Tensor:
    """Per row, the largest power ``d <= room`` keeping ``ESS(exp(d ll)) >= survival P``.

    ``ll`` :math:`(N, P)` float64 with finite values; ``room`` :math:`(N,)`. Bisection
    (24 halvings) where the whole ``room`` would keep fewer particles.
    """
    p = ll.shape[-1]
    target = survival * p

    def ess(d: torch.Tensor) -> torch.Tensor:
        w = torch.softmax(d.unsqueeze(-1) * ll, dim=-1)
        return 1.0 / (w * w).sum(-1)

    ok = ess(room) >= target
    lo = torch.zeros_like(room)
    hi = room.clone()
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        good = ess(mid) >= target
        lo = torch.where(good, mid, lo)
        hi = torch.where(good, hi, mid)
    return torch.where(ok, room, lo)


def anneal(
    dyn: MixtureDynamics, state: MixtureState, frame: FrameScore, generator: Generators
) -> MixtureState:
    """Annealed search layers (``anneal_layers`` > 0) before the frame's final weighting.

    Deutscher, Blake and Reid's annealed particle filter (as bodytrack runs it): each
    layer weights every arm's particles by ``l^d`` (``l`` this frame's likelihood of the
    arm, ``d`` chosen so the weights keep an ``anneal_survival`` share of effective
    particles), resamples them (systematic, per arm) and diffuses their angles by
    ``anneal_spread`` times the weighted particle std of each joint (at least
    ``anneal_min_std``), so the search narrows layer by layer. The powers sum to at most
    1; the tracker's own weighting by ``l`` is the last layer. The importance factors of
    the jump proposals enter the first layer's weights (and are then spent). Like the
    annealed particle filter this is a search, not an exact sampler: the frame's
    posterior comes out sharper than Bayes' rule would make it.
    """
    c = dyn.config
    b, p, a = state.primitive.shape
    j = state.angles.shape[-1]
    fix = dyn.log_weight_correction(state)
    beta = torch.zeros(b * a, dtype=torch.float64)
    for layer in range(c.anneal_layers):
        ll = frame.arms(state.angles).detach().to(torch.float64)  # (B, P, A)
        ll = torch.nan_to_num(ll, nan=-1e30, posinf=-1e30, neginf=-1e30).clamp_min(-1e30)
        rows_ll = ll.permute(0, 2, 1).reshape(b * a, p)
        d = _tempering_step(rows_ll, (1.0 - beta).clamp_min(0.0), c.anneal_survival)
        beta = beta + d
        logw = d.unsqueeze(-1) * rows_ll
        if layer == 0 and fix is not None:
            logw = logw + fix.detach().to(torch.float64).permute(0, 2, 1).reshape(b * a, p)
        w = torch.softmax(logw, dim=-1).reshape(b, a, p, 1)
        x = state.angles.permute(0, 2, 1, 3).to(torch.float64)  # (B, A, P, J)
        mean = (w * x).sum(2, keepdim=True)
        std = ((w * (x - mean) ** 2).sum(2).clamp_min(0.0).sqrt())  # (B, A, J)
        sigma = (c.anneal_spread * std).clamp_min(c.anneal_min_std).to(state.angles.dtype)
        idx = G.by_video(systematic, [a] * b, generator, logw)  # (B * A, P)
        state = gather_particles(state, idx.reshape(b, a, p).permute(0, 2, 1))
        noise = sigma.unsqueeze(1) * G.randn((b, p, a, j), generator, state.angles.dtype)
        velocity = None if state.velocity is None else state.velocity + noise
        state = state._replace(angles=state.angles + noise, velocity=velocity)
    return state._replace(jumped=None, proposal_log_weight=None, image_jumped=None)
