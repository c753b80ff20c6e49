"""New motion and video from random walks on the learned transitions."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel

__all__ = ["SynthesizedVideo", "random_walk", "synthesize_video"]


@dataclass
class SynthesizedVideo:
    """A synthesised dancer video and its ground truth.

    Attributes:
        frames: RGB in [0, 1] with shape :math:`(T, 3, H, W)`.
        angles: the motion that was rendered, radians, shape :math:`(T, A=2, J=4)`.
        keypoints: pixel ground truth, shape :math:`(T, A=2, 3, 2)`.
    """

    frames: torch.Tensor
    angles: torch.Tensor
    keypoints: torch.Tensor


def random_walk(
    model: MotionModel,
    n_frames: int,
    *,
    generator: torch.Generator | None = None,
    coupled: bool = False,
) -> torch.Tensor:
    """New two-arm motion by a random walk on the model's transitions.

    Each arm is drawn with :meth:`MotionModel.sample` (one arm per sequence, the left
    arm in mirrored form, so the same model serves both arms).

    Args:
        model: the learned motion model.
        n_frames: number of frames ``T`` (at ``model.fps``).
        generator: the random source; a fresh default generator when ``None``.
        coupled: if True both arms perform the same walk (symmetric dancing).

    Returns:
        angles with shape :math:`(T, A=2, J)`.
    """
    if n_frames < 1:
        raise ConfigError(f"n_frames must be >= 1, got {n_frames}")
    gen = generator if generator is not None else torch.Generator().manual_seed(0)
    right = model.sample(n_frames, generator=gen)
    left = right.clone() if coupled else model.sample(n_frames, generator=gen)
    return torch.stack([right, left], dim=1).to(torch.float32)


def synthesize_video(
    model: MotionModel,
    n_frames: int,
    *,
    body: ArmBody | None = None,
    camera: Camera | None = None,
    height: int = 240,
    width: int = 320,
    seed: int = 0,
    coupled: bool = False,
) -> SynthesizedVideo:
    """Render a random walk of the model as a synthetic dancer video.

    Args:
        model: the learned motion model.
        n_frames: number of frames ``T``.
        body: body model (adult defaults when ``None``).
        camera: camera; framed to the image when ``None``.
        height: image height ``H``.
        width: image width ``W``.
        seed: seeds both the walk and the renderer.
        coupled: both arms do the same walk.

    Returns:
        the frames :math:`(T, 3, H, W)`, the angles :math:`(T, 2, 4)` and keypoints.
    """
    from torchballet.render import render_video

    body = body or ArmBody()
    camera = camera or Camera.fit_to_image(body, height, width)
    gen = torch.Generator().manual_seed(seed)
    angles = random_walk(model, n_frames, generator=gen, coupled=coupled)
    frames = render_video(angles, body, camera, height=height, width=width, seed=seed)
    return SynthesizedVideo(
        frames=frames, angles=angles, keypoints=keypoints_2d(angles, body, camera)
    )
