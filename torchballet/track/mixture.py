"""Particle dynamics of the learned primitive mixture.

:class:`MixtureDynamics` is the paper's motion model as a particle prior (section 4):
each arm of each particle is in one primitive ``k`` at a phase in ``[0, 1)`` with a
speed factor ``s``; within a primitive the angles follow the learned dynamics
``theta_n = A theta_{n-1} + D + B w`` (section 3.4), pulled towards the primitive's
mean trajectory at the current phase; at the primitive's end the next one is drawn
from the transition matrix. Both arms share one model (the left arm is mirrored).

The generic baseline lives in :mod:`torchballet.track.constant_velocity`.

Everything is vectorised over ``B`` videos, ``P`` particles and ``A`` arms.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from torchballet.learn.model import MotionModel
from torchballet.track import generators as G
from torchballet.track._tables import categorical, rows
from torchballet.track.contracts import DynamicsModel, FrameScore, check_init_angles
from torchballet.track.generators import Generators
from torchballet.track.mixture_config import MixtureConfig
from torchballet.track.proposals import anneal, gradient_drift, image_jump, make_bank

__all__ = ["MixtureConfig", "MixtureState", "MixtureDynamics", "mean_at_phase"]


class MixtureState(NamedTuple):
    """Particles of the primitive mixture.

    Attributes:
        angles: joint angles, radians, :math:`(B, P, A, J)`.
        primitive: primitive index per arm, long :math:`(B, P, A)`.
        phase: position within the primitive in ``[0, 1)``, :math:`(B, P, A)`.
        speed: speed factor ``s > 0``, :math:`(B, P, A)`.
        jumped: bool :math:`(B, P, A)`, the particle-arms that jumped to a random model
            state in the last :meth:`MixtureDynamics.predict` (``None``: none did).
        free: bool :math:`(B, P, A)`, the particle-arms in the generic free mode
            (``None``: no free mode).
        velocity: radians per frame :math:`(B, P, A, J)`, the last step of each
            particle-arm (the free mode's velocity; ``None`` without a free mode).
        proposal_log_weight: log importance factor of the refinement proposals
            :math:`(B, P, A)` (``None``: no refinement this frame).
        image_jumped: bool :math:`(B, P, A)`, arms re-drawn from the pose bank this
            frame; their factor replaces every other (``None``: no image jumps).
    """

    angles: torch.Tensor
    primitive: torch.Tensor
    phase: torch.Tensor
    speed: torch.Tensor
    jumped: torch.Tensor | None = None
    free: torch.Tensor | None = None
    velocity: torch.Tensor | None = None
    proposal_log_weight: torch.Tensor | None = None
    image_jumped: torch.Tensor | None = None


def mean_at_phase(
    means: torch.Tensor, lengths: torch.Tensor, primitive: torch.Tensor, phase: torch.Tensor
) -> torch.Tensor:
    """Mean trajectory of each particle's primitive at its phase (linear interpolation).

    Args:
        means: padded mean trajectories :math:`(K, L, J)`.
        lengths: valid length of each, long :math:`(K,)`.
        primitive: primitive indices, long, any shape :math:`(...)`.
        phase: phases in ``[0, 1]`` with the shape of ``primitive``.

    Returns:
        angles with shape :math:`(..., J)`.
    """
    k, lmax, j = means.shape
    last = (lengths[primitive] - 1).clamp_min(0)
    pos = phase.clamp(0.0, 1.0) * last.to(phase.dtype)
    lo = pos.floor().long().clamp(max=lmax - 1)
    lo = torch.minimum(lo, last)
    hi = torch.minimum(lo + 1, last)
    frac = (pos - lo.to(pos.dtype)).unsqueeze(-1)
    flat = means.reshape(k * lmax, j)
    m_lo = rows(flat, primitive * lmax + lo)
    m_hi = rows(flat, primitive * lmax + hi)
    return m_lo + frac * (m_hi - m_lo)


class MixtureDynamics(DynamicsModel[MixtureState]):
    """The learned primitive mixture as particle dynamics, one discrete state per arm.

    Per frame and arm: the speed walks ``s ~ N(s_prev, sigma_s)`` (clamped positive);
    the phase advances by ``s / duration_k``; the angles take
    ``n = s (L_k - 1) / duration_k`` steps of the learned dynamics (blended with the
    mean trajectory's own step), are pulled towards the mean at the new phase, and get
    noise ``sqrt(n) B w``. When the phase reaches 1 the next primitive is drawn from
    the transition row and the phase restarts; static primitives hold their pose for
    a duration drawn from their duration statistics.

    Args:
        model: the learned :class:`~torchballet.learn.model.MotionModel`.
        config: hyper-parameters; defaults when ``None``.
        dtype: floating type of the particle tensors.
    """

    def __init__(
        self,
        model: MotionModel,
        config: MixtureConfig | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        config = config or MixtureConfig()
        if config.free_mode and config.free_from_model and model.free_mode is not None:
            config = config.with_free_mode(model.free_mode)
        self.config = config
        # The model validated its tensors when it was made (shapes, finiteness,
        # stochastic rows); the table is all the tracker reads of it.
        st = model.primitive_table(dtype)
        k = st.means.shape[0]
        trans = st.transitions
        initial = st.initial / st.initial.sum()
        # A row with no outgoing mass (a primitive seen only at sequence ends) restarts
        # from the initial distribution.
        row = trans.sum(-1, keepdim=True)
        trans = torch.where(row > 0, trans / row.clamp_min(1e-30), initial.expand(k, k))
        self.means = st.means
        self.lengths = st.lengths.clamp_min(1)
        self.A = st.A
        self.D = st.D
        self.B = st.B
        self.is_static = st.is_static
        self.transitions = trans
        self.initial = initial
        dur = st.duration_mean.clamp_min(1.0)
        self.duration = dur
        # Normalised-trajectory steps per frame at speed 1 (1 for one-pose primitives).
        steps = (self.lengths - 1).to(dtype) / dur
        self.steps_per_frame = torch.where(self.lengths > 1, steps, torch.ones_like(steps))
        # Spread of the speed drawn on entry: the learned speed spread for moves, the
        # relative duration spread for holds (a hold lasts duration_mean / s frames).
        rel_dur = st.duration_std.clamp_min(0) / dur
        self.entry_speed_std = torch.where(self.is_static, rel_dur, st.speed_std.clamp_min(0))
        self.n_primitives = int(k)
        self.n_joints = int(self.means.shape[-1])
        self.dtype = dtype
        # For locating poses on the mean trajectories: every point, and a log-prior
        # that gives each primitive's points one unit of mass (-inf on padding).
        lmax = self.means.shape[1]
        self._flat_means = self.means.reshape(k * lmax, -1)
        self._flat_sq = (self._flat_means**2).sum(-1)
        valid = torch.arange(lmax).unsqueeze(0) < self.lengths.unsqueeze(1)
        bias = (-self.lengths.to(dtype).log()).unsqueeze(1).expand(k, lmax)
        self._locate_bias = bias.masked_fill(~valid, -math.inf).reshape(k * lmax)
        self.bank = make_bank(self)

    def _draw_speed(self, primitive: torch.Tensor, generator: Generators) -> torch.Tensor:
        c = self.config
        z = G.randn(primitive.shape, generator, self.dtype)
        return (1.0 + self.entry_speed_std[primitive] * z).clamp(c.min_speed, c.max_speed)

    def initialize(
        self, init_angles: torch.Tensor, n_particles: int, generator: Generators = None
    ) -> MixtureState:
        """Particles around the initial angles, primitive and phase chosen softly.

        Each particle's primitive and phase are sampled with probability
        ``exp(-d^2 / (2 tau^2))`` over all points of all mean trajectories, ``d`` the
        distance to the initial angles of that arm, each primitive's points sharing one
        unit of mass (long primitives are not favoured).

        Args:
            init_angles: radians with shape :math:`(B, A, J)`.
            n_particles: ``P``.
            generator: source of randomness: one generator, or one per video.

        Returns:
            the :class:`MixtureState` with tensors :math:`(B, P, A, ...)`.
        """
        check_init_angles(init_angles, self.n_joints, n_particles)
        c = self.config
        init = init_angles.to(self.dtype)
        b, a, j = init.shape
        k, lmax, _ = self.means.shape
        d2 = ((init.reshape(b, a, 1, 1, j) - self.means) ** 2).sum(-1)  # (B, A, K, L)
        valid = torch.arange(lmax).unsqueeze(0) < self.lengths.unsqueeze(1)  # (K, L)
        logits = -d2 / (2 * c.init_temperature**2) - self.lengths.to(self.dtype).log().unsqueeze(1)
        logits = logits.masked_fill(~valid, -math.inf).reshape(b * a, k * lmax)
        probs = torch.softmax(logits, dim=-1)
        flat = G.by_video(
            lambda pr, g: torch.multinomial(pr, n_particles, replacement=True, generator=g),
            [a] * b, generator, probs,
        )  # each video's A rows with its own generator
        flat = flat.reshape(b, a, n_particles).transpose(1, 2)  # (B, P, A)
        prim = flat // lmax
        pos = (flat % lmax).to(self.dtype)
        last = (self.lengths[prim] - 1).to(self.dtype)
        jitter = G.rand(prim.shape, generator, self.dtype)
        one_pose = last < 1
        phase = torch.where(one_pose, jitter, (pos + jitter - 0.5) / last.clamp_min(1.0))
        phase = phase.clamp(0.0, 1.0 - 1e-4)
        noise = G.randn((b, n_particles, a, j), generator, self.dtype)
        angles = init.unsqueeze(1) + c.init_std * noise
        jumped = torch.zeros(prim.shape, dtype=torch.bool)
        speed = self._draw_speed(prim, generator)
        if not c.free_mode:
            return MixtureState(angles, prim, phase, speed, jumped)
        # Start at the switching chain's stationary share of free arms.
        share = c.free_enter / max(c.free_enter + c.free_leave, 1e-12)
        free = G.rand(prim.shape, generator, self.dtype) < share
        return MixtureState(angles, prim, phase, speed, jumped, free, torch.zeros_like(angles))

    def predict(self, state: MixtureState, generator: Generators = None) -> MixtureState:
        """Advance every particle and arm by one frame.

        Args:
            state: the particles, tensors :math:`(B, P, A, ...)`.
            generator: source of randomness: one generator, or one per video.

        Returns:
            the moved particles.
        """
        c = self.config
        th, k, ph, s = state.angles, state.primitive, state.phase, state.speed
        z_s = G.randn(s.shape, generator, s.dtype)
        s = (s + c.speed_walk_std * z_s).clamp(c.min_speed, c.max_speed)
        dphase = s / self.duration[k]
        ph_new = ph + dphase
        n = (s * self.steps_per_frame[k]).unsqueeze(-1)  # normalised steps this frame
        m_old = mean_at_phase(self.means, self.lengths, k, ph)
        m_new = mean_at_phase(self.means, self.lengths, k, ph_new)
        learned = torch.einsum("...ij,...j->...i", rows(self.A, k), th) + rows(self.D, k) - th
        step = c.dynamics_weight * n * learned + (1.0 - c.dynamics_weight) * (m_new - m_old)
        pred = th + step
        pred = pred + c.pull * (m_new - pred)
        w = G.randn(th.shape, generator, th.dtype)
        w2 = G.randn(th.shape, generator, th.dtype)
        noise = torch.einsum("...ij,...j->...i", rows(self.B, k), w) * (n.sqrt() * c.noise_scale)
        pred = pred + noise + c.min_noise_std * w2
        if c.free_fraction > 0:
            # A few particle-arms per frame ignore the primitive and random-walk, so the
            # cloud can follow motion the vocabulary does not explain.
            u = G.rand(k.shape, generator, th.dtype)
            w3 = G.randn(th.shape, generator, th.dtype)
            free = (u < c.free_fraction).unsqueeze(-1)
            pred = torch.where(free, th + c.free_std * w3, pred)
        if c.resync_distance > 0:
            # Particles far from their primitive's mean take the primitive and phase of
            # the nearest mean-trajectory point instead of being dragged back.
            far = (pred - m_new).norm(dim=-1) > c.resync_distance
            if bool(far.any()):
                n_far = G.counts_by_video(far) if G.is_per_video(generator) else None
                k_far, ph_far = G.by_video(self._locate, n_far, generator, pred[far])
                k = k.clone()
                k[far] = k_far
                ph_new = ph_new.clone()
                ph_new[far] = ph_far
                s = s.clone()
                s[far] = G.by_video(self._draw_speed, n_far, generator, k_far)
        # Section 3.5: at a primitive's end the next is drawn from the transition row.
        ended = ph_new >= 1.0
        if bool(ended.any()):
            n_end = G.counts_by_video(ended) if G.is_per_video(generator) else None
            k_old = k[ended]
            k_next = G.by_video(
                lambda rows, g: torch.multinomial(rows, 1, generator=g).squeeze(-1),
                n_end, generator, rows(self.transitions, k_old),
            )
            carry = (ph_new[ended] - 1.0) * self.duration[k_old] / self.duration[k_next]
            if c.entry_window > 0:
                carry = carry + G.by_video(
                    self._entry_phase, n_end, generator, pred[ended], k_next
                )
            k = k.clone()
            k[ended] = k_next
            ph_new = ph_new.clone()
            ph_new[ended] = carry.clamp(0.0, 1.0 - 1e-4)
            s = s.clone()
            s[ended] = G.by_video(self._draw_speed, n_end, generator, k_next)
        if c.relocate_fraction > 0:
            k, ph_new, s = self._relocate(pred, k, ph_new, s, generator)
        jumped = torch.zeros(k.shape, dtype=torch.bool)
        if c.jump_fraction > 0:
            pred, k, ph_new, s, jumped = self._jump(pred, k, ph_new, s, generator)
        if not c.free_mode or state.free is None or state.velocity is None:
            return MixtureState(pred, k, ph_new, s, jumped)
        return self._free_step(state, MixtureState(pred, k, ph_new, s, jumped), generator)

    def _free_step(
        self, old: MixtureState, on: MixtureState, generator: Generators
    ) -> MixtureState:
        """Switch arms between the model and the free mode; move the free ones.

        ``old`` is the state before this frame, ``on`` its on-model prediction. A free
        arm takes a constant-velocity step; an arm that leaves the free mode keeps its
        free-mode angles and takes the primitive and phase of a mean point near them.
        """
        c = self.config
        assert old.free is not None and old.velocity is not None
        th = old.angles
        u = G.rand(old.free.shape, generator, th.dtype)
        z_v = G.randn(th.shape, generator, th.dtype)
        z_p = G.randn(th.shape, generator, th.dtype)
        v_free = old.velocity + c.free_velocity_std * z_v
        th_free = th + v_free + c.free_position_std * z_p
        # The switching chain: on -> free w.p. free_enter, free -> on w.p. free_leave.
        free = torch.where(old.free, u >= c.free_leave, u < c.free_enter)
        back = old.free & ~free  # rejoin the model this frame
        angles = torch.where((free | back).unsqueeze(-1), th_free, on.angles)
        k, ph, s = on.primitive, on.phase, on.speed
        idx = back.reshape(-1).nonzero().squeeze(1)
        if idx.numel() > 0:
            n_back = G.counts_by_video(back) if G.is_per_video(generator) else None
            k_r, ph_r = G.by_video(
                self._locate, n_back, generator,
                angles.reshape(-1, th.shape[-1]).index_select(0, idx),
            )
            s_r = G.by_video(self._draw_speed, n_back, generator, k_r)
            k = k.reshape(-1).clone().index_copy_(0, idx, k_r).reshape(k.shape)
            ph = ph.reshape(-1).clone().index_copy_(0, idx, ph_r).reshape(ph.shape)
            s = s.reshape(-1).clone().index_copy_(0, idx, s_r).reshape(s.shape)
        velocity = torch.where(free.unsqueeze(-1), v_free, angles - th)
        # A free arm's angles do not come from the jump proposal: no jump correction.
        jumped = None if on.jumped is None else on.jumped & ~(free | back)
        return MixtureState(angles, k, ph, s, jumped, free, velocity)

    @property
    def resamples_in_refine(self) -> bool:  # type: ignore[override]
        """True with annealed layers (:func:`~torchballet.track.proposals.anneal`)."""
        return self.config.anneal_layers > 0

    def log_weight_correction(self, state: MixtureState) -> torch.Tensor | None:
        """Importance factors of the jump and gradient proposals, log, :math:`(B, P, A)`.

        The particles are drawn from ``q = (1 - f) p_dyn + f u`` (``f`` the
        ``jump_fraction``, ``u`` the uniform model states) while the prior is
        ``(1 - r) p_dyn + r u`` (``r`` the ``jump_prior``); labelling each draw by its
        component, the weight factor is ``r / f`` for jumped particle-arms and
        ``(1 - r) / (1 - f)`` for the others. The gradient refinement of free arms
        adds its own factor (:meth:`refine`). ``None`` when neither applies.

        Args:
            state: particles from :meth:`predict` (and :meth:`refine`).

        Returns:
            log factors to add to the per-arm log-likelihoods, or ``None``.
        """
        c = self.config
        r = c.jump_prior
        f = c.jump_fraction
        out = state.proposal_log_weight
        if r is None or f <= 0 or r == f or state.jumped is None:
            return out
        stay = math.log1p(-r) - math.log1p(-f) if r < 1 and f < 1 else 0.0
        jump = math.log(r) - math.log(f)
        fix = torch.where(
            state.jumped,
            torch.tensor(jump, dtype=state.phase.dtype),
            torch.tensor(stay, dtype=state.phase.dtype),
        )
        if out is None:
            return fix
        if state.image_jumped is None:
            return fix + out
        # An arm re-drawn from the bank discarded its prediction: only its own factor.
        return torch.where(state.image_jumped, out, fix + out)

    def refine(
        self,
        state: MixtureState,
        previous: MixtureState,
        frame: FrameScore,
        generator: Generators = None,
    ) -> MixtureState:
        """Proposals from this frame: gradient drift of free arms, then image jumps.

        See :func:`~torchballet.track.proposals.gradient_drift` (``gradient_steps``) and
        :func:`~torchballet.track.proposals.image_jump`
        (``image_jump_fraction``); both record exact importance factors.

        Args:
            state: the prediction from ``previous``.
            previous: the particles before :meth:`predict`.
            frame: this frame's per-arm log-likelihood and its gradient.
            generator: the source of randomness.

        Returns:
            the refined state.
        """
        state = gradient_drift(self, state, previous, frame.grad)
        if self.config.image_jump_fraction > 0:
            state = image_jump(self, state, frame, generator)
        if self.config.anneal_layers > 0:
            state = anneal(self, state, frame, generator)
        return state

    def _relocate(
        self,
        th: torch.Tensor,
        k: torch.Tensor,
        ph: torch.Tensor,
        s: torch.Tensor,
        generator: Generators,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Give a ``relocate_fraction`` of particle-arms the primitive and phase near their pose."""
        u = G.rand(k.shape, generator, th.dtype)
        # Flat indices of the chosen particle-arms (index_select / index_copy are much
        # cheaper than boolean masking on CPU).
        chosen = u < self.config.relocate_fraction
        idx = chosen.reshape(-1).nonzero().squeeze(1)
        if idx.numel() == 0:
            return k, ph, s
        n_r = G.counts_by_video(chosen) if G.is_per_video(generator) else None
        k_r, ph_r = G.by_video(
            self._locate, n_r, generator, th.reshape(-1, th.shape[-1]).index_select(0, idx)
        )
        k_flat, ph_flat, s_flat = k.reshape(-1), ph.reshape(-1), s.reshape(-1)
        k_old = k_flat.index_select(0, idx)
        # A particle that stays in its primitive keeps its speed; a new one draws one.
        s_new = torch.where(
            k_r != k_old,
            G.by_video(self._draw_speed, n_r, generator, k_r),
            s_flat.index_select(0, idx),
        )
        return (
            k_flat.clone().index_copy_(0, idx, k_r).reshape(k.shape),
            ph_flat.clone().index_copy_(0, idx, ph_r).reshape(ph.shape),
            s_flat.clone().index_copy_(0, idx, s_new).reshape(s.shape),
        )

    def _jump(
        self,
        th: torch.Tensor,
        k: torch.Tensor,
        ph: torch.Tensor,
        s: torch.Tensor,
        generator: Generators,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Move a ``jump_fraction`` of particle-arms to random model states (recovery)."""
        c = self.config
        u = G.rand(k.shape, generator, th.dtype)
        n_prim = self.means.shape[0]
        k_j = G.randint(0, n_prim, k.shape, generator)
        ph_j = G.rand(k.shape, generator, th.dtype) * (1.0 - 1e-4)
        th_j = mean_at_phase(self.means, self.lengths, k_j, ph_j)
        th_j = th_j + c.init_std * G.randn(th.shape, generator, th.dtype)
        s_j = self._draw_speed(k_j, generator)
        jump = u < c.jump_fraction
        return (
            torch.where(jump.unsqueeze(-1), th_j, th),
            torch.where(jump, k_j, k),
            torch.where(jump, ph_j, ph),
            torch.where(jump, s_j, s),
            jump,
        )

    def _locate(
        self, angles: torch.Tensor, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Primitive and phase sampled by closeness to the mean points, ``(N, J)`` -> ``(N,)``."""
        c = self.config
        k, lmax, j = self.means.shape
        a = angles.reshape(-1, j).to(self.dtype)
        # Squared distances to every mean point as one matrix product, (N, K * L).
        d2 = (a * a).sum(-1, keepdim=True) - 2.0 * a @ self._flat_means.T + self._flat_sq
        logits = -d2.clamp_min(0.0) / (2 * c.init_temperature**2) + self._locate_bias
        flat = categorical(torch.softmax(logits, -1), generator)
        prim = flat // lmax
        last = (self.lengths[prim] - 1).to(angles.dtype)
        phase = (flat % lmax).to(angles.dtype) / last.clamp_min(1.0)
        return prim, phase.clamp(0.0, 1.0 - 1e-4)

    def _entry_phase(
        self, angles: torch.Tensor, primitive: torch.Tensor, generator: torch.Generator | None
    ) -> torch.Tensor:
        """Entry phase in ``[0, entry_window]`` matching the pose, ``(N, J)`` -> ``(N,)``.

        Sampled with probability ``exp(-d^2 / (2 tau^2))`` over the first points of the
        new primitive's mean, so a move entered from a pose slightly along it starts
        there rather than being dragged back to its first frame.
        """
        c = self.config
        lmax = self.means.shape[1]
        last = (self.lengths[primitive] - 1).clamp_min(1).to(angles.dtype)  # (N,)
        pos = torch.arange(lmax, dtype=angles.dtype)  # (L,)
        ph = pos.unsqueeze(0) / last.unsqueeze(1)  # (N, L)
        means = rows(self.means, primitive)  # (N, L, J)
        d2 = ((means - angles.unsqueeze(1)) ** 2).sum(-1)
        ok = (ph <= c.entry_window) & (pos.unsqueeze(0) <= last.unsqueeze(1))
        logits = (-d2 / (2 * c.init_temperature**2)).masked_fill(~ok, -math.inf)
        pick = torch.multinomial(torch.softmax(logits, -1), 1, generator=generator).squeeze(-1)
        one_pose = self.lengths[primitive] <= 1
        return torch.where(one_pose, torch.zeros_like(last), pick.to(angles.dtype) / last)

    def angles(self, state: MixtureState) -> torch.Tensor:
        """Joint angles :math:`(B, P, A, J)` of the particles."""
        return state.angles

    def primitive(self, state: MixtureState) -> torch.Tensor:
        """Primitive index per particle and arm, long :math:`(B, P, A)`."""
        return state.primitive

    def primitive_probs(self, state: MixtureState, weights: torch.Tensor) -> torch.Tensor:
        """Weighted share of each arm's particles in each primitive, :math:`(B, A, K)`.

        Free-mode particles count for no primitive, so each row sums to ``1 - free``.

        Args:
            state: the weighted particles.
            weights: normalised per-arm weights :math:`(B, P, A)`.
        """
        b, _, a = weights.shape
        if state.free is not None:  # free arms belong to no primitive
            weights = weights.masked_fill(state.free, 0.0)
        prim = state.primitive.transpose(1, 2)  # (B, A, P)
        out = torch.zeros(b, a, self.n_primitives, dtype=weights.dtype)
        return out.scatter_add_(2, prim, weights.transpose(1, 2).contiguous())

    def free_probs(self, state: MixtureState, weights: torch.Tensor) -> torch.Tensor | None:
        """Weighted share of each arm's particles in the free mode, :math:`(B, A)`.

        Args:
            state: the weighted particles.
            weights: normalised per-arm weights :math:`(B, P, A)`.
        """
        if state.free is None:
            return None
        return (weights * state.free.to(weights.dtype)).sum(1)
