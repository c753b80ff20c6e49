"""Speed of ImageLikelihood: particle evaluations per second, against a per-particle baseline.

Claim (seed paper sections 3.2-3.3, torchballet targets): on 2 CPU cores at 320x240,
``log_likelihood`` scores >= 51,200 particles per second at P = 512 (100 frames/s) and
is >= 30x faster than a straightforward per-particle implementation (OpenCV drawing of
each particle's limbs, a distance-transform edge score and ``calcHist`` block
histograms with KL, one particle at a time), run here in the same process.

Two configurations are timed in the same run: ``old`` (the paper's terms: KL texture,
unweighted edges, body-model widths) and ``new`` (the defaults: a background model per
video, the foreground / background log-ratio texture, fitted widths), each with one
model per video: ``initialize``, ``prepare`` (the per-frame work: Canny, line segments,
colour features, for ``new`` also the background density and the log-ratio maps),
``update`` (the models' running update, averaged over its ``update_every`` cycle) and
``log_likelihood_arms``; ``new_over_old_time`` gives the ratios and ``frame_ms_P512_B1``
the whole per-frame likelihood cost (prepare + scoring + update) at P = 512. The
per-particle baseline is the ``old`` terms. Prints one JSON object.
Timings are best-of-N wall-clock times; on a shared machine they are noisy (the JSON
records the load average at the start and end). On an oversubscribed machine
``--threads 1`` is often faster: waiting OpenMP threads then lose whole scheduler slices.

Usage::

    python benchmarks/bench_likelihood.py            # full grid
    python benchmarks/bench_likelihood.py --quick    # a fast smoke run
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace

import cv2
import numpy as np
import torch

from torchballet.body import ArmBody, Camera
from torchballet.body.projection import project_limbs
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig, Observation

H, W = 240, 320
TRUE_POSE = torch.tensor([[0.3, 0.2, 0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])


CPU_TIMES: list[float] = []


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """Best wall-clock time of ``repeats`` runs; the best CPU time goes to CPU_TIMES."""
    fn()  # warm-up
    times, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    CPU_TIMES.append(min(cpu))
    return min(times)


def make_frames(body: ArmBody, cam: Camera, n: int) -> torch.Tensor:
    """One rendered frame per video, each at a slightly different pose and seed."""
    from torchballet.render import render_video

    frames = [
        render_video((TRUE_POSE + 0.1 * b)[None], body, cam, height=H, width=W, seed=b)[0]
        for b in range(n)
    ]
    return torch.stack(frames)


def particles(n_videos: int, n_particles: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    offsets = 0.1 * torch.arange(n_videos, dtype=torch.float32).reshape(-1, 1, 1, 1)
    noise = 0.15 * torch.randn(n_videos, n_particles, 2, 4, generator=g)
    return TRUE_POSE + offsets + noise


# -- the per-particle baseline --------------------------------------------------------
class Baseline:
    """One particle at a time: OpenCV masks, distance-transform edges, calcHist KL."""

    def __init__(self, lik: ImageLikelihood, frame: torch.Tensor, ref_pose: torch.Tensor) -> None:
        self.lik = lik
        cfg = lik.config
        self.bins = cfg.bins
        self.eps = cfg.kl_eps
        rgb = (frame.permute(1, 2, 0).numpy() * 255).astype(np.uint8)
        self.ref = self._histograms(self._colour(rgb), self._project(ref_pose))

    def _colour(self, rgb: np.ndarray) -> np.ndarray:
        f = rgb.astype(np.float32) / 255.0
        total = f.sum(-1, keepdims=True)
        chroma = (f[..., :2] + 0.05 / 3) / (total + 0.05)
        return np.concatenate([chroma, total / 3], -1).clip(0, 1).astype(np.float32)

    def _project(self, pose: torch.Tensor) -> np.ndarray:
        """The particle's 8 boundary lines, (4, side, end, uv) pixels."""
        proj = project_limbs(pose[None].double(), self.lik.body, self.lik.camera)
        return proj.boundaries[0].numpy()

    def _block_polys(self, boundaries: np.ndarray) -> np.ndarray:
        # corners of each limb's blocks in pixels: (4, n_blocks, 4, 2)
        c = self.lik.config
        top, bot = boundaries[:, 0], boundaries[:, 1]
        polys = []
        for limb in range(4):
            blocks = []
            for i in range(c.blocks_along):
                t0, t1 = i / c.blocks_along, (i + 1) / c.blocks_along
                for j in range(c.blocks_across):
                    s0, s1 = j / c.blocks_across, (j + 1) / c.blocks_across
                    def at(t: float, s: float, limb: int = limb) -> np.ndarray:
                        upper = top[limb, 0] + t * (top[limb, 1] - top[limb, 0])
                        lower = bot[limb, 0] + t * (bot[limb, 1] - bot[limb, 0])
                        return upper + s * (lower - upper)
                    blocks.append([at(t0, s0), at(t1, s0), at(t1, s1), at(t0, s1)])
            polys.append(blocks)
        return np.asarray(polys, np.float32)

    def _histograms(self, colour: np.ndarray, boundaries: np.ndarray) -> np.ndarray:
        polys = self._block_polys(boundaries)
        hists = np.zeros((4, polys.shape[1], self.bins**3), np.float32)
        for limb in range(4):
            for k, poly in enumerate(polys[limb]):
                pts = np.round(poly).astype(np.int32)
                x0, y0 = np.maximum(pts.min(0), 0)
                x1, y1 = np.minimum(pts.max(0) + 1, [W, H])
                if x1 <= x0 or y1 <= y0:
                    continue
                roi = colour[y0:y1, x0:x1]
                mask = np.zeros(roi.shape[:2], np.uint8)
                cv2.fillPoly(mask, [pts - [x0, y0]], 255)
                h = cv2.calcHist([roi], [0, 1, 2], mask, [self.bins] * 3, [0, 1.0001] * 3)
                hists[limb, k] = h.reshape(-1) / max(float(h.sum()), 1.0)
        return hists

    def prepare(self, frame: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        rgb = (frame.permute(1, 2, 0).numpy() * 255).astype(np.uint8)
        edges = cv2.Canny(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), 40, 100)
        dist = cv2.distanceTransform(255 - edges, cv2.DIST_L2, 3)
        return dist, self._colour(rgb)

    def score(self, boundaries: np.ndarray, dist: np.ndarray, colour: np.ndarray) -> float:
        """One particle's log-likelihood from its boundary lines ``(4, 2, 2, 2)``."""
        lines = boundaries.reshape(8, 2, 2)
        edge = 0.0
        for line in lines:  # mean distance to the nearest edge pixel along the line
            n = max(2, int(np.hypot(*(line[1] - line[0]))))
            pts = np.round(np.linspace(line[0], line[1], n)).astype(np.int64)
            x = pts[:, 0].clip(0, W - 1)
            y = pts[:, 1].clip(0, H - 1)
            edge -= float(dist[y, x].mean()) / self.lik.config.spring_sigma
        obs = self._histograms(colour, boundaries)
        p_ref = (self.ref + self.eps) / (1 + self.ref.shape[-1] * self.eps)
        q = (obs + self.eps) / (1 + obs.shape[-1] * self.eps)
        kl = float((p_ref * (np.log(p_ref) - np.log(q))).sum())
        return edge - self.lik.config.texture_weight * kl


CONFIGS = {
    # the paper's terms: KL texture to the first frame, unweighted edges, body-model widths
    "old": ImageLikelihoodConfig(texture_model="kl", edge_contrast=False, fit_widths=False,
                                 hand_weight=0.0),
    # the defaults: background model, log-ratio texture, contrast-weighted edges, fitted widths
    "new": ImageLikelihoodConfig(),
}


def time_config(
    name: str, config: ImageLikelihoodConfig, body: ArmBody, cam: Camera, frames: torch.Tensor,
    p_grid: list[int], b_grid: list[int], repeats: int,
) -> tuple[dict[str, object], ImageLikelihood, dict[int, Observation]]:
    """Time initialize, prepare, update and log_likelihood of one configuration."""
    nb_max = max(b_grid)
    poses = TRUE_POSE + 0.1 * torch.arange(nb_max, dtype=torch.float32).reshape(-1, 1, 1)
    lik = ImageLikelihood(body, cam, config)
    out: dict[str, object] = {"config": {k: str(v) for k, v in config.__dict__.items()}}
    out["initialize_ms_B=1"] = 1e3 * best_of(lambda: lik.initialize(frames[:1], poses[:1]),
                                              repeats)
    lik.initialize(frames, poses)
    prepare: dict[str, float] = {}
    observations: dict[int, Observation] = {}
    update: dict[str, float] = {}
    for nb in b_grid:
        sub = lik if nb == nb_max else _first_videos(lik, frames, poses, nb)
        conf = torch.full((nb, 2), 0.9)

        def prep(nb: int = nb, sub: ImageLikelihood = sub) -> Observation:
            return sub.prepare(frames[:nb])

        every = config.update_every  # one timed call covers a full learning cycle

        def upd(nb: int = nb, sub: ImageLikelihood = sub, conf: torch.Tensor = conf,
                every: int = every) -> None:
            for _ in range(every):
                sub.update(frames[:nb], poses[:nb], conf)

        prepare[f"B={nb}"] = 1e3 * best_of(prep, repeats) / nb
        observations[nb] = prep()
        update[f"B={nb}"] = 1e3 * best_of(upd, repeats) / nb / every
    out["prepare_ms_per_frame"] = prepare
    out["update_ms_per_frame"] = update
    out["segments_per_frame"] = observations[max(b_grid)].segments.mask.sum(-1).tolist()
    rows = []
    with torch.no_grad():
        for nb in b_grid:
            sub = lik if nb == nb_max else _first_videos(lik, frames, poses, nb)
            for npart in p_grid:
                ang = particles(nb, npart)

                def run(ang: torch.Tensor = ang, nb: int = nb,
                        sub: ImageLikelihood = sub) -> torch.Tensor:
                    return sub.log_likelihood_arms(ang, observations[nb])

                t = best_of(run, repeats)
                rows.append({
                    "B": nb, "P": npart, "seconds": t, "evals_per_s": nb * npart / t,
                    "cpu_seconds": CPU_TIMES[-1], "evals_per_cpu_s": nb * npart / CPU_TIMES[-1],
                })
    out["log_likelihood"] = rows
    for nb in b_grid:
        sub_rows = [r for r in rows if r["B"] == nb]
        ps = np.array([r["P"] for r in sub_rows], float)
        ts = np.array([r["seconds"] for r in sub_rows], float)
        slope, intercept = np.polyfit(ps, ts, 1)
        out[f"linearity_B={nb}"] = {"seconds_per_particle": slope, "intercept_s": intercept}
    print(f"timed {name}", file=sys.stderr, flush=True)
    return out, lik, observations


def _first_videos(lik: ImageLikelihood, frames: torch.Tensor, poses: torch.Tensor,
                  nb: int) -> ImageLikelihood:
    sub = ImageLikelihood(lik.body, lik.camera, lik.config)
    sub.initialize(frames[:nb], poses[:nb])
    return sub


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small grid, few repeats")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    repeats = args.repeats or (3 if args.quick else 7)
    p_grid = [128, 512] if args.quick else [128, 512, 2048]
    b_grid = [1] if args.quick else [1, 8]
    n_baseline = 16 if args.quick else 64

    load_start = os.getloadavg()
    body = ArmBody()
    cam = Camera.fit_to_image(body, H, W)
    frames = make_frames(body, cam, max(b_grid))
    out: dict[str, object] = {"image": [H, W], "threads": args.threads, "repeats": repeats}
    timed = {}
    for name, config in CONFIGS.items():
        result, lik, observations = time_config(name, config, body, cam, frames, p_grid,
                                                b_grid, repeats)
        out[name] = result
        timed[name] = (lik, observations)

    def rate(name: str, nb: int, npart: int) -> float:
        rows = out[name]["log_likelihood"]  # type: ignore[index]
        return next(r["evals_per_s"] for r in rows if r["B"] == nb and r["P"] == npart)

    out["new_over_old_time"] = {
        f"log_likelihood_B={nb}_P={p}": rate("old", nb, p) / rate("new", nb, p)
        for nb in b_grid for p in p_grid
    }
    for key in ("prepare_ms_per_frame", "update_ms_per_frame"):
        out["new_over_old_time"][key] = {  # type: ignore[index]
            k: out["new"][key][k] / max(out["old"][key][k], 1e-9)  # type: ignore[index]
            for k in out["new"][key]  # type: ignore[index]
        }
    # one whole frame at P = 512, B = 1: prepare + scoring + update
    frame_ms = {
        name: out[name]["prepare_ms_per_frame"]["B=1"]  # type: ignore[index]
        + 1e3 * 512 / rate(name, 1, 512)
        + out[name]["update_ms_per_frame"]["B=1"]  # type: ignore[index]
        for name in CONFIGS
    }
    out["frame_ms_P512_B1"] = frame_ms
    out["new_over_old_frame_time_P512_B1"] = frame_ms["new"] / frame_ms["old"]

    # the edge term without pruning (all segments, all lines), for comparison
    lik_old, obs_old = timed["old"]
    with torch.no_grad():
        ang = particles(1, 512)
        unpruned = _first_videos(lik_old, frames, TRUE_POSE[None], 1).with_config(
            replace(CONFIGS["old"], prune_sigmas=None))
        t_all = best_of(lambda: unpruned.log_likelihood(ang, obs_old[1]), repeats)
    out["old_unpruned_P512_evals_per_s"] = 512 / t_all

    base = Baseline(_first_videos(lik_old, frames, TRUE_POSE[None], 1), frames[0], TRUE_POSE)
    ang = particles(1, n_baseline)[0]
    dist, colour = base.prepare(frames[0])
    # The projection is batched (torch) so the baseline's loop holds only the image work.
    bounds = project_limbs(ang.double(), body, cam).boundaries.numpy()
    t_base = best_of(lambda: [base.score(b, dist, colour) for b in bounds], max(1, repeats // 2))
    base_rate = n_baseline / t_base
    out["baseline_evals_per_s"] = base_rate
    out["baseline_evals_per_cpu_s"] = n_baseline / CPU_TIMES[-1]
    out["speedup_P512_B1"] = {name: rate(name, 1, 512) / base_rate for name in CONFIGS}
    out["target"] = {"evals_per_s_P512": 51200, "speedup": 30}
    out["load_average_start_end"] = [load_start[0], os.getloadavg()[0]]
    out["note"] = "best-of-N wall-clock; shared machine, timings are noisy"
    print(json.dumps(out, indent=1))
    assert math.isfinite(rate("new", 1, 512))


if __name__ == "__main__":
    main()
