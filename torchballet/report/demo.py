"""The end-to-end demo on the built-in synthetic ballet (what ``make demo`` runs).

Synthesise ballet mocap, learn the motion model, render a frontal and a 45-degree
video, track both with mixture and constant-velocity dynamics (and mixture without
the distortion factor), and write a Markdown report with PNG figures (``report.md``)
and the HTML report of the frontal video tracked with the mixture
(``report.html``, :func:`~torchballet.report.html.write_html_report`: the overlay
video, the primitive probabilities against the true segments, the confidence, the
segmentation, the learned primitives and the error curves of every run).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from torchballet.errors import ConfigError

__all__ = ["DemoConfig", "run_demo"]

_MARKER = ".torchballet-demo"


@dataclass(frozen=True)
class DemoConfig:
    """Settings of the demo.

    Attributes:
        n_train: synthetic training sequences.
        n_frames: frames of each test video.
        n_particles: particles per video.
        height: image height.
        width: image width.
        fps: frame rate of the synthetic data.
        threads: torch intra-op threads; one measured fastest for these small
            tensors on 2 cores (``benchmarks/``), and it keeps runs repeatable.
    """

    n_train: int = 10
    n_frames: int = 300
    n_particles: int = 512
    height: int = 240
    width: int = 320
    fps: float = 25.0
    threads: int = 1


def _prepare_out(out: Path) -> None:
    if out.exists() and any(out.iterdir()) and not (out / _MARKER).exists():
        raise ConfigError(
            f"output folder {out} exists and was not made by torchballet demo; "
            "choose another --out so nothing of yours is overwritten"
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / _MARKER).write_text("made by torchballet demo\n")


def _probs_file(view: str) -> str:
    """The primitive-probability figure of a view (the frontal one is the HTML report's)."""
    return "primitive_probs.png" if view == "frontal" else f"primitive_probs_{view}.png"


def run_demo(
    out: str | Path = "torchballet-out", seed: int = 0, config: DemoConfig | None = None
) -> int:
    """Run the demo, writing figures, videos, the model, ``report.md`` and ``report.html``.

    Returns:
        the process exit code (0 on success).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from torchballet.body import ArmBody, Camera, keypoints_2d
    from torchballet.data import synthetic_ballet
    from torchballet.evaluate.metrics import (
        LOST_FRACTION,
        arm_length_px,
        keypoint_errors,
        lost_share,
    )
    from torchballet.evaluate.presets import build_tracker
    from torchballet.learn import fit_clips
    from torchballet.learn.free_mode import fit_free_mode
    from torchballet.render import render_video
    from torchballet.render.io import write_video
    from torchballet.render.overlay import draw_overlay
    from torchballet.report.html import write_html_report
    from torchballet.report.learn_plots import plot_segmentation, plot_vocabulary_graph
    from torchballet.report.poses import plot_clip_segments, plot_standard_poses
    from torchballet.report.track_figures import display_names, plot_primitive_probs

    cfg = config or DemoConfig()
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    _prepare_out(out)
    t_start = time.perf_counter()
    body = ArmBody()
    lines: list[str] = ["# torchballet demo report", ""]

    # 1. Data.
    clips = synthetic_ballet(n_sequences=cfg.n_train, fps=cfg.fps, seed=seed)
    plot_standard_poses(out / "poses.png", body=body)
    plot_clip_segments(clips[0], out / "train_clip_truth.png")
    print(f"[1/4] synthetic ballet: {len(clips)} clips, {sum(c.n_frames for c in clips)} frames")

    # 2. Learn.
    t0 = time.perf_counter()
    model = fit_free_mode(fit_clips(clips), clips)
    t_learn = time.perf_counter() - t0
    model.save(out / "model.pt")
    plot_vocabulary_graph(model, out / "vocabulary.png")
    plot_segmentation(model, clips[0].angles[:, 0], out / "train_segmentation.png")
    print(f"[2/4] learned {model.n_primitives} primitives in {t_learn:.1f} s")
    print(model.summary())

    # 3. Test videos: a held-out synthetic clip, frontal and 45 degrees.
    test = synthetic_ballet(n_sequences=1, fps=cfg.fps, seed=seed + 1000)[0]
    n_frames = min(cfg.n_frames, test.n_frames)
    truth_angles = test.angles[:n_frames]
    truth_segments = [[(s, min(e, n_frames), lab) for s, e, lab in arm if s < n_frames]
                      for arm in test.segments]
    names = display_names(model, body)
    shown = None  # the run the HTML report shows: frontal, mixture
    rows = []
    curves: dict[str, torch.Tensor] = {}
    arm_px: dict[str, float] = {}
    for view, yaw in (("frontal", 0.0), ("45deg", math.pi / 4)):
        cam = Camera.fit_to_image(body, cfg.height, cfg.width, yaw=yaw)
        frames = render_video(
            truth_angles, body, cam, height=cfg.height, width=cfg.width, seed=seed
        )
        write_video(out / f"video_{view}.mp4", frames, cfg.fps, overwrite=True)
        truth_kp = keypoints_2d(truth_angles, body, cam)
        arm_full = arm_length_px(body, cam)
        arm_px[view] = arm_full
        for name in ("mixture", "constant_velocity", "mixture_no_distortion"):
            tracker = build_tracker(name, model, (body, cam), cfg.n_particles, seed)
            t0 = time.perf_counter()
            res = tracker.track(frames, truth_angles[0])
            dt = time.perf_counter() - t0
            pred_kp = keypoints_2d(res.angles[0], body, cam)
            err = keypoint_errors(pred_kp, truth_kp)
            curves[f"{view}/{name}"] = err
            lost = lost_share(err, arm_full)
            rows.append(
                {
                    "view": view,
                    "dynamics": name,
                    "mean_error_px": round(float(err.mean()), 2),
                    "mean_error_pct_arm": round(100 * float(err.mean()) / arm_full, 2),
                    "lost_frames_pct": round(100 * lost, 1),
                    "fps": round(n_frames / dt, 1),
                }
            )
            print(
                f"[3/4] {view:8s} {name:22s} error {float(err.mean()):6.2f} px "
                f"({100 * float(err.mean()) / arm_full:5.2f}% arm), lost {100 * lost:5.1f}%, "
                f"{n_frames / dt:6.1f} frames/s"
            )
            if name == "mixture":
                keys = [0, n_frames // 4, n_frames // 2, 3 * n_frames // 4, n_frames - 1]
                ov = draw_overlay(frames[keys], res.angles[0, keys], body, cam)
                fig, axes = plt.subplots(1, len(keys), figsize=(3 * len(keys), 2.6))
                for ax, k, img in zip(axes, keys, ov):
                    ax.imshow(img.permute(1, 2, 0).clamp(0, 1).numpy())
                    ax.set_title(f"frame {k}")
                    ax.axis("off")
                fig.tight_layout()
                fig.savefig(out / f"overlay_{view}.png", dpi=90)
                plt.close(fig)
                assert res.primitive_probs is not None  # mixture dynamics always set it
                if view == "frontal":  # its figures come with the HTML report
                    shown = (frames, res, cam)
                else:
                    free = None if res.free_probs is None else res.free_probs[0]
                    plot_primitive_probs(out / _probs_file(view),
                                         res.primitive_probs[0], names, free_probs=free,
                                         true_segments=truth_segments, fps=cfg.fps)

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), sharey=True)
    for ax, view in zip(axes, ("frontal", "45deg")):
        for key, err in curves.items():
            if key.startswith(view):
                ax.plot(100 * err.numpy() / arm_px[view], label=key.split("/")[1], lw=1)
        ax.axhline(100 * LOST_FRACTION, color="k", ls=":", lw=0.8)
        ax.set_title(view)
        ax.set_xlabel("frame")
    axes[0].set_ylabel("keypoint error (% arm length)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=90)
    plt.close(fig)

    # 4. Report.
    (out / "metrics.json").write_text(json.dumps(rows, indent=2))
    assert shown is not None
    frames, res, cam = shown
    write_html_report(
        out, frames, res, model, body, cam, fps=cfg.fps, names=names, true_segments=truth_segments,
        n_particles=cfg.n_particles, title="torchballet demo: synthetic ballet, frontal view",
        notes=[f"A held-out synthetic clip (seed {seed + 1000}) rendered from the front and "
               f"tracked with the learned mixture dynamics; report.md compares every view "
               f"and dynamics ({len(rows)} runs)."],
        details={"training clips": len(clips), "dynamics": "mixture", "seed": seed},
        extra_figures=[("errors.png", "Keypoint error of every run",
                        "Mean elbow and wrist error per frame in % of the arm's length in the "
                        f"image, both views and all dynamics (dotted: {100 * LOST_FRACTION:g}%, "
                        "beyond which a frame counts as lost).")])
    lines += [
        f"Seed {seed}; {len(clips)} synthetic training clips at {cfg.fps:g} fps; "
        f"test videos of {n_frames} frames, {cfg.n_particles} particles.",
        "",
        "## Standard poses",
        "",
        "![poses](poses.png)",
        "",
        "## Learned model",
        "",
        "```",
        model.summary(),
        "```",
        "",
        "![vocabulary](vocabulary.png)",
        "",
        "![segmentation](train_segmentation.png)",
        "",
        "Ground truth of the same clip:",
        "",
        "![truth](train_clip_truth.png)",
        "",
        "## Tracking",
        "",
        "The HTML report of the frontal video tracked with the mixture, with its overlay "
        "video: [report.html](report.html).",
        "",
        "| view | dynamics | mean error (px) | error (% arm) | lost frames (%) | frames/s |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['view']} | {r['dynamics']} | {r['mean_error_px']} | {r['mean_error_pct_arm']} | "
            f"{r['lost_frames_pct']} | {r['fps']} |"
        )
    lines += ["", "![errors](errors.png)", ""]
    for view in ("frontal", "45deg"):
        lines += [
            f"### {view}",
            "",
            f"![overlay](overlay_{view}.png)",
            "",
            f"![probs]({_probs_file(view)})",
            "",
        ]
    (out / "report.md").write_text("\n".join(lines))
    print("[4/4] reports written to", out / "report.md", "and", out / "report.html")
    print()
    print(
        f"{'view':8s} {'dynamics':22s} {'err px':>7s} {'err %arm':>8s} {'lost %':>7s} {'fps':>6s}"
    )
    for r in rows:
        print(
            f"{r['view']:8s} {r['dynamics']:22s} {r['mean_error_px']:7.2f} "
            f"{r['mean_error_pct_arm']:8.2f} {r['lost_frames_pct']:7.1f} {r['fps']:6.1f}"
        )
    print(f"total time {time.perf_counter() - t_start:.1f} s")
    return 0
