"""Speed of ImageLikelihood: particle evaluations per second, against a per-particle baseline.

Claim (seed paper sections 3.2-3.3, torchballet targets): on 2 CPU cores at 320x240,
``log_likelihood`` scores >= 51,200 particles per second at P = 512 (100 frames/s) and
is >= 30x faster than a straightforward per-particle implementation (OpenCV drawing of
each particle's limbs, a distance-transform edge score and ``calcHist`` block
histograms with KL, one particle at a time), run here in the same process.

Also times ``prepare`` (the per-frame work: Canny, line segments, colour features) per
frame, with each Canny implementation. Prints one JSON object. Timings are best-of-N
wall-clock times; on a shared machine they are noisy (the JSON records the load average
at the start and end). On an oversubscribed machine ``--threads 1`` is often faster:
waiting OpenMP threads then lose whole scheduler slices.

Usage::

    python benchmarks/bench_likelihood.py            # full grid
    python benchmarks/bench_likelihood.py --quick    # a fast smoke run
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Callable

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
    try:
        from torchballet.render import render_video
    except ImportError:  # pragma: no cover - renderer not available
        render_video = None
    frames = []
    for b in range(n):
        pose = TRUE_POSE + 0.1 * b
        if render_video is not None:
            frames.append(render_video(pose[None], body, cam, height=H, width=W, seed=b)[0])
        else:
            frames.append(torch.rand(3, H, W))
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
    lik = ImageLikelihood(body, cam).fit_appearance(frames[0], TRUE_POSE)
    out: dict[str, object] = {
        "image": [H, W], "threads": args.threads, "repeats": repeats,
        "config": ImageLikelihoodConfig().__dict__,
    }

    prepare: dict[str, float] = {}
    observations: dict[int, Observation] = {}
    for nb in b_grid:
        prepare[f"B={nb}"] = best_of(lambda nb=nb: lik.prepare(frames[:nb]), repeats)
        observations[nb] = lik.prepare(frames[:nb])
    out["prepare_s"] = prepare
    out["prepare_ms_per_frame"] = {k: 1e3 * v / int(k[2:]) for k, v in prepare.items()}
    # the per-frame work with each Canny implementation (the default is "opencv")
    for detector in ("opencv", "kornia"):
        other = ImageLikelihood(body, cam, ImageLikelihoodConfig(edge_detector=detector))
        t_prep = best_of(lambda other=other: other.prepare(frames[:1]), repeats)
        out[f"prepare_ms_per_frame_{detector}_B=1"] = 1e3 * t_prep
    out["segments_per_frame"] = observations[max(b_grid)].segments.mask.sum(-1).tolist()

    rows = []
    with torch.no_grad():
        for nb in b_grid:
            for npart in p_grid:
                ang = particles(nb, npart)
                def run(ang: torch.Tensor = ang, nb: int = nb) -> torch.Tensor:
                    return lik.log_likelihood(ang, observations[nb])

                t = best_of(run, repeats)
                rows.append({
                    "B": nb, "P": npart, "seconds": t, "evals_per_s": nb * npart / t,
                    "cpu_seconds": CPU_TIMES[-1], "evals_per_cpu_s": nb * npart / CPU_TIMES[-1],
                })
        # the edge term without pruning (all segments, all lines), for comparison
        ang = particles(1, 512)
        unpruned = ImageLikelihood(body, cam, ImageLikelihoodConfig(prune_sigmas=None))
        unpruned.reference_ = lik.reference_
        t_all = best_of(lambda: unpruned.log_likelihood(ang, observations[1]), repeats)
    out["log_likelihood"] = rows
    out["unpruned_P512_evals_per_s"] = 512 / t_all

    for nb in b_grid:
        sub = [r for r in rows if r["B"] == nb]
        ps = np.array([r["P"] for r in sub], float)
        ts = np.array([r["seconds"] for r in sub], float)
        slope, intercept = np.polyfit(ps, ts, 1)
        pred = slope * ps + intercept
        r2 = 1 - ((ts - pred) ** 2).sum() / max(((ts - ts.mean()) ** 2).sum(), 1e-30)
        out[f"linearity_B={nb}"] = {
            "seconds_per_particle": slope, "intercept_s": intercept, "r2": r2,
            "time_ratio_per_4x_P": [ts[i + 1] / ts[i] for i in range(len(ts) - 1)],
        }

    base = Baseline(lik, frames[0], TRUE_POSE)
    ang = particles(1, n_baseline)[0]
    dist, colour = base.prepare(frames[0])
    # The projection is batched (torch) so the baseline's loop holds only the image work.
    bounds = project_limbs(ang.double(), body, cam).boundaries.numpy()
    t_base = best_of(lambda: [base.score(b, dist, colour) for b in bounds], max(1, repeats // 2))
    base_rate = n_baseline / t_base
    out["baseline_evals_per_s"] = base_rate
    out["baseline_evals_per_cpu_s"] = n_baseline / CPU_TIMES[-1]
    ours = next(r for r in rows if r["B"] == 1 and r["P"] == 512)["evals_per_s"]
    out["speedup_P512_B1"] = ours / base_rate
    out["target"] = {"evals_per_s_P512": 51200, "speedup": 30}
    out["load_average_start_end"] = [load_start[0], os.getloadavg()[0]]
    out["note"] = "best-of-N wall-clock; shared machine, timings are noisy"
    print(json.dumps(out, indent=1))
    assert math.isfinite(ours)


if __name__ == "__main__":
    main()
