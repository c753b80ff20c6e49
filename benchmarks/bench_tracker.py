"""Tracker throughput: whole filter steps (predict + likelihood + resample) per second.

Measures frames per second of :class:`torchballet.track.Tracker` with the mixture
dynamics at P = 512 for B = 1 and B = 8 videos, and the scaling in P (128, 512, 2048),
with two measurement models: the joint-angle likelihood (the filter's own cost) and,
when it is available, the image likelihood on rendered 240 x 320 frames (the full
tracker). A straightforward baseline runs in the same process: a per-particle Python
loop for predict, likelihood and resampling. Prints JSON.

    python benchmarks/bench_tracker.py --quick
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
import platform
import random
import time
from typing import Literal

import numpy as np
import torch

from torchballet.body import ArmBody, Camera
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import Tracker
from torchballet.track.mixture import MixtureConfig, MixtureDynamics


def bench_model(k: int = 12, length: int = 20, seed: int = 0) -> MotionModel:
    """A random but plausible model: K smooth primitives of length L."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, length).unsqueeze(1)
    prims = []
    for i in range(k):
        a, b = torch.rand(2, 4, generator=g) * 2 - 1
        mean = a + (b - a) * (3 * t**2 - 2 * t**3)
        eye = torch.eye(4)
        kind: Literal["static", "dynamic"] = "static" if i % 4 == 3 else "dynamic"
        if kind == "static":
            mean = a.unsqueeze(0)
        prims.append(
            Primitive(
                f"p{i}", kind, mean, 0.95 * eye, 0.05 * mean[0], 0.01 * eye, float(length), 3.0, 0.1
            )
        )
    trans = torch.rand(k, k, generator=g)
    trans = trans / trans.sum(1, keepdim=True)
    return MotionModel(prims, trans, torch.full((k,), 1.0 / k), fps=25.0)


def truth_angles(model: MotionModel, n_frames: int, seed: int = 0) -> torch.Tensor:
    """A walk through the primitives' mean trajectories, (T, 2, 4)."""
    rng = random.Random(seed)
    out = []
    for _arm in range(2):
        seq: list[torch.Tensor] = []
        while len(seq) < n_frames:
            seq.extend(model.primitives[rng.randrange(model.n_primitives)].mean.repeat(2, 1)[:20])
        out.append(torch.stack(seq[:n_frames]))
    return torch.stack(out, 1)


def time_tracker(
    model: MotionModel, lik: object, obs: torch.Tensor, init: torch.Tensor, p: int, reps: int
) -> float:
    """Best-of-``reps`` frames per second of ``Tracker.track``."""
    tr = Tracker(model, lik, n_particles=p, seed=0)  # type: ignore[arg-type]
    tr.track(obs[..., :3, :, :, :] if obs.dim() == 5 else obs[..., :3, :, :], init)  # warm-up
    best = math.inf
    n = obs.shape[-4] if obs.dim() == 5 else obs.shape[-3]
    for _ in range(reps):
        t0 = time.perf_counter()
        tr.track(obs, init)
        best = min(best, time.perf_counter() - t0)
    return n / best


def baseline_loop(
    model: MotionModel, obs: np.ndarray, init: np.ndarray, p: int, std: float, seed: int = 0
) -> float:
    """Frames/s of a per-particle Python-loop filter with the same dynamics and likelihood."""
    dyn = MixtureDynamics(model, MixtureConfig())
    means, lengths = dyn.means.numpy(), dyn.lengths.numpy()
    a_m, d_m, b_m = dyn.A.numpy(), dyn.D.numpy(), dyn.B.numpy()
    trans, dur = dyn.transitions.numpy(), dyn.duration.numpy()
    steps = dyn.steps_per_frame.numpy()
    c = dyn.config
    rng = np.random.default_rng(seed)
    k_n = means.shape[0]
    parts = [
        [
            [init[a] + c.init_std * rng.standard_normal(4), int(rng.integers(k_n)), 0.0, 1.0]
            for a in range(2)
        ]
        for _ in range(p)
    ]

    def mean_at(k: int, ph: float) -> np.ndarray:
        pos = min(max(ph, 0.0), 1.0) * (lengths[k] - 1)
        lo = min(int(pos), lengths[k] - 1)
        hi = min(lo + 1, lengths[k] - 1)
        return means[k, lo] + (pos - lo) * (means[k, hi] - means[k, lo])

    t0 = time.perf_counter()
    for t in range(obs.shape[0]):
        logw = np.empty(p)
        for i in range(p):
            ll = 0.0
            for a in range(2):
                th, k, ph, s = parts[i][a]
                s = min(max(s + c.speed_walk_std * rng.standard_normal(), c.min_speed), c.max_speed)
                ph2 = ph + s / dur[k]
                n = s * steps[k]
                m0, m1 = mean_at(k, ph), mean_at(k, ph2)
                step = c.dynamics_weight * n * (a_m[k] @ th + d_m[k] - th) + (
                    1 - c.dynamics_weight
                ) * (m1 - m0)
                th = th + step
                th = th + c.pull * (m1 - th)
                th = (
                    th
                    + math.sqrt(n) * (b_m[k] @ rng.standard_normal(4))
                    + c.min_noise_std * rng.standard_normal(4)
                )
                if ph2 >= 1.0:
                    k = int(rng.choice(k_n, p=trans[k]))
                    ph2 = 0.0
                parts[i][a] = [th, k, ph2, s]
                z = (th - obs[t, a]) / std
                ll += float(-0.5 * (z @ z))
            logw[i] = ll
        w = np.exp(logw - logw.max())
        cdf = np.cumsum(w / w.sum()).tolist()
        new = []
        for _ in range(p):  # multinomial resampling, one draw at a time
            j = min(bisect.bisect_left(cdf, rng.random()), p - 1)
            new.append([[x[0].copy(), x[1], x[2], x[3]] for x in parts[j]])
        parts = new
    return obs.shape[0] / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames and repetitions")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--no-image", action="store_true", help="skip the image-likelihood runs")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    n_frames = 20 if args.quick else 60
    reps = 1 if args.quick else 3
    model = bench_model()
    truth = truth_angles(model, n_frames)
    g = torch.Generator().manual_seed(0)
    obs = truth + 0.1 * torch.randn(truth.shape, generator=g)
    lik = AngleLikelihood(0.1)
    out: dict[str, object] = {
        "benchmark": "tracker",
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "machine": platform.machine(),
        "frames": n_frames,
        "K": model.n_primitives,
        "note": "frames/s = whole tracker steps (prepare + predict + likelihood + resample); "
        "shared 2-core machine, timings noisy",
    }
    angle: dict[str, float] = {}
    for b in (1, 8):
        o = obs.unsqueeze(0).expand(b, -1, -1, -1).contiguous()
        angle[f"B{b}_P512"] = round(time_tracker(model, lik, o, truth[0], 512, reps), 1)
    for p in (128, 512, 2048):
        angle[f"B1_P{p}"] = round(time_tracker(model, lik, obs, truth[0], p, reps), 1)
    out["angle_likelihood_fps"] = angle
    n_base = 3 if args.quick else 8
    base = baseline_loop(model, obs[:n_base].numpy(), truth[0].numpy(), 512, 0.1)
    out["baseline_python_loop_fps_B1_P512"] = round(base, 2)
    out["speedup_vs_loop_B1_P512"] = round(angle["B1_P512"] / base, 1)
    out["speedup_vs_loop_B8_P512_per_video"] = round(8 * angle["B8_P512"] / base, 1)

    if not args.no_image:
        try:
            from torchballet.likelihood.image import ImageLikelihood
            from torchballet.render import render_video
        except ImportError as exc:  # pragma: no cover - depends on other modules
            out["image_likelihood"] = f"unavailable: {exc}"
        else:
            body = ArmBody()
            cam = Camera.fit_to_image(body, 240, 320)
            n_img = 8 if args.quick else 20
            frames = render_video(truth[:n_img], body, cam, seed=0)
            image: dict[str, float] = {}
            runs = [(1, 512), (8, 512)] + [(1, p) for p in (128, 2048)]
            for b, p in runs:
                v = frames.unsqueeze(0).expand(b, -1, -1, -1, -1).contiguous()
                image[f"B{b}_P{p}"] = round(
                    time_tracker(model, ImageLikelihood(body, cam), v, truth[0], p, reps), 2
                )
            out["image_likelihood_fps"] = image
            out["target_fps_P512"] = 50
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
