"""The arm tracker: batched CONDENSATION with the learned motion model as prior.

:class:`Tracker` takes a :class:`~torchballet.learn.model.MotionModel`, a measurement
model (the image likelihood for video, :class:`~torchballet.likelihood.angles.AngleLikelihood`
for noisy mocap) and tracks ``B`` sequences at once, one frame at a time, so memory
grows with ``T`` only by the per-frame outputs gathered in :class:`TrackResult`.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Iterable, Iterator, Mapping, Sized
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet._checks import MAX_RADIANS, as_float_tensor, check_finite
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel
from torchballet.track.constant_velocity import ConstantVelocityConfig, ConstantVelocityDynamics
from torchballet.track.contracts import DynamicsModel, FrameScore, MeasurementModel
from torchballet.track.filter import StepResult, condensation_step
from torchballet.track.generators import video_generators
from torchballet.track.mixture import MixtureConfig, MixtureDynamics
from torchballet.track.resampling import get_resampler
from torchballet.track.result import TrackResult, segments_from_probs

__all__ = ["Tracker", "TrackResult", "segments_from_probs"]

_DYNAMICS = ("mixture", "constant_velocity")

def _to_float_frames(x: torch.Tensor, where: str = "the video") -> torch.Tensor:
    """uint8 scaled to ``[0, 1]``; floats as they are; anything else refused."""
    if x.dtype == torch.uint8:
        return x.float().div_(255.0)
    if x.is_floating_point():
        return x
    raise ValueRangeError(
        f"{where} has dtype {x.dtype}: give uint8 (0-255) or floating point "
        f"(frames in [0, 1], angles in radians)"
    )


def _frame_source(video: Any, ndim: int) -> tuple[Iterator[torch.Tensor], int | None, int | None]:
    """``(iterator of (B, ...) per-frame observations, B or None, T or None)``."""
    if isinstance(video, (str, Path)):
        from torchballet.data.video import iter_frames

        return (f.unsqueeze(0) for f in iter_frames(video)), 1, None
    if isinstance(video, np.ndarray):
        video = torch.from_numpy(video)
    if isinstance(video, torch.Tensor):
        x = _to_float_frames(video)
        if x.dim() == ndim + 1:
            x = x.unsqueeze(0)
        elif x.dim() != ndim + 2:
            raise ShapeError(
                f"observations must have {ndim + 1} dims (T, ...) or {ndim + 2} dims "
                f"(B, T, ...) for this likelihood, got shape {tuple(video.shape)}"
            )
        if x.shape[0] == 0 or x.shape[1] == 0:
            raise ValueRangeError(f"the video has no frames (shape {tuple(video.shape)})")
        return (x[:, t] for t in range(x.shape[1])), int(x.shape[0]), int(x.shape[1])
    if isinstance(video, Iterable) and not isinstance(video, (Mapping, bytes)):
        it = iter(video)

        def items() -> Iterator[torch.Tensor]:
            for i, f in enumerate(it):
                try:
                    f = torch.as_tensor(f)
                except (TypeError, ValueError, RuntimeError):
                    raise ShapeError(
                        f"frame {i} is a {type(f).__name__}, not an array of numbers"
                    ) from None
                f = _to_float_frames(f, f"frame {i}")
                if f.dim() == ndim:
                    f = f.unsqueeze(0)
                elif f.dim() != ndim + 1:
                    raise ShapeError(
                        f"frame {i} must have {ndim} dims or {ndim + 1} (B, ...), "
                        f"got shape {tuple(f.shape)}"
                    )
                yield f

        n = len(video) if isinstance(video, Sized) else None
        return items(), None, n
    raise ShapeError(
        f"video must be a tensor, an array, a file path or an iterable of frames, "
        f"got {type(video).__name__}"
    )



class Tracker:
    """Track both arms of ``B`` videos with a batched particle filter.

    Hyper-parameters only; nothing is computed until :meth:`track`. The tracker
    talks to the likelihood and the dynamics only through the contracts of
    :mod:`torchballet.track.contracts`.

    Args:
        model: the learned motion model (only its tensors are read).
        likelihood: a :class:`~torchballet.track.contracts.MeasurementModel` (the
            image likelihood for video, ``AngleLikelihood`` for noisy mocap).
        n_particles: ``P``.
        dynamics: ``"mixture"`` (the learned primitives), ``"constant_velocity"``,
            or a :class:`~torchballet.track.contracts.DynamicsModel` instance.
        resampling: a scheme of :mod:`torchballet.track.resampling`.
        ess_threshold: resample a video's particles when ESS < ``ess_threshold * P``.
        seed: seed of the tracker's own generator, reset at every :meth:`track` call.
        mixture_config: hyper-parameters of the mixture dynamics.
        cv_config: hyper-parameters of the constant-velocity dynamics.
        factor_arms: weight and resample each arm's particles on its own (the
            contracts' likelihood and dynamics factorise over the arms, so ``P``
            particles per arm cover ``P^2`` joint poses); ``False`` weights whole
            particles by the joint log-likelihood.

    Example:
        >>> from torchballet.likelihood.angles import AngleLikelihood
        >>> from torchballet.learn.model import MotionModel, Primitive
        >>> prim = Primitive("a", "dynamic", torch.zeros(5, 4), torch.eye(4),
        ...                  torch.zeros(4), 0.01 * torch.eye(4), 5.0, 1.0)
        >>> model = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=30.0)
        >>> tr = Tracker(model, AngleLikelihood(0.1), n_particles=32)
        >>> tr.track(torch.zeros(6, 2, 4), torch.zeros(2, 4)).angles.shape
        torch.Size([1, 6, 2, 4])
    """

    def __init__(
        self,
        model: MotionModel,
        likelihood: MeasurementModel,
        n_particles: int = 512,
        dynamics: str | DynamicsModel[Any] = "mixture",
        resampling: str = "systematic",
        ess_threshold: float = 0.5,
        seed: int = 0,
        mixture_config: MixtureConfig | None = None,
        cv_config: ConstantVelocityConfig | None = None,
        factor_arms: bool = True,
    ) -> None:
        self.model = model
        self.likelihood = likelihood
        self.n_particles = n_particles
        self.dynamics = dynamics
        self.resampling = resampling
        self.ess_threshold = ess_threshold
        self.seed = seed
        self.mixture_config = mixture_config
        self.cv_config = cv_config
        self.factor_arms = factor_arms

    def __repr__(self) -> str:
        dyn = self.dynamics if isinstance(self.dynamics, str) else type(self.dynamics).__name__
        return (
            f"Tracker(likelihood={type(self.likelihood).__name__}, dynamics={dyn!r}, "
            f"n_particles={self.n_particles}, K={self.model.n_primitives}, seed={self.seed})"
        )

    def _validate(self) -> None:
        p = self.n_particles
        if isinstance(p, bool) or not isinstance(p, int) or p < 1:
            raise ConfigError(f"n_particles must be a positive int, got {p!r}")
        if isinstance(self.dynamics, str):
            if self.dynamics not in _DYNAMICS:
                raise ConfigError(
                    f"unknown dynamics {self.dynamics!r}; valid: {', '.join(_DYNAMICS)} "
                    f"or a DynamicsModel"
                )
        elif not isinstance(self.dynamics, DynamicsModel):
            raise ConfigError(
                f"dynamics must be a name or a DynamicsModel, got {type(self.dynamics).__name__}"
            )
        if not isinstance(self.likelihood, MeasurementModel):
            raise ConfigError(
                "likelihood must implement torchballet.track.contracts.MeasurementModel, "
                f"got {type(self.likelihood).__name__}"
            )
        get_resampler(self.resampling)
        if not 0.0 <= self.ess_threshold <= 1.0:
            raise ConfigError(f"ess_threshold must be in [0, 1], got {self.ess_threshold}")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ConfigError(f"seed must be an int in [0, 2**63), got {seed!r}")

    def _init_angles(self, init_angles: Any) -> torch.Tensor:
        """``init_angles`` checked and shaped :math:`(B, 2, J)`."""
        j = self.model.n_joints
        init = as_float_tensor(init_angles, "init_angles")
        if init.dim() == 2:
            init = init.unsqueeze(0)
        if init.dim() != 3 or tuple(init.shape[1:]) != (2, j):
            raise ShapeError(
                f"init_angles must have shape (A=2, J={j}) or (B, 2, {j}), got "
                f"{tuple(as_float_tensor(init_angles, 'init_angles').shape)}"
            )
        check_finite(init, "init_angles")
        big = float(init.abs().max()) if init.numel() else 0.0
        if big > MAX_RADIANS:
            raise ValueRangeError(
                f"init_angles must be radians; got a value of magnitude {big:.3g} "
                f"(more than {MAX_RADIANS:g} rad: degrees, or a parsing mistake?)"
            )
        return init

    def _make_dynamics(self) -> DynamicsModel[Any]:
        if not isinstance(self.dynamics, str):
            return self.dynamics
        if self.dynamics == "mixture":
            return MixtureDynamics(self.model, self.mixture_config)
        return ConstantVelocityDynamics(self.cv_config, n_joints=self.model.n_joints)

    def track(
        self,
        video: Any,
        init_angles: Any = None,
        progress: bool | None = None,
        keep_history: bool = False,
    ) -> TrackResult:
        """Track the arms through every frame.

        Args:
            video: frames :math:`(T, 3, H, W)` or :math:`(B, T, 3, H, W)` (float in
                ``[0, 1]`` or uint8), a video file path, or an iterable of frames
                :math:`(3, H, W)` / :math:`(B, 3, H, W)`. With an angle likelihood the
                observations are :math:`(T, A, J)` or :math:`(B, T, A, J)` instead.
            init_angles: the pose in the first frame, radians, :math:`(A, J)` (shared
                by all videos) or :math:`(B, A, J)`; ``None`` asks the likelihood to
                find it (``MeasurementModel.initial_pose``; the image likelihood
                searches the model's learned poses).
            progress: show a tqdm bar; ``None`` shows it for 300+ frames on a terminal.
            keep_history: keep every frame's :class:`StepResult` in
                ``TrackResult.history`` (memory grows with ``T * P``).

        The likelihood's ``initialize`` is called once, on the first frames at the
        initial poses (the image likelihood learns its appearance there).

        Returns:
            the :class:`TrackResult`.

        Raises:
            ShapeError: wrong shapes, or ``B`` of ``init_angles`` and ``video`` differ.
            ValueRangeError: NaN in ``init_angles``, or an empty video.
            ConfigError: invalid hyper-parameters.
        """
        self._validate()
        lik = self.likelihood
        dyn = self._make_dynamics()
        j = self.model.n_joints
        init = None if init_angles is None else self._init_angles(init_angles)
        frames, b_video, n_frames = _frame_source(video, int(lik.observation_ndim))
        p = self.n_particles
        # One generator, or one per video (Generators) for the built-in dynamics; the
        # contract's annotation still names one generator.
        gen: Any = torch.Generator().manual_seed(int(self.seed))
        per_arm = bool(self.factor_arms)

        def score(s: Any, obs: Any) -> torch.Tensor:
            fix = dyn.log_weight_correction(s)
            angles = dyn.angles(s)
            want = tuple(angles.shape[:3]) if per_arm else tuple(angles.shape[:2])
            ll = lik.log_likelihood_arms(angles, obs) if per_arm else lik.log_likelihood(
                angles, obs
            )
            if not isinstance(ll, torch.Tensor) or tuple(ll.shape) != want:
                got = tuple(ll.shape) if isinstance(ll, torch.Tensor) else type(ll).__name__
                name = "log_likelihood_arms" if per_arm else "log_likelihood"
                raise ShapeError(
                    f"{type(lik).__name__}.{name} returned shape {got}, expected {want}"
                )
            if fix is None:
                return ll
            return ll + (fix if per_arm else fix.sum(-1)).to(ll.dtype)

        def step(s: Any, obs: Any) -> Any:
            pred = dyn.predict(s, gen)
            frame = FrameScore(functools.partial(arms, obs=obs), functools.partial(grad, obs=obs),
                               functools.partial(proposal, obs=obs))
            return dyn.refine(pred, s, frame, gen)

        def arms(angles: torch.Tensor, obs: Any) -> torch.Tensor:
            return lik.log_likelihood_arms(angles, obs)

        def proposal(angles: torch.Tensor, obs: Any) -> torch.Tensor:
            return lik.proposal_log_likelihood_arms(angles, obs)

        def grad(angles: torch.Tensor, obs: Any) -> torch.Tensor:
            with torch.enable_grad():
                x = angles.detach().requires_grad_(True)
                (g,) = torch.autograd.grad(lik.log_likelihood_arms(x, obs).sum(), x)
            return g

        show = (
            progress
            if progress is not None
            else bool(n_frames is not None and n_frames >= 300 and sys.stderr.isatty())
        )
        bar = None
        if show:
            from tqdm.auto import tqdm

            bar = tqdm(total=n_frames, desc="tracking", unit="frame")

        angles_out: list[torch.Tensor] = []
        probs_out: list[torch.Tensor] = []
        free_out: list[torch.Tensor] = []
        ess_out: list[torch.Tensor] = []
        degen_out: list[torch.Tensor] = []
        conf_out: list[torch.Tensor] = []
        history: list[StepResult] | None = [] if keep_history else None
        state: Any = None
        lw = torch.empty(0)
        log_evidence = torch.zeros(0)
        for t, frame in enumerate(frames):
            b = int(frame.shape[0])
            if t == 0:
                if init is None:
                    init = self._init_angles(lik.initial_pose(frame, self.model))
                if b_video is not None and b != b_video:
                    raise ShapeError(f"frame batch {b} differs from video batch {b_video}")
                if init.shape[0] == 1 and b > 1:
                    init = init.expand(b, 2, j)
                if init.shape[0] != b:
                    raise ShapeError(
                        f"init_angles has B={init.shape[0]} but the video has B={b}; give one "
                        f"(A, J) pose for all or one per video"
                    )
                lik.initialize(frame, init)
                if b > 1 and isinstance(self.dynamics, str):
                    # One generator per video, each seeded with ``seed``: every video
                    # draws as it would alone, whatever its batch-mates (the built-in
                    # dynamics and the resampling take one per video).
                    gen = video_generators(int(self.seed), b)
                state = dyn.initialize(init, p, gen)
                lw = torch.full((b, p, 2) if per_arm else (b, p), -math.log(p))
                log_evidence = torch.zeros(b, dtype=torch.float64)
            elif init is None or b != init.shape[0]:
                had = None if init is None else init.shape[0]
                raise ShapeError(f"frame {t} has batch {b}, earlier frames had {had}")
            try:
                obs = lik.prepare(frame)
            except (ValueRangeError, ShapeError) as exc:
                raise type(exc)(f"frame {t}: {exc}") from None
            res = condensation_step(
                state,
                lw,
                log_likelihood=functools.partial(score, obs=obs),
                predict=None if t == 0 else functools.partial(step, obs=obs),
                resampler=self.resampling,
                ess_threshold=1.0 if dyn.resamples_in_refine else self.ess_threshold,
                generator=gen,
            )
            w = res.log_weights.exp().to(torch.float32)  # (B, P) or (B, P, A)
            if w.dim() == 2:
                w = w.unsqueeze(-1).expand(b, p, 2)
            particles = dyn.angles(res.state).float()
            # The likelihood knows the angles' topology (wrap, Euler branches): it
            # averages on the branch of the previous estimate.
            assert init is not None
            prev = angles_out[-1] if angles_out else init.float()
            angles_out.append(lik.posterior_mean(particles, w, prev))
            pr = dyn.primitive_probs(res.state, w)
            if pr is not None:
                probs_out.append(pr)
            fr = dyn.free_probs(res.state, w)
            if fr is not None:
                free_out.append(fr)
            ess = res.ess.float()
            ess_out.append(ess.amin(-1) if ess.dim() == 2 else ess)
            degen = res.degenerate
            degen_out.append(degen.any(-1) if degen.dim() == 2 else degen)
            dead = degen if degen.dim() == 2 else degen.unsqueeze(-1).expand(b, 2)
            conf = lik.confidence(particles, w).masked_fill(dead, 0.0)
            conf_out.append(conf)
            lik.update(frame, angles_out[-1], conf)
            log_evidence = log_evidence + res.log_evidence.double()
            state, lw = res.next_state, res.next_log_weights
            if history is not None:
                history.append(res)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if not angles_out:
            raise ValueRangeError("the video has no frames")

        angles = torch.stack(angles_out, dim=1)
        probs = torch.stack(probs_out, dim=1) if probs_out else None
        segments = (
            segments_from_probs(probs)
            if probs is not None
            else [[[], []] for _ in range(angles.shape[0])]
        )
        return TrackResult(
            angles=angles,
            keypoints=lik.keypoints(angles),
            primitive_probs=probs,
            segments=segments,
            ess=torch.stack(ess_out, dim=1),
            log_evidence=log_evidence,
            degenerate=torch.stack(degen_out, dim=1),
            free_probs=torch.stack(free_out, dim=1) if free_out else None,
            confidence=torch.stack(conf_out, dim=1),
            history=history,
        )
