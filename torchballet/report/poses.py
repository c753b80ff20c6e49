"""Stick-figure plots of the standard ballet poses and of labelled clips.

Drawn with matplotlib's object API and the Agg canvas, so importing this module
never touches pyplot's global state or needs a display.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.data.clip import MotionClip
from torchballet.data.synthetic import POSE_NAMES, STANDARD_POSES

__all__ = [
    "NECK_LENGTH",
    "TORSO_HALF_DEPTH",
    "head_center",
    "plot_standard_poses",
    "plot_clip_segments",
]

#: Gap between the neck base (body-frame origin) and the bottom of the head, metres.
NECK_LENGTH = 0.08
#: Half depth (front to back) of the drawn torso box, metres.
TORSO_HALF_DEPTH = 0.10

_ARM_COLORS = ("tab:red", "tab:blue")  # arm 0 right, arm 1 left
_POSE_COLORS = {"prep": "tab:green", "1st": "tab:orange", "2nd": "tab:purple", "3rd": "tab:cyan"}
_JOINT_NAMES = ("shoulder rx", "shoulder ry", "shoulder rz", "elbow rx")


def head_center(body: ArmBody) -> torch.Tensor:
    """Body-frame centre of the drawn head disc, shape :math:`(3,)`, metres."""
    return torch.tensor([0.0, NECK_LENGTH + body.head_radius, 0.0])


def _torso_corners(body: ArmBody) -> torch.Tensor:
    """The 8 corners ``(8, 3)`` of the torso box."""
    w, h, d = body.torso_half_width, body.torso_height, TORSO_HALF_DEPTH
    return torch.tensor(
        [[x, y, z] for x in (-w, w) for y in (0.0, -h) for z in (-d, d)], dtype=torch.float32
    )


def _draw_figure(ax: Axes, angles: torch.Tensor, body: ArmBody, camera: Camera) -> None:
    """One stick figure for angles ``(A=2, J=4)``, far parts first."""
    fk = forward_kinematics(angles.unsqueeze(0).float(), body)[0]  # (A, 3, 3)
    forearm = fk[:, 2] - fk[:, 1]
    hand = fk[:, 2] + body.hand_length * forearm / forearm.norm(dim=-1, keepdim=True)
    arms = torch.cat([fk, hand.unsqueeze(1)], dim=1)  # (A, 4, 3): shoulder, elbow, wrist, hand
    rot = camera.rotation()
    depth = (arms @ rot.T)[..., 2].mean(dim=-1)  # (A,), larger is nearer the camera
    uv_arms = project_points(arms, camera)

    # Torso: under a yaw-only camera its silhouette is a rectangle in (u, v).
    corners = project_points(_torso_corners(body), camera)
    u0, u1 = float(corners[:, 0].min()), float(corners[:, 0].max())
    v0, v1 = float(corners[:, 1].min()), float(corners[:, 1].max())
    front = project_points(_torso_corners(body)[1::2], camera)  # the z = +d face
    head = project_points(head_center(body), camera)

    def torso() -> None:
        ax.add_patch(
            Polygon(
                [[u0, v0], [u1, v0], [u1, v1], [u0, v1]],
                closed=True,
                facecolor="0.85",
                edgecolor="0.3",
                zorder=2,
            )
        )
        fu0, fu1 = float(front[:, 0].min()), float(front[:, 0].max())
        ax.plot([fu0, fu0], [v0, v1], color="0.3", lw=0.8, zorder=2)
        ax.plot([fu1, fu1], [v0, v1], color="0.3", lw=0.8, zorder=2)
        sh = project_points(body.shoulders(), camera)
        ax.plot(sh[:, 0], sh[:, 1], color="0.2", lw=2.0, zorder=2)
        ax.add_patch(
            Circle(
                (float(head[0]), float(head[1])),
                body.head_radius * camera.scale,
                facecolor="0.92",
                edgecolor="0.3",
                zorder=2,
            )
        )

    def arm(a: int, z: int) -> None:
        uv = uv_arms[a]
        ax.plot(
            uv[:3, 0],
            uv[:3, 1],
            "-",
            color=_ARM_COLORS[a],
            lw=3.0,
            zorder=z,
            solid_capstyle="round",
        )
        ax.plot(uv[2:, 0], uv[2:, 1], "-", color=_ARM_COLORS[a], lw=1.5, zorder=z)
        ax.plot(uv[1:3, 0], uv[1:3, 1], "o", color="k", ms=3.5, zorder=z + 0.5)

    for a in range(2):
        arm(a, 1 if float(depth[a]) < 0 else 3)
    torso()


def plot_standard_poses(path: str | Path, body: ArmBody | None = None) -> Path:
    """Save a PNG of the four standard poses as stick figures, frontal and at 45 degrees.

    Args:
        path: the PNG to write (folders are created).
        body: the body model; adult defaults when ``None``.

    Returns:
        the path written.
    """
    body = body or ArmBody()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(2.6 * len(POSE_NAMES), 6.0))
    FigureCanvasAgg(fig)
    views = (("front", 0.0), ("45 degrees", math.pi / 4))
    reach = body.shoulder_half_width + body.arm_length + body.hand_length
    for r, (view, yaw) in enumerate(views):
        cam = Camera(scale=1.0, center=(0.0, 0.0), yaw=yaw)
        for c, name in enumerate(POSE_NAMES):
            ax = fig.add_subplot(len(views), len(POSE_NAMES), r * len(POSE_NAMES) + c + 1)
            _draw_figure(ax, STANDARD_POSES[name].expand(2, 4), body, cam)
            ax.set_xlim(-reach, reach)
            ax.set_ylim(body.torso_height + 0.15, -(body.arm_length + body.hand_length + 0.05))
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{name} ({view})", fontsize=10)
    fig.suptitle("Standard ballet arm positions (red: right arm, blue: left arm)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def plot_clip_segments(clip: MotionClip, path: str | Path) -> Path:
    """Save a PNG of a clip's joint angles over time, ground-truth segments shaded.

    Holds are shaded in the colour of their pose and named; moves are left white
    with a thin boundary. A plain :class:`MotionClip` (no segments) gets the curves
    only.

    Args:
        clip: the clip, angles of shape :math:`(T, A=2, J=4)`; segments are read
            from a :class:`~torchballet.data.LabeledClip`.
        path: the PNG to write (folders are created).

    Returns:
        the path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    segments = getattr(clip, "segments", [[], []])
    t = torch.arange(clip.n_frames, dtype=torch.float64) / clip.fps
    fig = Figure(figsize=(max(8.0, min(24.0, clip.n_frames / clip.fps * 0.6)), 6.0))
    FigureCanvasAgg(fig)
    angles = clip.angles.detach().double().cpu()
    for a, arm_name in enumerate(("right arm", "left arm")):
        ax = fig.add_subplot(2, 1, a + 1)
        for s, e, label in segments[a] if a < len(segments) else []:
            x0, x1 = s / clip.fps, e / clip.fps
            if label.startswith("hold:"):
                pose = label[5:]
                ax.axvspan(x0, x1, color=_POSE_COLORS.get(pose, "0.8"), alpha=0.25, lw=0)
                ax.text(
                    (x0 + x1) / 2,
                    1.0,
                    pose,
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
            ax.axvline(x0, color="0.6", lw=0.4)
        for j in range(4):
            ax.plot(t.numpy(), angles[:, a, j].numpy(), lw=1.0, label=_JOINT_NAMES[j])
        ax.set_ylabel(f"{arm_name} (rad)")
        ax.set_xlim(0.0, float(t[-1]) if clip.n_frames > 1 else 1.0)
        if a == 0:
            ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"{clip.name}: joint angles, ground-truth holds shaded", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
