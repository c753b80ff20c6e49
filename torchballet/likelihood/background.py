"""A per-video background model for a static camera, kept up to date while tracking.

Everything that is not the moving arms is background: the room, and also the fixed
torso and head of the body model (they do not move in the image of a static camera).
The model of video ``b`` holds, per pixel, a Gaussian over the colour features of
:func:`~torchballet.likelihood.texture.colour_features` (mean and variance per
channel) and how much that pixel has been seen (``known`` in ``[0, 1]``: pixels under
the arms in the first frame are unknown until the arms move off them), plus a global
colour histogram of all background pixels for robustness (noise, small camera shake,
what a pixel's Gaussian has not seen). Its colour density is::

    p_bg(x, pixel) = k (1 - g) N(x; mean, var) + (1 - k (1 - g)) p_global(x)

with ``k`` the pixel's ``known`` and ``g`` the global weight; ``p_global`` mixes the
histogram with a uniform floor. A global brightness gain (the median over known
pixels of observed / learned intensity) absorbs lighting drift before the Gaussian
is evaluated.

Functional core: :func:`limb_distance` (the signed pixel distance to the projected
arms: the silhouette), :func:`fit_background`, :func:`update_background` (a running
average over the pixels far from the estimate's silhouette) and
:func:`background_log_density`. :class:`~torchballet.likelihood.image.ImageLikelihood`
holds one :class:`BackgroundModel` per video.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from torchballet._checks import check_shape
from torchballet.body.camera import Camera, project_points
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.body.projection import torso_lines
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.texture import colour_histogram, histogram_density

__all__ = [
    "BackgroundModel",
    "limb_distance",
    "torso_distance",
    "local_variance",
    "noise_std",
    "feature_noise_var",
    "inpaint",
    "fit_background",
    "update_background",
    "brightness_gain",
    "background_log_density",
    "select_videos",
]

#: parts of :func:`limb_distance`: the four limbs (projection order), then the two hands.
N_PARTS = 6
_LOG_2PI = math.log(2.0 * math.pi)


class BackgroundModel(NamedTuple):
    """Learned background of ``B`` videos (see the module docstring).

    Attributes:
        mean: per-pixel mean colour features, shape :math:`(B, C, H, W)`.
        var: per-pixel variance of the features, shape :math:`(B, C, H, W)`.
        known: how much each pixel has been seen, in ``[0, 1]``, shape :math:`(B, 1, H, W)`.
        histogram: global background colour histogram, shape :math:`(B, bins ** C)`.
        noise: the camera's pixel noise (RGB standard deviation) per video, :math:`(B,)`.
    """

    mean: torch.Tensor
    var: torch.Tensor
    known: torch.Tensor
    histogram: torch.Tensor
    noise: torch.Tensor

    @property
    def batch_size(self) -> int:
        """``B``, the number of videos."""
        return int(self.mean.shape[0])


def select_videos(model: BackgroundModel, batch: int) -> BackgroundModel:
    """The model for a batch of ``batch`` videos: itself, or one video's broadcast.

    Raises:
        ShapeError: when the model holds neither ``batch`` videos nor one.
    """
    if model.batch_size == batch:
        return model
    if model.batch_size == 1:
        return BackgroundModel(*(t.expand(batch, *t.shape[1:]) for t in model))
    raise ShapeError(
        f"the background model was fitted on B={model.batch_size} videos but the frames "
        f"have B={batch}; initialize the likelihood on this batch"
    )


def _part_geometry(
    angles: torch.Tensor, body: ArmBody, camera: Camera
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Start, end ``(..., 6, 2)`` pixels and radii ``(6, 2)`` pixels of limbs and hands."""
    joints = project_points(forward_kinematics(angles, body), camera)  # (..., 2, 3, 2)
    elbow_wrist = joints[..., 2, :] - joints[..., 1, :]
    length = torch.sqrt((elbow_wrist * elbow_wrist).sum(-1, keepdim=True) + 1e-6)
    hand_px = body.hand_length * camera.scale
    tips = joints[..., 2, :] + elbow_wrist / length * hand_px  # (..., 2, 2)
    starts = torch.cat([joints[..., 0:2, :], joints[..., 2:3, :]], dim=-2)  # (..., A, 3, 2)
    ends = torch.cat([joints[..., 1:3, :], tips.unsqueeze(-2)], dim=-2)
    # order: R upper, R fore, L upper, L fore, R hand, L hand
    order = [0, 1, 3, 4, 2, 5]
    lead = angles.shape[:-2]
    a = starts.reshape(*lead, 6, 2)[..., order, :]
    b = ends.reshape(*lead, 6, 2)[..., order, :]
    hand_r = max(0.5 * body.hand_length, 1.15 * body.forearm_radius_end)
    radii = torch.tensor(
        [
            [body.upper_arm_radius, body.upper_arm_radius_end],
            [body.forearm_radius, body.forearm_radius_end],
            [body.upper_arm_radius, body.upper_arm_radius_end],
            [body.forearm_radius, body.forearm_radius_end],
            [body.forearm_radius_end, hand_r],
            [body.forearm_radius_end, hand_r],
        ],
        dtype=angles.dtype,
        device=angles.device,
    ) * camera.scale
    return a, b, radii


def limb_distance(
    pose: torch.Tensor,
    body: ArmBody,
    camera: Camera,
    height: int,
    width: int,
    radius_scale: torch.Tensor | None = None,
) -> torch.Tensor:
    """Signed pixel distance to each projected limb and hand (negative inside).

    Each part is a tapered capsule around its projected axis with the body model's
    radii (the hands: a capsule from the wrist along the forearm, ``hand_length`` long).
    The arms' silhouette is ``distance.amin(1) <= 0``.

    Args:
        pose: radians with shape :math:`(B, A=2, J=4)`.
        body: the body model.
        camera: the camera.
        height: image height ``H``.
        width: image width ``W``.
        radius_scale: factors on the four limbs' radii per video, :math:`(B, 4)`
            (e.g. fitted to the video's limb widths); ``None`` keeps the body's.

    Returns:
        distances in pixels with shape :math:`(B, 6, H, W)`: right upper arm, right
        forearm, left upper arm, left forearm, right hand, left hand.

    Example:
        >>> cam = Camera.fit_to_image(ArmBody(), 48, 64)
        >>> limb_distance(torch.zeros(1, 2, 4), ArmBody(), cam, 48, 64).shape
        torch.Size([1, 6, 48, 64])
    """
    check_shape(pose, (None, 2, 4), "pose")
    pose = pose.detach().to(torch.float32)
    a, b, radii = _part_geometry(pose, body, camera)  # (B, 6, 2), (B, 6, 2), (6, 2)
    ys = torch.arange(height, dtype=torch.float32, device=pose.device)
    xs = torch.arange(width, dtype=torch.float32, device=pose.device)
    px = xs.reshape(1, 1, 1, width)
    py = ys.reshape(1, 1, height, 1)
    ab = b - a
    len2 = (ab * ab).sum(-1).clamp(min=1e-6)[..., None, None]  # (B, 6, 1, 1)
    rx = px - a[..., 0, None, None]
    ry = py - a[..., 1, None, None]
    t = ((rx * ab[..., 0, None, None] + ry * ab[..., 1, None, None]) / len2).clamp_(0.0, 1.0)
    dx = rx - t * ab[..., 0, None, None]
    dy = ry - t * ab[..., 1, None, None]
    r0 = radii[:, 0].reshape(1, N_PARTS, 1, 1)
    r1 = radii[:, 1].reshape(1, N_PARTS, 1, 1)
    if radius_scale is not None:
        check_shape(radius_scale, (pose.shape[0], 4), "radius_scale")
        # the hands keep their size; the limbs' radii scale
        ones = torch.ones(pose.shape[0], 2, dtype=torch.float32, device=pose.device)
        k = torch.cat([radius_scale.to(torch.float32), ones], 1).reshape(-1, N_PARTS, 1, 1)
        r0, r1 = r0 * k, r1 * k
    return torch.sqrt(dx * dx + dy * dy) - (r0 + (r1 - r0) * t)


def torso_distance(body: ArmBody, camera: Camera, height: int, width: int) -> torch.Tensor:
    """Signed pixel distance to the body model's torso box (negative inside).

    The torso does not move but wears the arms' clothing: a background that learned it
    would explain an arm in front of it as well as the torso itself.

    Args:
        body: the body model.
        camera: the camera.
        height: image height ``H``.
        width: image width ``W``.

    Returns:
        distances in pixels with shape :math:`(1, 1, H, W)` (the largest signed distance
        to the box's four edge lines: exact inside, a lower bound outside).
    """
    lines = torso_lines(body, camera)  # (4, 2, 2) (line, end, uv)
    a, b = lines[:, 0], lines[:, 1]
    centre = a.mean(0)
    d = b - a
    normal = torch.stack([d[:, 1], -d[:, 0]], dim=-1)
    normal = normal / torch.sqrt((normal * normal).sum(-1, keepdim=True) + 1e-9)
    # outward normals: away from the box's centre
    flip = ((centre - a) * normal).sum(-1, keepdim=True) > 0
    normal = torch.where(flip, -normal, normal)
    ys = torch.arange(height, dtype=torch.float32).reshape(1, height, 1)
    xs = torch.arange(width, dtype=torch.float32).reshape(1, 1, width)
    signed = (xs - a[:, 0, None, None]) * normal[:, 0, None, None] + (
        ys - a[:, 1, None, None]
    ) * normal[:, 1, None, None]
    return signed.amax(0)[None, None]


def noise_std(frames: torch.Tensor) -> torch.Tensor:
    """Pixel noise of each frame, RGB standard deviation (robust, from one frame).

    The median absolute response to the 3x3 kernel ``[[1,-2,1],[-2,4,-2],[1,-2,1]]``
    (which cancels smooth image structure; its L2 norm is 6), scaled to a Gaussian's
    standard deviation; the median ignores the edges.

    Args:
        frames: RGB in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.

    Returns:
        noise standard deviations with shape :math:`(B,)`.
    """
    k = torch.tensor([[1.0, -2.0, 1.0], [-2.0, 4.0, -2.0], [1.0, -2.0, 1.0]])
    nb, nc = frames.shape[:2]
    resp = F.conv2d(frames.detach().to(torch.float32).reshape(nb * nc, 1, *frames.shape[2:]),
                    k.reshape(1, 1, 3, 3))
    mad = resp.abs().flatten(1).median(dim=1).values.reshape(nb, nc).mean(1)
    return mad / (0.6745 * 6.0)


def feature_noise_var(
    features: torch.Tensor, noise: torch.Tensor, floor: float = 0.05
) -> torch.Tensor:
    """Variance of the colour features caused by RGB pixel noise (first-order propagation).

    With ``r = (R + f/3) / (S + f)``, ``S = R + G + B`` and independent noise of variance
    ``s^2`` per channel: ``var r = s^2 ((1 - r)^2 + 2 r^2) / (S + f)^2`` (likewise ``g``)
    and ``var I = s^2 / 3``. Dark pixels have noisy chromaticity.

    Args:
        features: ``(r, g, I)`` from :func:`~torchballet.likelihood.texture.colour_features`,
            :math:`(B, 3, H, W)`.
        noise: RGB noise standard deviations :math:`(B,)`.
        floor: the ``floor`` of :func:`~torchballet.likelihood.texture.colour_features`.

    Returns:
        variances with shape :math:`(B, 3, H, W)`.
    """
    s2 = noise.reshape(-1, 1, 1, 1).square()
    chroma = features[:, :2]
    total = 3.0 * features[:, 2:3] + floor
    var_c = s2 * ((1.0 - chroma).square() + 2.0 * chroma.square()) / total.square()
    return torch.cat([var_c, (s2 / 3.0).expand_as(total)], dim=1)


def local_variance(features: torch.Tensor, window: int) -> torch.Tensor:
    """Per-channel variance of each pixel's ``window x window`` neighbourhood.

    A pixel on a textured or edge-rich part of the background is less certain under
    small shifts (blur, compression, camera shake) than one on a flat wall.

    Args:
        features: shape :math:`(B, C, H, W)`.
        window: odd neighbourhood size in pixels (1: zeros).

    Returns:
        variances with shape :math:`(B, C, H, W)`.
    """
    if window <= 1:
        return torch.zeros_like(features)
    pad = window // 2
    padded = F.pad(features, (pad, pad, pad, pad), mode="replicate")
    m1 = F.avg_pool2d(padded, window, stride=1)
    m2 = F.avg_pool2d(padded * padded, window, stride=1)
    return (m2 - m1 * m1).clamp_(min=0.0)


def inpaint(features: torch.Tensor, unknown: torch.Tensor, radius: float = 5.0) -> torch.Tensor:
    """Fill the unknown pixels of each image from their surroundings (OpenCV Telea).

    Args:
        features: values in ``[0, 1]`` with shape :math:`(B, 3, H, W)`.
        unknown: ``True`` (or 1) where a pixel is to be filled, :math:`(B, 1, H, W)`.
        radius: neighbourhood of the fill, pixels.

    Returns:
        the filled images, :math:`(B, 3, H, W)` (known pixels unchanged up to 1/255).
    """
    check_shape(features, (None, 3, None, None), "features")
    imgs = (features.detach().permute(0, 2, 3, 1).clamp(0, 1) * 255.0 + 0.5)
    imgs8 = imgs.to(torch.uint8).cpu().numpy()
    masks = (unknown.detach()[:, 0] > 0.5).to(torch.uint8).cpu().numpy()
    out = np.stack([
        cv2.inpaint(np.ascontiguousarray(img), np.ascontiguousarray(m), radius, cv2.INPAINT_TELEA)
        if m.any() else img
        for img, m in zip(imgs8, masks)  # one call per video
    ])
    filled = torch.from_numpy(out).to(features.device, torch.float32).div_(255.0)
    filled = filled.permute(0, 3, 1, 2)
    keep = unknown.detach() <= 0.5
    return torch.where(keep, features.detach().to(torch.float32), filled)


def _background_weight(distance: torch.Tensor, margin: torch.Tensor | float) -> torch.Tensor:
    """1 where a pixel is farther than ``margin`` pixels from every part, ``(B, 1, H, W)``."""
    return (distance.amin(1, keepdim=True) > margin).to(torch.float32)


def fit_background(
    features: torch.Tensor,
    distance: torch.Tensor,
    noise: torch.Tensor,
    *,
    margin: float,
    bins: int,
    std_floor: float,
    window: int = 5,
    inpaint_weight: float = 0.0,
    trusted_fill: torch.Tensor | None = None,
) -> BackgroundModel:
    """Learn the background from one frame, away from the arms at their known pose.

    The pixels near the arms are not seen; with ``inpaint_weight > 0`` they start from
    their surroundings filled in (:func:`inpaint`, from the seen pixels only: the wall
    beside an arm is a better guess of what lies behind it than the frame's global
    colours), with that weight as their ``known`` and a wider variance. Fills outside
    ``trusted_fill`` (e.g. inside the torso box, which the fill would paint with the
    colours of legs or neck) stay unknown.

    Args:
        features: colour features in ``[0, 1]`` with shape :math:`(B, C, H, W)`.
        distance: distances to the body's moving (and optionally clothed) parts at the
            frame's pose, :math:`(B, N, H, W)` (:func:`limb_distance`, maybe with
            :func:`torso_distance`).
        noise: RGB noise standard deviation per video, :math:`(B,)` (:func:`noise_std`).
        margin: pixels nearer than this to the arms' silhouette stay unknown.
        bins: bins per channel of the global histogram.
        std_floor: least standard deviation of a pixel's Gaussian, per channel.
        window: neighbourhood of the initial variance (:func:`local_variance`).
        inpaint_weight: ``known`` of the filled-in pixels, in ``[0, 1)``.
        trusted_fill: where a fill may be trusted, :math:`(B, 1, H, W)` in ``{0, 1}``;
            ``None``: everywhere.

    Returns:
        the :class:`BackgroundModel` of the ``B`` videos.
    """
    check_shape(features, (None, None, None, None), "features")
    check_shape(distance, (features.shape[0], None, *features.shape[2:]), "distance")
    check_shape(noise, (features.shape[0],), "noise")
    if not std_floor > 0:
        raise ConfigError(f"background std_floor must be > 0, got {std_floor}")
    if not 0.0 <= inpaint_weight < 1.0:
        raise ConfigError(f"inpaint_weight must be in [0, 1), got {inpaint_weight}")
    feats = features.detach().to(torch.float32)
    seen = _background_weight(distance, margin)
    hist = colour_histogram(feats, seen, bins)[:, 0]
    mean = feats.clone()
    # a pixel's next value differs from this one by two draws of the noise
    noise_var = feature_noise_var(feats, noise)
    var = (local_variance(feats, window) + 2.0 * noise_var).clamp_(min=std_floor**2)
    known = seen
    if inpaint_weight > 0 and feats.shape[1] == 3:
        mean = inpaint(feats, 1.0 - seen)
        # the fill is a guess: its variance is that of its neighbourhood, at least 4 floors
        fill_var = local_variance(mean, 2 * window + 1) + 2.0 * feature_noise_var(mean, noise)
        var = torch.where(seen > 0.5, var, fill_var.clamp(min=(2 * std_floor) ** 2))
        trust = torch.ones_like(seen) if trusted_fill is None else trusted_fill.to(seen)
        known = seen + (1.0 - seen) * inpaint_weight * trust
    return BackgroundModel(mean=mean, var=var, known=known, histogram=hist,
                           noise=noise.detach().to(torch.float32))


def update_background(
    model: BackgroundModel,
    features: torch.Tensor,
    distance: torch.Tensor,
    confidence: torch.Tensor,
    *,
    rate: float,
    margin: float,
    std_floor: float,
    window: int = 5,
) -> BackgroundModel:
    """One running-average step over the pixels far from the estimate's silhouette.

    A pixel farther than ``margin`` from the arms is blended into its Gaussian at
    ``rate * confidence`` (an unknown pixel takes the new value outright, scaled by the
    confidence alone); the global histogram moves at the same rate. Pixels near the
    estimate are left as they are, so a moving arm is not learned as background.

    Args:
        model: the current model of ``B`` videos.
        features: the frame's colour features, :math:`(B, C, H, W)`.
        distance: distances to the body's parts at the frame's estimate,
            :math:`(B, N, H, W)` (as in :func:`fit_background`).
        confidence: trust in the estimate per video in ``[0, 1]``, :math:`(B,)`.
        rate: update rate per frame in ``[0, 1]``.
        margin: pixels.
        std_floor: least standard deviation per channel.
        window: neighbourhood of the variance of newly seen pixels.

    Returns:
        the updated :class:`BackgroundModel`.
    """
    nb = model.batch_size
    check_shape(features, (nb, model.mean.shape[1], *model.mean.shape[2:]), "features")
    check_shape(distance, (nb, None, *model.mean.shape[2:]), "distance")
    check_shape(confidence, (nb,), "confidence")
    feats = features.detach().to(torch.float32)
    conf = confidence.detach().to(torch.float32).clamp(0.0, 1.0).reshape(nb, 1, 1, 1)
    away = _background_weight(distance, margin)
    known = model.known
    w = away * conf * torch.maximum(torch.full_like(known, rate), 1.0 - known)  # (B, 1, H, W)
    resid2 = (feats - model.mean).square()
    fresh = local_variance(feats, window) + 2.0 * feature_noise_var(feats, model.noise)
    target_var = known * resid2 + (1.0 - known) * fresh
    mean = model.mean + w * (feats - model.mean)
    # the variance never falls below the camera noise at the pixel's colour
    least = feature_noise_var(mean, model.noise).clamp_(min=std_floor**2)
    var = torch.maximum((1.0 - w) * model.var + w * target_var, least)
    new_known = known + away * conf * (1.0 - known)
    frame_hist = colour_histogram(feats, away, _bins_of(model))[:, 0]
    h_rate = rate * conf.reshape(nb, 1) * (away.flatten(1).amax(1, keepdim=True))
    hist = (1.0 - h_rate) * model.histogram + h_rate * frame_hist
    return BackgroundModel(mean=mean, var=var, known=new_known, histogram=hist,
                           noise=model.noise)


def _bins_of(model: BackgroundModel) -> int:
    n_bins, nc = model.histogram.shape[-1], model.mean.shape[1]
    bins = round(n_bins ** (1.0 / nc))
    assert bins**nc == n_bins
    return int(bins)


def brightness_gain(
    model: BackgroundModel, features: torch.Tensor, stride: int = 4
) -> torch.Tensor:
    """Global brightness gain of each frame against its background model.

    The median, over known pixels (every ``stride``-th row and column), of the observed
    intensity divided by the learned one: lighting drift and camera auto-exposure
    scale the intensity channel of the whole frame alike.

    Args:
        model: the background of ``B`` videos.
        features: colour features (intensity last) with shape :math:`(B, C, H, W)`.
        stride: subsampling of the pixels.

    Returns:
        gains with shape :math:`(B,)` (1 where no pixel is known).
    """
    obs = features[:, -1, ::stride, ::stride].flatten(1)
    ref = model.mean[:, -1, ::stride, ::stride].flatten(1)
    ok = (model.known[:, 0, ::stride, ::stride].flatten(1) > 0.5) & (ref > 0.05)
    ratio = torch.where(ok, obs / ref.clamp(min=0.05), torch.full_like(obs, math.nan))
    gain = torch.nanmedian(ratio, dim=1).values
    return torch.where(torch.isfinite(gain), gain, torch.ones_like(gain)).clamp(0.25, 4.0)


def background_log_density(
    model: BackgroundModel,
    features: torch.Tensor,
    *,
    global_weight: float,
    uniform: float,
    gain: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log p_bg(x, pixel)`` of every pixel (the mixture of the module docstring).

    Args:
        model: the background of ``B`` videos.
        features: colour features with shape :math:`(B, C, H, W)`.
        global_weight: ``g``, share of the global histogram where a pixel is known.
        uniform: share of the uniform density inside ``p_global``.
        gain: brightness gains :math:`(B,)` applied to the learned intensity, or ``None``.

    Returns:
        log densities with shape :math:`(B, 1, H, W)`.
    """
    nb, nc = features.shape[:2]
    check_shape(features, (model.batch_size, model.mean.shape[1], *model.mean.shape[2:]),
                "features")
    mean = model.mean
    if gain is not None:
        scale = torch.ones(nb, nc, 1, 1, dtype=mean.dtype, device=mean.device)
        scale[:, -1, 0, 0] = gain
        mean = mean * scale
        var = model.var * scale.square().clamp(min=1.0)
    else:
        var = model.var
    feats = features.to(torch.float32)
    log_gauss = -0.5 * (
        ((feats - mean).square() / var).sum(1, keepdim=True)
        + var.log().sum(1, keepdim=True)
        + nc * _LOG_2PI
    )
    dens = histogram_density(model.histogram[:, None], feats, _bins_of(model))
    log_global = torch.log((1.0 - uniform) * dens + uniform)
    k = model.known * (1.0 - global_weight)
    return torch.logaddexp(
        torch.log(k.clamp(min=1e-6)) + log_gauss, torch.log((1.0 - k).clamp(min=1e-6)) + log_global
    )
