import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.body.projection import project_limbs
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.background import (
    background_log_density,
    fit_background,
    limb_masks,
    noise_std,
)
from torchballet.likelihood.foreground import (
    AppearanceModel,
    fit_foreground,
    foreground_probability,
    gaussian_blur,
    log_ratio_maps,
    ratio_texture_log_likelihood,
    update_foreground,
)
from torchballet.likelihood.texture import colour_features

BODY = ArmBody()
H, W = 120, 160
CAM = Camera.fit_to_image(BODY, H, W)
POSE = torch.tensor([[0.3, 0.2, 0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])
ARM_RGB = torch.tensor([0.8, 0.7, 0.1])


def frame_with_arms(pose: torch.Tensor, seed: int) -> torch.Tensor:
    """A blue-grey room with yellow arms drawn at ``pose``, ``(1, 3, H, W)``."""
    g = torch.Generator().manual_seed(seed)
    img = torch.empty(3, H, W)
    img[0], img[1], img[2] = 0.3, 0.4, torch.linspace(0.5, 0.7, W)
    inside = limb_masks(pose[None], BODY, CAM, H, W)[0, :4].any(0)
    img[:, inside] = ARM_RGB[:, None]
    return (img + 0.02 * torch.randn(3, H, W, generator=g)).clamp(0, 1)[None]


def models(seed: int = 0):
    frame = frame_with_arms(POSE, seed)
    feats = colour_features(frame)
    seen = (~limb_masks(POSE[None], BODY, CAM, H, W, grow=2.0).any(1, keepdim=True)).float()
    inside = limb_masks(POSE[None], BODY, CAM, H, W, grow=-1.0)
    bg = fit_background(feats, seen, noise_std(frame), bins=8, std_floor=0.02,
                        inpaint_weight=0.5)
    fg = fit_foreground(feats, inside, bins=8)
    return bg, fg, inside


def test_smoke():
    bg, fg, dist = models()
    assert fg.histogram.shape == (1, 4, 512) and fg.batch_size == 1
    torch.testing.assert_close(fg.histogram.sum(-1), torch.ones(1, 4))
    feats = colour_features(frame_with_arms(POSE, 1))
    log_bg = background_log_density(bg, feats, global_weight=0.1, uniform=0.05)
    ratio = log_ratio_maps(fg, feats, log_bg, uniform=0.2)
    assert ratio.shape == (1, 4, H, W)
    prob = foreground_probability(fg, feats, log_bg, uniform=0.2)
    assert prob.shape == (1, 1, H, W) and 0 <= float(prob.min()) <= float(prob.max()) <= 1
    samples = project_limbs(POSE.expand(1, 5, 2, 4), BODY, CAM).samples
    assert ratio_texture_log_likelihood(ratio, samples).shape == (1, 5, 4)
    assert gaussian_blur(ratio, 1.5).shape == ratio.shape


def test_exception():
    bg, fg, dist = models()
    feats = colour_features(frame_with_arms(POSE, 1))
    with pytest.raises(ShapeError):
        fit_foreground(feats, dist[:, :3], bins=8)
    with pytest.raises(ShapeError):
        update_foreground(fg, feats, dist, torch.ones(1, 3), rate=0.1, min_confidence=0.5)
    with pytest.raises(ConfigError):
        log_ratio_maps(fg, feats, torch.zeros(1, 1, H, W), uniform=0.0)
    with pytest.raises(ConfigError):
        foreground_probability(fg, feats, torch.zeros(1, 1, H, W), uniform=0.2, prior=1.0)
    with pytest.raises(ShapeError):
        ratio_texture_log_likelihood(torch.zeros(1, 3, H, W), torch.zeros(1, 2, 4, 6, 4, 2))
    with pytest.raises(ConfigError):
        ratio_texture_log_likelihood(torch.zeros(1, 4, H, W), torch.zeros(1, 2, 4, 6, 4, 2),
                                     clip=0.0)
    with pytest.raises(ShapeError):  # 500 bins are no cube of 3 channels
        log_ratio_maps(AppearanceModel(torch.ones(1, 4, 500)), feats, torch.zeros(1, 1, H, W),
                       uniform=0.2)


def test_the_arms_stand_out_wherever_they_move(seed):
    bg, fg, _ = models(seed)
    moved = POSE + torch.tensor([[0.5, 0.0, -0.6, 0.4], [0.6, 0.0, -0.5, 0.3]])
    feats = colour_features(frame_with_arms(moved, seed + 10))
    log_bg = background_log_density(bg, feats, global_weight=0.1, uniform=0.05)
    prob = foreground_probability(fg, feats, log_bg, uniform=0.2)[0, 0]
    inside = limb_masks(moved[None], BODY, CAM, H, W, grow=-1.0)[0, :4].any(0)
    outside = ~limb_masks(moved[None], BODY, CAM, H, W, grow=3.0)[0].any(0)
    assert float(prob[inside].mean()) > 0.9
    assert float(prob[outside].mean()) < 0.1
    # the texture term prefers the pose the arms are at
    ratio = log_ratio_maps(fg, feats, log_bg, uniform=0.2)
    samples = project_limbs(torch.stack([moved, POSE])[None], BODY, CAM).samples
    score = ratio_texture_log_likelihood(ratio, samples).sum(-1)[0]
    assert float(score[0] - score[1]) > 5.0


def test_ratio_texture_reads_block_means_and_clips():
    ratio = torch.full((1, 4, H, W), 10.0)
    samples = project_limbs(POSE.expand(1, 2, 2, 4), BODY, CAM).samples
    score = ratio_texture_log_likelihood(ratio, samples, clip=3.0, weight=2.0)
    n_blocks = samples.shape[3]
    expected = 2.0 * n_blocks * 3.0 * torch.tanh(torch.tensor(10.0 / 3.0))
    torch.testing.assert_close(score, torch.full((1, 2, 4), float(expected)))


def test_gradcheck():
    g = torch.Generator().manual_seed(0)
    ratio = gaussian_blur(torch.randn(1, 4, H, W, generator=g, dtype=torch.float64), 1.0)
    samples = project_limbs(POSE.double().expand(1, 2, 2, 4), BODY, CAM).samples
    samples = (samples + 0.37).detach().requires_grad_()  # off the pixel grid's kinks
    assert torch.autograd.gradcheck(
        lambda s: ratio_texture_log_likelihood(ratio, s, clip=2.0), (samples,), atol=1e-5
    )


def test_update_needs_confidence(seed):
    bg, fg, dist = models(seed)
    red = colour_features(torch.tensor([0.9, 0.1, 0.1]).reshape(1, 3, 1, 1).expand(1, 3, H, W))
    conf = torch.tensor([[0.9, 0.2]])  # right arm trusted, left not
    new = update_foreground(fg, red, dist, conf, rate=0.5, min_confidence=0.5)
    change = (new.histogram - fg.histogram).abs().sum(-1)[0]  # (4,)
    assert float(change[:2].min()) > 0.1  # right upper arm and forearm learned
    assert float(change[2:].max()) == 0.0  # left arm untouched
