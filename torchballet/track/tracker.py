"""The arm tracker: batched CONDENSATION with the learned motion model as prior.

:class:`Tracker` takes a :class:`~torchballet.learn.model.MotionModel`, a measurement
model (the image likelihood for video, :class:`~torchballet.likelihood.angles.AngleLikelihood`
for noisy mocap) and tracks ``B`` sequences at once, one frame at a time, so memory
grows with ``T`` only by the per-frame outputs gathered in :class:`TrackResult`.
"""

from __future__ import annotations

import inspect
import math
import sys
from collections.abc import Callable, Iterable, Iterator, Sized
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet._checks import as_float_tensor, check_finite
from torchballet.body.camera import keypoints_2d
from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel
from torchballet.track.dynamics import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    MixtureConfig,
    MixtureDynamics,
)
from torchballet.track.filter import MeasurementModel, arm_factored_step, condensation_step
from torchballet.track.resampling import get_resampler

__all__ = ["Tracker", "TrackResult", "segments_from_probs"]

#: Per video, per arm, the runs ``(start, end, k)`` of the most probable primitive.
Segments = list[list[list[tuple[int, int, int]]]]

_DYNAMICS = ("mixture", "constant_velocity")


@dataclass
class TrackResult:
    """What the tracker returns for ``B`` sequences of ``T`` frames.

    Attributes:
        angles: posterior-mean joint angles, radians, :math:`(B, T, A, J)`.
        keypoints: shoulder, elbow and wrist pixels :math:`(B, T, A, 3, 2)`, or ``None``
            when the likelihood has no ``body`` and ``camera``.
        primitive_probs: likelihood-weighted share of particles in each primitive,
            :math:`(B, T, A, K)` (the paper's Fig. 6); ``None`` for constant velocity.
        segments: per video, per arm, runs ``(start, end, k)`` (end exclusive) of the
            most probable primitive; empty lists for constant velocity.
        ess: effective sample size after weighting, :math:`(B, T)` (the smaller of the
            two arms' when they are weighted separately).
        log_evidence: ``log p(z_1..z_T)`` summed over non-degenerate frames, :math:`(B,)`.
        degenerate: frames where every particle (of an arm, when weighted separately)
            had likelihood 0, bool :math:`(B, T)`.
    """

    angles: torch.Tensor
    keypoints: torch.Tensor | None
    primitive_probs: torch.Tensor | None
    segments: Segments
    ess: torch.Tensor
    log_evidence: torch.Tensor
    degenerate: torch.Tensor

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.angles.shape[1])


def segments_from_probs(primitive_probs: torch.Tensor) -> Segments:
    """Segments from primitive probabilities: the argmax per frame, equal runs merged.

    Args:
        primitive_probs: :math:`(B, T, A, K)`.

    Returns:
        per video, per arm, a list of ``(start, end, k)`` covering ``0..T``.

    Example:
        >>> p = torch.tensor([[1., 0.], [1., 0.], [0., 1.]]).view(1, 3, 1, 2)
        >>> segments_from_probs(p)
        [[[(0, 2, 0), (2, 3, 1)]]]
    """
    best = primitive_probs.argmax(-1)  # (B, T, A)
    out: Segments = []
    for b in range(best.shape[0]):
        arms = []
        for a in range(best.shape[2]):
            vals, counts = torch.unique_consecutive(best[b, :, a], return_counts=True)
            ends = torch.cumsum(counts, 0).tolist()
            starts = [0, *ends[:-1]]
            arms.append([(int(s), int(e), int(v)) for s, e, v in zip(starts, ends, vals.tolist())])
        out.append(arms)
    return out


def _to_float_frames(x: torch.Tensor) -> torch.Tensor:
    if x.dtype == torch.uint8:
        return x.float().div_(255.0)
    return x if x.is_floating_point() else x.float()


def _frame_source(video: Any, ndim: int) -> tuple[Iterator[torch.Tensor], int | None, int | None]:
    """``(iterator of (B, ...) per-frame observations, B or None, T or None)``."""
    if isinstance(video, (str, Path)):
        from torchballet.render.io import iter_frames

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
    if isinstance(video, Iterable):
        it = iter(video)

        def items() -> Iterator[torch.Tensor]:
            for i, f in enumerate(it):
                f = _to_float_frames(torch.as_tensor(f))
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

    Hyper-parameters only; nothing is computed until :meth:`track`.

    Args:
        model: the learned motion model (only its tensors are read).
        likelihood: a measurement model with ``prepare`` and ``log_likelihood``
            (optionally ``fit_appearance``, ``body``, ``camera``, ``observation_ndim``).
        n_particles: ``P``.
        dynamics: ``"mixture"`` (the learned primitives) or ``"constant_velocity"``.
        distortion: passed to ``likelihood.log_likelihood`` when it takes it (the
            paper's distortion factor of the image likelihood).
        resampling: a scheme of :mod:`torchballet.track.resampling`.
        ess_threshold: resample a video's particles when ESS < ``ess_threshold * P``.
        seed: seed of the tracker's own generator, reset at every :meth:`track` call.
        mixture_config: hyper-parameters of the mixture dynamics.
        cv_config: hyper-parameters of the constant-velocity dynamics.
        factor_arms: weight and resample each arm's particles on its own (both the
            dynamics and the likelihood factorise over the arms, so ``P`` particles
            per arm cover ``P^2`` joint poses). ``None`` does so whenever the likelihood
            gives per-arm scores (``log_likelihood_arms``, or per-limb ``terms`` as
            :class:`~torchballet.likelihood.image.ImageLikelihood` has); ``False``
            always weights whole particles.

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
        dynamics: str = "mixture",
        distortion: bool = True,
        resampling: str = "systematic",
        ess_threshold: float = 0.5,
        seed: int = 0,
        mixture_config: MixtureConfig | None = None,
        cv_config: ConstantVelocityConfig | None = None,
        factor_arms: bool | None = None,
    ) -> None:
        self.model = model
        self.likelihood = likelihood
        self.n_particles = n_particles
        self.dynamics = dynamics
        self.distortion = distortion
        self.resampling = resampling
        self.ess_threshold = ess_threshold
        self.seed = seed
        self.mixture_config = mixture_config
        self.cv_config = cv_config
        self.factor_arms = factor_arms

    def _validate(self) -> None:
        if not (isinstance(self.n_particles, int) and self.n_particles >= 1):
            raise ConfigError(f"n_particles must be a positive int, got {self.n_particles!r}")
        if self.dynamics not in _DYNAMICS:
            raise ConfigError(f"unknown dynamics {self.dynamics!r}; valid: {', '.join(_DYNAMICS)}")
        get_resampler(self.resampling)
        if not 0.0 <= self.ess_threshold <= 1.0:
            raise ConfigError(f"ess_threshold must be in [0, 1], got {self.ess_threshold}")
        for name in ("prepare", "log_likelihood"):
            if not callable(getattr(self.likelihood, name, None)):
                raise ConfigError(f"the likelihood has no {name}() method")

    def _make_dynamics(self) -> MixtureDynamics | ConstantVelocityDynamics:
        if self.dynamics == "mixture":
            return MixtureDynamics(self.model, self.mixture_config)
        return ConstantVelocityDynamics(self.cv_config, n_joints=self.model.n_joints)

    def _likelihood_kwargs(self) -> dict[str, Any]:
        try:
            params = inspect.signature(self.likelihood.log_likelihood).parameters
        except (TypeError, ValueError):
            return {}
        takes = "distortion" in params or any(
            p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()
        )
        return {"distortion": self.distortion} if takes else {}

    def _arm_scorer(
        self, kwargs: dict[str, Any]
    ) -> Callable[[torch.Tensor, Any], torch.Tensor] | None:
        """Per-arm log-likelihood ``(angles (B, P, A, J), obs) -> (B, P, A)``, if any."""
        lik = self.likelihood
        per_arm = getattr(lik, "log_likelihood_arms", None)
        if callable(per_arm):
            return lambda a, o: per_arm(a, o, **kwargs)
        terms = getattr(lik, "terms", None)
        if not callable(terms):
            return None
        from torchballet.likelihood.distortion import apply_distortion

        distortion = self.distortion

        def score(angles: torch.Tensor, obs: Any) -> torch.Tensor:
            tm = terms(angles, obs, distortion=False)
            per_limb = tm.edge_limbs + tm.texture_limbs  # (B, P, 4): R upper, R fore, L ...
            if distortion:
                per_limb = apply_distortion(per_limb, tm.length_ratio)
            return per_limb.reshape(*per_limb.shape[:-1], 2, 2).sum(-1)

        return score

    def track(
        self,
        video: Any,
        init_angles: Any,
        progress: bool | None = None,
    ) -> TrackResult:
        """Track the arms through every frame.

        Args:
            video: frames :math:`(T, 3, H, W)` or :math:`(B, T, 3, H, W)` (float in
                ``[0, 1]`` or uint8), a video file path, or an iterable of frames
                :math:`(3, H, W)` / :math:`(B, 3, H, W)`. With an angle likelihood the
                observations are :math:`(T, A, J)` or :math:`(B, T, A, J)` instead.
            init_angles: the pose in the first frame, radians, :math:`(A, J)` (shared
                by all videos) or :math:`(B, A, J)`.
            progress: show a tqdm bar; ``None`` shows it for 300+ frames on a terminal.

        The likelihood's ``fit_appearance`` (when it has one) is called once, on the
        first frame of video 0 at its initial pose: one appearance model serves all
        ``B`` videos, so batch videos of the same dancer and lighting.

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
        init = as_float_tensor(init_angles, "init_angles")
        if init.dim() == 2:
            init = init.unsqueeze(0)
        if init.dim() != 3 or tuple(init.shape[1:]) != (2, j):
            raise ShapeError(
                f"init_angles must have shape (A=2, J={j}) or (B, 2, {j}), got "
                f"{tuple(as_float_tensor(init_angles, 'init_angles').shape)}"
            )
        check_finite(init, "init_angles")
        ndim = int(getattr(lik, "observation_ndim", 3))
        frames, b_video, n_frames = _frame_source(video, ndim)
        p = self.n_particles
        gen = torch.Generator().manual_seed(int(self.seed))
        kwargs = self._likelihood_kwargs()
        arm_score = self._arm_scorer(kwargs) if self.factor_arms is not False else None
        if self.factor_arms and arm_score is None:
            raise ConfigError(
                "factor_arms=True needs a likelihood with log_likelihood_arms() or terms()"
            )
        k = int(dyn.n_primitives)
        # Importance factors of a defensive jump proposal (MixtureConfig.jump_prior).
        correction = getattr(dyn, "log_weight_correction", None)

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
        ess_out: list[torch.Tensor] = []
        degen_out: list[torch.Tensor] = []
        mean_fn = getattr(lik, "posterior_mean", None)
        state: Any = None
        lw = torch.empty(0)
        log_evidence = torch.zeros(0)
        for t, frame in enumerate(frames):
            b = int(frame.shape[0])
            if t == 0:
                if b_video is not None and b != b_video:
                    raise ShapeError(f"frame batch {b} differs from video batch {b_video}")
                if init.shape[0] == 1 and b > 1:
                    init = init.expand(b, 2, j)
                if init.shape[0] != b:
                    raise ShapeError(
                        f"init_angles has B={init.shape[0]} but the video has B={b}; give one "
                        f"(A, J) pose for all or one per video"
                    )
                fit = getattr(lik, "fit_appearance", None)
                if callable(fit):
                    # One appearance model serves all B videos: fitted on video 0.
                    fit(frame[0], init[0])
                state = dyn.initialize(init, p, gen)
                lw = torch.full((b, p, 2) if arm_score else (b, p), -math.log(p))
                log_evidence = torch.zeros(b, dtype=torch.float64)
            elif b != init.shape[0]:
                raise ShapeError(f"frame {t} has batch {b}, earlier frames had {init.shape[0]}")
            obs = lik.prepare(frame)

            def score(s: Any, obs: Any = obs) -> torch.Tensor:
                fix = correction(s) if correction is not None else None
                if arm_score is not None:
                    ll = arm_score(dyn.angles(s), obs)
                    return ll if fix is None else ll + fix.to(ll.dtype)
                ll = lik.log_likelihood(dyn.angles(s), obs, **kwargs)
                return ll if fix is None else ll + fix.sum(-1).to(ll.dtype)

            step = arm_factored_step if arm_score is not None else condensation_step
            res = step(
                state,
                lw,
                log_likelihood=score,
                predict=None if t == 0 else (lambda s: dyn.predict(s, gen)),
                resampler=self.resampling,
                ess_threshold=self.ess_threshold,
                generator=gen,
            )
            w = res.log_weights.exp().to(torch.float32)  # (B, P) or (B, P, A)
            if w.dim() == 2:
                w = w.unsqueeze(-1).expand(b, p, 2)
            particles = dyn.angles(res.state).float()
            if callable(mean_fn):
                # The likelihood knows the angles' topology (wrap, Euler branches):
                # average on the branch of the previous estimate.
                prev = angles_out[-1] if angles_out else init.float()
                angles_out.append(mean_fn(particles, w, prev))
            else:
                angles_out.append(torch.einsum("bpa,bpaj->baj", w, particles))
            if isinstance(dyn, MixtureDynamics):
                prim = dyn.primitive(res.state).transpose(1, 2)  # (B, A, P)
                pr = torch.zeros(b, 2, k).scatter_add_(2, prim, w.transpose(1, 2).contiguous())
                probs_out.append(pr)
            ess = res.ess.float()
            ess_out.append(ess.amin(-1) if ess.dim() == 2 else ess)
            degen = res.degenerate
            degen_out.append(degen.any(-1) if degen.dim() == 2 else degen)
            log_evidence = log_evidence + res.log_evidence.double()
            state, lw = res.next_state, res.next_log_weights
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if not angles_out:
            raise ValueRangeError("the video has no frames")

        angles = torch.stack(angles_out, dim=1)
        probs = torch.stack(probs_out, dim=1) if probs_out else None
        body, camera = getattr(lik, "body", None), getattr(lik, "camera", None)
        keypoints = (
            keypoints_2d(angles, body, camera) if body is not None and camera is not None else None
        )
        segments = (
            segments_from_probs(probs)
            if probs is not None
            else [[[], []] for _ in range(angles.shape[0])]
        )
        return TrackResult(
            angles=angles,
            keypoints=keypoints,
            primitive_probs=probs,
            segments=segments,
            ess=torch.stack(ess_out, dim=1),
            log_evidence=log_evidence,
            degenerate=torch.stack(degen_out, dim=1),
        )
