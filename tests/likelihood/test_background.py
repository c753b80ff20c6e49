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
    limb_distance,
    local_variance,
    noise_std,
    select_videos,
    torso_distance,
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


def fitted(seed: int = 0) -> tuple[BackgroundModel, torch.Tensor]:
    frame = scene(seed)
    feats = colour_features(frame)
    dist = limb_distance(POSE[None], BODY, CAM, H, W)
    model = fit_background(feats, dist, noise_std(frame), margin=2.0, bins=8, std_floor=0.02)
    return model, dist


def test_smoke():
    model, dist = fitted()
    assert dist.shape == (1, 6, H, W)
    assert model.mean.shape == model.var.shape == (1, 3, H, W)
    assert model.known.shape == (1, 1, H, W) and model.histogram.shape == (1, 512)
    assert model.noise.shape == (1,)
    feats = colour_features(scene(1))
    logp = background_log_density(model, feats, global_weight=0.1, uniform=0.05)
    assert logp.shape == (1, 1, H, W) and bool(torch.isfinite(logp).all())
    updated = update_background(model, feats, dist, torch.ones(1), rate=0.1, margin=2.0,
                                std_floor=0.02)
    assert updated.mean.shape == model.mean.shape
    assert torso_distance(BODY, CAM, H, W).shape == (1, 1, H, W)
    assert select_videos(model, 3).mean.shape == (3, 3, H, W)


def test_exception():
    model, dist = fitted()
    feats = colour_features(scene(1))
    with pytest.raises(ShapeError):
        limb_distance(POSE, BODY, CAM, H, W)  # no batch axis
    with pytest.raises(ShapeError):
        limb_distance(POSE[None], BODY, CAM, H, W, radius_scale=torch.ones(1, 3))
    with pytest.raises(ConfigError):
        fit_background(feats, dist, torch.ones(1), margin=2.0, bins=8, std_floor=0.0)
    with pytest.raises(ConfigError):
        fit_background(feats, dist, torch.ones(1), margin=2.0, bins=8, std_floor=0.02,
                       inpaint_weight=1.0)
    with pytest.raises(ShapeError):
        update_background(model, feats, dist, torch.ones(2), rate=0.1, margin=2.0,
                          std_floor=0.02)
    with pytest.raises(ShapeError, match="B=2"):
        select_videos(BackgroundModel(*(t.expand(2, *t.shape[1:]) for t in model)), 3)


def test_limb_distance_marks_the_projected_arms():
    dist = limb_distance(POSE[None], BODY, CAM, H, W)
    kp = keypoints_2d(POSE, BODY, CAM)  # (A, 3, 2): shoulder, elbow, wrist
    mid = 0.5 * (kp[0, 0] + kp[0, 1])  # middle of the right upper arm
    u, v = int(mid[0].round()), int(mid[1].round())
    assert float(dist[0, 0, v, u]) < 0  # inside the right upper arm
    assert float(dist[0, 2, v, u]) > 0  # outside the left one
    # the corner of the image is far from every part
    assert float(dist[0, :, 0, 0].amin()) > 5
    # wider radii widen the silhouette
    wide = limb_distance(POSE[None], BODY, CAM, H, W, radius_scale=torch.full((1, 4), 2.0))
    assert int((wide[0, :4] < 0).sum()) > int((dist[0, :4] < 0).sum())


def test_torso_distance_is_negative_inside_the_box():
    d = torso_distance(BODY, CAM, H, W)[0, 0]
    centre = keypoints_2d(torch.zeros(2, 4), BODY, CAM)[:, 0].mean(0)  # between shoulders
    u = int(centre[0].round())
    v = int(centre[1].round()) + 5  # just below the neck base
    assert float(d[v, u]) < 0 and float(d[0, 0]) > 0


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
    model, dist = fitted(seed)
    brighter = colour_features((scene(seed + 1) * 1.3).clamp(0, 1))
    updated = update_background(model, brighter, dist, torch.ones(1), rate=0.2, margin=2.0,
                                std_floor=0.02)
    near = dist.amin(1, keepdim=True) <= 2.0
    far = ~near & (model.known > 0.5)
    step = (updated.mean - model.mean).abs().sum(1, keepdim=True)
    assert float(step[near].max()) == 0.0
    expected = 0.2 * (brighter - model.mean).abs().sum(1, keepdim=True)
    torch.testing.assert_close(step[far], expected[far], atol=1e-5, rtol=1e-4)
    # zero confidence: nothing moves
    frozen = update_background(model, brighter, dist, torch.zeros(1), rate=0.2, margin=2.0,
                               std_floor=0.02)
    torch.testing.assert_close(frozen.mean, model.mean)
    # pixels first hidden by the arms are learned when the arms are elsewhere
    away = limb_distance(POSE[None] + 1.0, BODY, CAM, H, W)
    seen = update_background(model, brighter, away, torch.ones(1), rate=0.2, margin=2.0,
                             std_floor=0.02)
    newly = (model.known < 0.5) & (away.amin(1, keepdim=True) > 2.0)
    assert bool(newly.any()) and bool((seen.known[newly] == 1.0).all())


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
