import math

import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.background import (
    BackgroundModel,
    background_log_density,
    brightness_gain,
    feature_noise_var,
    fit_background,
    inpaint,
    limb_masks,
    local_variance,
    noise_std,
    select_videos,
    torso_mask,
    update_background,
)
from torchballet.likelihood.texture import colour_features

BODY = ArmBody()
H, W = 60, 80
CAM = Camera.fit_to_image(BODY, H, W)
POSE = torch.tensor([[0.3, 0.2, 0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])


def scene(seed: int, noise: float = 0.02) -> torch.Tensor:
    """A fixed room (a gradient and two boxes) plus fresh noise, ``(1, 3, H, W)``."""
    g = torch.Generator().manual_seed(seed)
    img = torch.zeros(3, H, W)
    img[0] = torch.linspace(0.3, 0.7, W)
    img[1] = 0.5
    img[2] = torch.linspace(0.6, 0.4, H)[:, None]
    img[:, 5:20, 5:25] = torch.tensor([0.8, 0.2, 0.2])[:, None, None]
    img[:, 40:55, 50:75] = torch.tensor([0.1, 0.6, 0.3])[:, None, None]
    return (img + noise * torch.randn(3, H, W, generator=g)).clamp(0, 1)[None]


def away_from(pose: torch.Tensor, margin: float = 2.0) -> torch.Tensor:
    """Pixels farther than ``margin`` from the arms at ``pose (A, J)``, ``(1, 1, H, W)``."""
    near = limb_masks(pose[None], BODY, CAM, H, W, grow=margin).any(1, keepdim=True)
    return (~near).float()


def fitted(seed: int = 0) -> tuple[BackgroundModel, torch.Tensor]:
    frame = scene(seed)
    feats = colour_features(frame)
    seen = away_from(POSE)
    model = fit_background(feats, seen, noise_std(frame), bins=8, std_floor=0.02)
    return model, seen


def test_smoke():
    model, seen = fitted()
    assert limb_masks(POSE[None], BODY, CAM, H, W).shape == (1, 6, H, W)
    assert model.mean.shape == model.var.shape == (1, 3, H, W)
    assert model.known.shape == (1, 1, H, W) and model.histogram.shape == (1, 512)
    assert model.noise.shape == (1,)
    feats = colour_features(scene(1))
    logp = background_log_density(model, feats, global_weight=0.1, uniform=0.05)
    assert logp.shape == (1, 1, H, W) and bool(torch.isfinite(logp).all())
    updated = update_background(model, feats, seen, torch.ones(1), rate=0.1, std_floor=0.02)
    assert updated.mean.shape == model.mean.shape
    assert torso_mask(BODY, CAM, H, W).shape == (1, 1, H, W)
    assert select_videos(model, 3).mean.shape == (3, 3, H, W)


def test_exception():
    model, seen = fitted()
    feats = colour_features(scene(1))
    with pytest.raises(ShapeError):
        limb_masks(POSE, BODY, CAM, H, W)  # no batch axis
    with pytest.raises(ShapeError):
        limb_masks(POSE[None], BODY, CAM, H, W, radius_scale=torch.ones(1, 3))
    with pytest.raises(ConfigError):
        fit_background(feats, seen, torch.ones(1), bins=8, std_floor=0.0)
    with pytest.raises(ConfigError):
        fit_background(feats, seen, torch.ones(1), bins=8, std_floor=0.02, inpaint_weight=1.0)
    with pytest.raises(ShapeError):
        fit_background(feats, seen[:, :, :5], torch.ones(1), bins=8, std_floor=0.02)
    with pytest.raises(ShapeError):
        update_background(model, feats, seen, torch.ones(2), rate=0.1, std_floor=0.02)
    with pytest.raises(ShapeError, match="B=2"):
        select_videos(BackgroundModel(*(t.expand(2, *t.shape[1:]) for t in model)), 3)


def test_limb_masks_mark_the_projected_arms():
    cam = Camera.fit_to_image(BODY, 240, 320)
    masks = limb_masks(POSE[None], BODY, cam, 240, 320)
    kp = keypoints_2d(POSE, BODY, cam)  # (A, 3, 2): shoulder, elbow, wrist
    mid = 0.5 * (kp[0, 0] + kp[0, 1])  # middle of the right upper arm
    u, v = int(mid[0].round()), int(mid[1].round())
    assert bool(masks[0, 0, v, u]) and not bool(masks[0, 2, v, u])
    assert not bool(masks[0, :, 0, 0].any())  # the image corner is in no part
    # the mask's area is the capsule's: a trapezoid plus two half discs
    r0 = BODY.upper_arm_radius * cam.scale
    r1 = BODY.upper_arm_radius_end * cam.scale
    length = float((kp[0, 1] - kp[0, 0]).norm())
    area = length * (r0 + r1) + 0.5 * math.pi * (r0**2 + r1**2)
    assert abs(float(masks[0, 0].sum()) / area - 1.0) < 0.1
    # growing widens, a negative growth shrinks, a wider scale widens
    grown = limb_masks(POSE[None], BODY, cam, 240, 320, grow=3.0)
    shrunk = limb_masks(POSE[None], BODY, cam, 240, 320, grow=-2.0)
    wide = limb_masks(POSE[None], BODY, cam, 240, 320, radius_scale=torch.full((1, 4), 2.0))
    assert bool((grown | ~masks).all()) and bool((masks | ~shrunk).all())
    assert int(wide[0, :4].sum()) > int(masks[0, :4].sum())


def test_torso_mask_covers_the_box():
    m = torso_mask(BODY, CAM, H, W)[0, 0]
    centre = keypoints_2d(torch.zeros(2, 4), BODY, CAM)[:, 0].mean(0)  # between shoulders
    u = int(centre[0].round())
    v = int(centre[1].round()) + 5  # just below the neck base
    assert bool(m[v, u]) and not bool(m[0, 0])
    assert int(torso_mask(BODY, CAM, H, W, grow=2.0).sum()) > int(m.sum())


def test_background_explains_the_room_not_a_new_object(seed):
    model, _ = fitted(seed)
    same = scene(seed + 100)  # the room, fresh noise
    changed = same.clone()
    changed[:, :, 25:35, 60:70] = torch.tensor([0.9, 0.9, 0.1])[:, None, None]
    for frame, expect_high in ((same, True), (changed, False)):
        logp = background_log_density(model, colour_features(frame), global_weight=0.1,
                                      uniform=0.05)
        patch = float(logp[0, 0, 25:35, 60:70].mean())
        assert (patch > 2.0) == expect_high, patch


def test_update_learns_far_pixels_and_spares_the_arms(seed):
    model, seen = fitted(seed)
    brighter = colour_features((scene(seed + 1) * 1.3).clamp(0, 1))
    updated = update_background(model, brighter, seen, torch.ones(1), rate=0.2, std_floor=0.02)
    near = seen < 0.5
    far = ~near & (model.known > 0.5)
    step = (updated.mean - model.mean).abs().sum(1, keepdim=True)
    assert float(step[near].max()) == 0.0
    expected = 0.2 * (brighter - model.mean).abs().sum(1, keepdim=True)
    torch.testing.assert_close(step[far], expected[far], atol=1e-5, rtol=1e-4)
    # zero confidence: nothing moves
    frozen = update_background(model, brighter, seen, torch.zeros(1), rate=0.2, std_floor=0.02)
    torch.testing.assert_close(frozen.mean, model.mean)
    # pixels first hidden by the arms are learned when the arms are elsewhere
    away = away_from(POSE + 1.0)
    later = update_background(model, brighter, away, torch.ones(1), rate=0.2, std_floor=0.02)
    newly = (model.known < 0.5) & (away > 0.5)
    assert bool(newly.any()) and bool((later.known[newly] == 1.0).all())


def test_brightness_gain_finds_a_global_scale(seed):
    model, _ = fitted(seed)
    frame = scene(seed + 7, noise=0.0)
    gain = brightness_gain(model, colour_features((frame * 1.25).clamp(0, 1)))
    assert abs(float(gain[0]) - 1.25) < 0.05


def test_noise_std_and_its_feature_variance(seed):
    g = torch.Generator().manual_seed(seed)
    base = scene(0, noise=0.0)
    sigma = 0.03
    frames = (base + sigma * torch.randn(400, 3, H, W, generator=g)).clamp(0, 1)
    est = noise_std(frames[:4])
    assert torch.all((est - sigma).abs() < 0.2 * sigma), est
    # first-order propagation matches the spread of the features over the noise draws
    feats = colour_features(frames)
    empirical = feats.var(0)
    predicted = feature_noise_var(colour_features(base), torch.tensor([sigma]))[0]
    ratio = (empirical / predicted)[:, 10:50, 30:45]  # a patch away from clamping
    assert 0.8 < float(ratio.median()) < 1.25


def test_inpaint_fills_from_the_surroundings():
    img = torch.zeros(1, 3, 20, 20)
    img[:, 0] = 0.6
    img[:, 1] = 0.3
    hole = torch.zeros(1, 1, 20, 20)
    hole[..., 8:12, 8:12] = 1.0
    damaged = img.clone()
    damaged[..., 8:12, 8:12] = 1.0
    out = inpaint(damaged, hole)
    torch.testing.assert_close(out, img, atol=0.02, rtol=0)


def test_local_variance_of_flat_and_noisy_regions():
    flat = torch.full((1, 3, 10, 10), 0.5)
    assert float(local_variance(flat, 5).max()) < 1e-10
    assert torch.equal(local_variance(flat, 1), torch.zeros_like(flat))


def test_reduced_masks_match_reduced_frames():
    """A mask drawn at stride 2 is the full mask's 2x2 majority, up to its boundary."""
    from torchballet.likelihood.background import reduce_frames

    cam = Camera.fit_to_image(BODY, 240, 320)
    full = limb_masks(POSE[None], BODY, cam, 240, 320)[0, :4].any(0).float()
    half = limb_masks(POSE[None], BODY, cam, 120, 160, stride=2)[0, :4].any(0).float()
    pooled = reduce_frames(full[None, None], 2)[0, 0]
    agree = ((pooled > 0.5) == (half > 0.5)).float().mean()
    assert float(agree) > 0.995
    assert abs(float(half.sum()) * 4 / float(full.sum()) - 1.0) < 0.1  # boundary pixels
    box = torso_mask(BODY, cam, 120, 160, stride=2)[0, 0].float()
    pooled_box = reduce_frames(torso_mask(BODY, cam, 240, 320).float(), 2)[0, 0]
    assert float(((pooled_box > 0.5) == (box > 0.5)).float().mean()) > 0.995


def test_first_observation_replaces_the_fill():
    frame = scene(0)
    feats = colour_features(frame)
    seen = away_from(POSE)
    model = fit_background(feats, seen, noise_std(frame), bins=8, std_floor=0.02,
                           inpaint_weight=0.5)
    hidden = seen < 0.5
    assert bool((model.known[hidden] == 0.5).all()) and bool((model.seen[hidden] == 0).all())
    later = colour_features(scene(1))
    everywhere = torch.ones_like(seen)
    updated = update_background(model, later, everywhere, torch.ones(1), rate=0.05,
                                std_floor=0.02)
    hid = hidden.expand_as(later)
    torch.testing.assert_close(updated.mean[hid], later[hid])  # replaced, not blended
    assert bool((updated.seen == 1).all())
    # pixels seen before move at the rate only
    vis = (~hidden).expand_as(later)
    torch.testing.assert_close(updated.mean[vis], (model.mean + 0.05 * (later - model.mean))[vis])
