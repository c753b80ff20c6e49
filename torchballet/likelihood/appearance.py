"""What the image likelihood learns of each video: limb widths, background, arm colours.

On the first frame, at its known pose, :func:`fit_widths` finds the limbs' radius
factors whose model lines best fit the frame's edges, and :func:`first_frame_models`
learns the background (:mod:`~torchballet.likelihood.background`), the arms' colours
(:mod:`~torchballet.likelihood.foreground`) and the ``"kl"`` term's reference blocks.
After each tracked frame :func:`update_models` keeps them up to date from the
estimate and its confidence. Both learn from the same two regions
(:func:`limb_regions`): the background from what lies away from the arms (and the
torso box, :class:`TorsoBox`), each limb's colours from its shrunk interior.
"""

from __future__ import annotations

import torch

from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody
from torchballet.body.projection import project_limbs
from torchballet.errors import ShapeError
from torchballet.likelihood.background import (
    BackgroundModel,
    fit_background,
    noise_std,
    reduce_frames,
    select_videos,
    update_background,
)
from torchballet.likelihood.config import ImageLikelihoodConfig
from torchballet.likelihood.foreground import (
    AppearanceModel,
    fit_foreground,
    update_foreground,
)
from torchballet.likelihood.hands import HandModel, fit_hands, hand_centres, update_hands
from torchballet.likelihood.masks import limb_mask_set, torso_mask
from torchballet.likelihood.observation import edge_structure, limb_radius_px
from torchballet.likelihood.scoring import edge_limbs, project_poses, scale_widths
from torchballet.likelihood.texture import block_histograms, colour_features

__all__ = [
    "TorsoBox",
    "fit_widths",
    "limb_regions",
    "first_frame_models",
    "update_models",
]


class TorsoBox:
    """The torso box grown by the background margin, cached per image size.

    Args:
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration (``bg_margin``, ``model_stride``).
    """

    def __init__(self, body: ArmBody, camera: Camera, config: ImageLikelihoodConfig) -> None:
        self.body = body
        self.camera = camera
        self.config = config
        self._cache: torch.Tensor | None = None

    def __call__(self, height: int, width: int) -> torch.Tensor:
        """The box at the models' resolution ``(H, W)``, :math:`(1, 1, H, W)` float."""
        if self._cache is None or self._cache.shape[-2:] != (height, width):
            margin = self.config.bg_margin * limb_radius_px(self.body, self.camera)
            self._cache = torso_mask(self.body, self.camera, height, width, grow=margin,
                                     stride=self.config.model_stride).to(torch.float32)
        return self._cache


def fit_widths(
    frames: torch.Tensor,
    pose: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
) -> torch.Tensor:
    """Radius factors :math:`(B, 4)` whose model lines best fit the frames' edges.

    Every candidate of ``width_scales`` is scored as one "particle" at the known
    pose; the upper arms share a factor, the forearms another (summed over both
    arms: one end-on or hidden arm does not decide), plus a log-normal prior.

    Args:
        frames: checked RGB frames in ``[0, 1]``, :math:`(B, 3, H, W)`.
        pose: the known poses, radians, :math:`(B, A=2, J=4)`.
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration.
    """
    c = config
    _, segments, weight = edge_structure(frames, body, camera, c)
    nb = pose.shape[0]
    scales = torch.tensor(c.width_scales, dtype=torch.float32)
    ns = scales.shape[0]
    angles = pose[:, None].expand(nb, ns, 2, 4)
    # the edge term reads only the boundary lines: the coarsest sample grid will do
    proj = project_limbs(angles, body, camera, blocks_along=1, blocks_across=1,
                         samples_along=1, samples_across=1)
    proj = scale_widths(proj, scales.reshape(1, ns, 1).expand(nb, ns, 4))
    edge = edge_limbs(proj, segments.segments, weight, c)  # (B, ns, 4)
    prior = -0.5 * (scales.log() / c.width_prior).square()  # (ns,)
    upper = edge[..., 0] + edge[..., 2] + 2.0 * prior
    fore = edge[..., 1] + edge[..., 3] + 2.0 * prior
    best_u = scales[upper.argmax(1)]
    best_f = scales[fore.argmax(1)]
    return torch.stack([best_u, best_f, best_u, best_f], dim=1)


def limb_regions(
    pose: torch.Tensor,
    height: int,
    width: int,
    radius_scale: torch.Tensor | None,
    *,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    torso: TorsoBox,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Background pixels :math:`(B, 1, H, W)` and limb interiors :math:`(B, 6, H, W)`.

    The background is what lies farther than ``bg_margin`` from the arms (and, with
    ``bg_exclude_torso``, from the torso box); the interiors are shrunk by
    ``fg_inset``.

    Args:
        pose: radians :math:`(B, A=2, J=4)`.
        height: ``H`` at the models' resolution.
        width: ``W`` at the models' resolution.
        radius_scale: the fitted limb widths :math:`(B, 4)` or ``None``.
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration.
        torso: the video's torso box.
    """
    c = config
    margin = c.bg_margin * limb_radius_px(body, camera)
    grown, inside = limb_mask_set(
        pose, body, camera, height, width, grows=(margin, -c.fg_inset),
        radius_scale=radius_scale, stride=c.model_stride,
    )
    near = grown.any(1, keepdim=True)
    if c.bg_exclude_torso:
        near = near | torso(height, width).bool()
    return (~near).to(torch.float32), inside


def first_frame_models(
    first_observation: torch.Tensor,
    pose: torch.Tensor,
    features: torch.Tensor,
    radius_scale: torch.Tensor | None,
    *,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    torso: TorsoBox,
) -> tuple[torch.Tensor, BackgroundModel, AppearanceModel, HandModel | None]:
    """Each video's reference blocks, background, arm and hand colours from its first frame.

    Args:
        first_observation: checked first frames, RGB in ``[0, 1]``, :math:`(B, 3, H, W)`.
        pose: their poses, radians, float32 :math:`(B, A=2, J=4)`.
        features: the frames' full-resolution colour features :math:`(B, 3, H, W)`.
        radius_scale: the fitted limb widths :math:`(B, 4)` or ``None``.
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration.
        torso: the video's torso box.

    Returns:
        the reference block histograms :math:`(B, 4, n_blocks, bins^3)`, the
        background model, the arms' colour model and the hands' (``None`` unless
        ``config.uses_hands``).
    """
    c = config
    proj = project_poses(pose[:, None], body, camera, c, radius_scale)
    hist = block_histograms(features, proj.samples, c.bins)  # (B, 1, 4, nb, n)
    reference = hist[:, 0].detach()
    reduced = reduce_frames(first_observation.to(torch.float32), c.model_stride)
    model_features = colour_features(reduced)
    h, w = model_features.shape[-2:]
    seen, inside = limb_regions(pose, h, w, radius_scale, body=body, camera=camera,
                                config=c, torso=torso)
    trusted = None
    if c.bg_exclude_torso:  # the torso box's fill would come from legs and neck
        trusted = 1.0 - torso(h, w).expand_as(seen)
    background = fit_background(
        model_features, seen, noise_std(reduced), bins=c.colour_bins,
        std_floor=c.bg_std_floor, window=c.bg_window, inpaint_weight=c.bg_inpaint_weight,
        trusted_fill=trusted,
    )
    appearance = fit_foreground(model_features, inside, bins=c.colour_bins)
    hands = None
    if c.uses_hands:
        hands = fit_hands(
            model_features, inside, hand_centres(pose, body, camera, c.hand_reach),
            _hand_radius_px(body, camera, c), bins=c.colour_bins, background=seen,
            torso=torso(h, w), stride=c.model_stride, max_overlap=c.hand_max_overlap,
        )
    return reference, background, appearance, hands


def _hand_radius_px(body: ArmBody, camera: Camera, config: ImageLikelihoodConfig) -> float:
    """The scored hand disc's radius in full-resolution pixels."""
    return config.hand_radius * body.hand_length * camera.scale


def update_models(
    observation: torch.Tensor,
    estimate: torch.Tensor,
    confidence: torch.Tensor,
    features: torch.Tensor,
    *,
    background: BackgroundModel,
    appearance: AppearanceModel,
    reference: torch.Tensor | None,
    radius_scale: torch.Tensor | None,
    body: ArmBody,
    camera: Camera,
    config: ImageLikelihoodConfig,
    torso: TorsoBox,
    index: torch.Tensor | None = None,
    hands: HandModel | None = None,
) -> tuple[BackgroundModel, AppearanceModel, torch.Tensor | None, HandModel | None]:
    """The models after one tracked frame (see :meth:`ImageLikelihood.update`).

    Args:
        observation: the checked frames, RGB in ``[0, 1]``, :math:`(B, 3, H, W)`.
        estimate: their pose estimates, radians :math:`(B, A=2, J=4)`.
        confidence: trust per arm in ``[0, 1]``, :math:`(B, A=2)`.
        features: the frames' colour features at the models' resolution.
        background: the background models.
        appearance: the arms' colour models.
        reference: the ``"kl"`` term's reference blocks or ``None``.
        radius_scale: the fitted limb widths or ``None``.
        body: the body model.
        camera: the camera of the video.
        config: the likelihood's configuration.
        torso: the video's torso box.
        index: the colour bins of ``features`` (``colour_bin_index``) if already computed.
        hands: the hands' colour model or ``None``; it follows the frame when
            ``config.hand_rate > 0``.

    Returns:
        the background, the arms' colour model, the reference blocks (the same
        object unless ``kl_update`` changes them) and the hands' model (the same
        object unless ``hand_rate > 0``).

    Raises:
        ShapeError: frames of another size than the first.
    """
    c = config
    nb = observation.shape[0]
    h, w = features.shape[-2:]
    bg = select_videos(background, nb)
    if tuple(bg.mean.shape[-2:]) != (h, w):
        raise ShapeError(
            f"frames are {observation.shape[-2]}x{observation.shape[-1]} but the "
            f"likelihood was initialised on frames of another size"
        )
    fg = appearance
    if fg.batch_size == 1 and nb > 1:
        fg = AppearanceModel(fg.histogram.expand(nb, -1, -1))
    scale = radius_scale
    if scale is not None and scale.shape[0] != nb:
        scale = scale.expand(nb, -1)
    away, inside = limb_regions(estimate, h, w, scale, body=body, camera=camera, config=c,
                                torso=torso)
    conf = confidence.detach().to(torch.float32)
    background = update_background(
        bg, features, away, conf.amin(1), rate=c.bg_rate, std_floor=c.bg_std_floor,
        index=index,
    )
    appearance = update_foreground(
        fg, features, inside, conf, rate=c.fg_rate, min_confidence=c.fg_min_confidence,
        index=index,
    )
    if c.kl_update and c.uses_kl and reference is not None:
        ref = reference.expand(nb, *reference.shape[1:])
        proj = project_poses(estimate.detach().to(torch.float32)[:, None], body, camera, c,
                             radius_scale)
        full = colour_features(observation.to(torch.float32))
        blocks = block_histograms(full, proj.samples, c.bins)[:, 0]  # (B, 4, nb, n)
        arm = conf.repeat_interleave(2, dim=1)  # (B, 4)
        share = (c.fg_rate * arm * (arm >= c.fg_min_confidence)).reshape(nb, 4, 1, 1)
        reference = (1.0 - share) * ref + share * blocks
    if hands is not None and c.uses_hands and c.hand_rate > 0:
        hands = update_hands(
            hands, features, inside, hand_centres(estimate.detach().to(torch.float32), body,
                                                  camera, c.hand_reach),
            _hand_radius_px(body, camera, c), conf.amin(1), bins=c.colour_bins,
            rate=c.hand_rate, min_confidence=c.fg_min_confidence, torso=torso(h, w),
            stride=c.model_stride, index=index,
        )
    return background, appearance, reference, hands
