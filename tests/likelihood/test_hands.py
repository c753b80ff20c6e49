"""The hands' colour term: geometry, learning, scoring, and its place in ImageLikelihood."""

import cv2
import pytest
import torch

from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError, ShapeError
from torchballet.likelihood.hands import (
    fit_hands,
    hand_centres,
    hand_log_likelihood,
    hand_samples,
)
from torchballet.likelihood.image import ImageLikelihood, ImageLikelihoodConfig
from torchballet.likelihood.masks import limb_masks

from .test_image import POSE, draw_figure

BODY = ArmBody()
# hands are about 14 px long at this size (7 at 120 x 160: too few pixels to learn from)
SIZE = (240, 320)
CAM = Camera.fit_to_image(BODY, *SIZE)
SKIN = (0.95, 0.75, 0.55)


def draw_with_hands(angles, colour=SKIN, **kw):
    """``draw_figure`` plus a disc of ``colour`` at each hand."""
    img = draw_figure(angles, cam=CAM, size=SIZE, **kw).permute(1, 2, 0).numpy().copy()
    centres = hand_centres(angles, BODY, CAM)
    r = 0.4 * BODY.hand_length * CAM.scale
    for c in centres.numpy():
        cv2.circle(img, (int(round(c[0])), int(round(c[1]))), int(round(r)), colour, -1)
    return torch.from_numpy(img).permute(2, 0, 1).contiguous()


def test_centre_continues_the_forearm():
    angles = POSE.clone()
    kp = keypoints_2d(angles, BODY, CAM)
    c = hand_centres(angles, BODY, CAM, reach=0.5)
    fore = kp[:, 2] - kp[:, 1]
    want = kp[:, 2] + fore * (0.5 * BODY.hand_length / BODY.forearm_length)
    torch.testing.assert_close(c, want)
    # the offset is parallel to the forearm's image and grows with the reach
    cross = fore[:, 0] * (c - kp[:, 2])[:, 1] - fore[:, 1] * (c - kp[:, 2])[:, 0]
    assert float(cross.abs().max()) < 1e-3
    far = hand_centres(angles, BODY, CAM, reach=1.0)
    assert bool(((far - kp[:, 2]).norm(dim=-1) > (c - kp[:, 2]).norm(dim=-1)).all())
    pts = hand_samples(angles.expand(3, 5, 2, 4), BODY, CAM)
    assert pts.shape == (3, 5, 2, 7, 2)


def _fit(frame, pose, **kw):
    small = frame[None]
    inside = limb_masks(pose[None], BODY, CAM, *frame.shape[-2:], grow=-1.0)
    centres = hand_centres(pose[None], BODY, CAM)
    return fit_hands(small, inside, centres, 0.3 * BODY.hand_length * CAM.scale, bins=8, **kw)


def test_hands_unlike_the_sleeves_are_usable():
    model = _fit(draw_with_hands(POSE), POSE)
    assert model.histogram.shape == (1, 1, 512)
    assert bool(model.usable.all()) and float(model.overlap) < 0.5


SLEEVES = [(0.9, 0.3, 0.2), (0.3, 0.3, 0.9), (0.3, 0.8, 0.3), (0.3, 0.3, 0.9)]


def _hands_of(frame):
    lik = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.0))
    lik.initialize(frame[None], POSE[None])
    return lik.hands_


def test_hands_like_the_sleeves_or_not_drawn_are_not_usable():
    # gloves the colour of both forearms: nothing to tell them apart
    same = _hands_of(draw_with_hands(POSE, colour=SLEEVES[1], colours=SLEEVES, noise=0.0))
    assert not bool(same.usable.any()) and float(same.overlap) > 0.8
    # no hands drawn: the discs show the wall, which is the background
    none = _hands_of(draw_figure(POSE, cam=CAM, size=SIZE))
    assert not bool(none.usable.any()) and float(none.overlap) > 0.95
    seen = _hands_of(draw_with_hands(POSE))
    assert bool(seen.usable.all()) and float(seen.overlap) < 0.5
    with pytest.raises(ConfigError, match="max_overlap"):
        _fit(draw_with_hands(POSE), POSE, max_overlap=0.0)


def test_score_reads_the_map_at_the_hands():
    ratio = torch.zeros(1, 1, 40, 60)
    ratio[..., 10:20, 30:40] = 5.0
    inside = torch.tensor([35.0, 15.0]) + torch.randn(7, 2) * 0.5
    outside = torch.tensor([5.0, 30.0]) + torch.randn(7, 2) * 0.5
    pts = torch.stack([torch.stack([inside, outside]), torch.stack([outside, inside])])[None]
    ll = hand_log_likelihood(ratio, pts, weight=1.5, clip=2.0)  # (1, 2, 2)
    assert ll.shape == (1, 2, 2)
    assert float(ll[0, 0, 0]) > 2.5 and abs(float(ll[0, 0, 1])) < 1e-6
    assert float(ll.max()) <= 1.5 * 2.0  # the clip bounds it
    torch.testing.assert_close(ll[0, 0], ll[0, 1].flip(0))
    # full-resolution points on a map reduced twice read the same pixels
    ll2 = hand_log_likelihood(ratio, pts * 2 + 0.5, weight=1.5, clip=2.0, stride=2)
    torch.testing.assert_close(ll, ll2)
    x = pts.clone().requires_grad_(True)
    hand_log_likelihood(ratio, x + torch.tensor([4.0, 4.0]), weight=1.0, clip=2.0).sum().backward()
    assert x.grad is not None and bool(torch.isfinite(x.grad).all())
    with pytest.raises(ShapeError):
        hand_log_likelihood(ratio[:, :, None], pts, weight=1.0, clip=2.0)
    with pytest.raises(ConfigError, match="clip"):
        hand_log_likelihood(ratio, pts, weight=1.0, clip=0.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hand_term_prefers_the_hand_that_is_seen(seed):
    """A forearm turned about its shoulder moves the hand off its disc: the hand term
    scores the true pose higher, by more than the limbs alone."""
    frame = draw_with_hands(POSE, seed=seed)
    with_hands = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.0))
    with_hands.initialize(frame[None], POSE[None])
    assert bool(with_hands.hands_.usable.all())
    plain = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=0.0))
    plain.initialize(frame[None], POSE[None])
    wrong = POSE.clone()
    wrong[0, 3] += 0.5  # the right elbow bends: its hand leaves the disc
    angles = torch.stack([POSE, wrong])[None]
    gap_hands = with_hands.log_likelihood_arms(angles, with_hands.prepare(frame[None]))[0, :, 0]
    gap_plain = plain.log_likelihood_arms(angles, plain.prepare(frame[None]))[0, :, 0]
    assert float(gap_hands[0] - gap_hands[1]) > float(gap_plain[0] - gap_plain[1]) + 0.5


def test_unusable_hands_change_nothing():
    frame = draw_figure(POSE, cam=CAM, size=SIZE)
    with_hands = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.0))
    with_hands.initialize(frame[None], POSE[None])
    plain = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=0.0))
    plain.initialize(frame[None], POSE[None])
    angles = POSE + 0.2 * torch.randn(1, 9, 2, 4, generator=torch.Generator().manual_seed(0))
    a = with_hands.log_likelihood_arms(angles, with_hands.prepare(frame[None]))
    b = plain.log_likelihood_arms(angles, plain.prepare(frame[None]))
    torch.testing.assert_close(a, b)


def test_batch_equals_alone_with_hands():
    frames = torch.stack([draw_with_hands(POSE, seed=0), draw_with_hands(POSE, seed=3)])
    poses = torch.stack([POSE, POSE])
    cfg = ImageLikelihoodConfig(hand_weight=1.0)
    both = ImageLikelihood(BODY, CAM, cfg)
    both.initialize(frames, poses)
    angles = POSE + 0.1 * torch.randn(2, 16, 2, 4, generator=torch.Generator().manual_seed(1))
    ll = both.log_likelihood_arms(angles, both.prepare(frames))
    for b in range(2):
        one = ImageLikelihood(BODY, CAM, cfg)
        one.initialize(frames[b : b + 1], poses[b : b + 1])
        alone = one.log_likelihood_arms(angles[b : b + 1], one.prepare(frames[b : b + 1]))
        assert torch.equal(ll[b : b + 1], alone)


def test_config_checks():
    with pytest.raises(ConfigError, match="hand_weight"):
        ImageLikelihoodConfig(hand_weight=-1.0)
    with pytest.raises(ConfigError, match="hand_clip"):
        ImageLikelihoodConfig(hand_weight=1.0, hand_clip=0.0)
    assert ImageLikelihoodConfig(hand_weight=0.5, texture_model="kl").needs_background
    assert not ImageLikelihoodConfig(hand_weight=0.0, texture_model="kl").uses_hands


def _update_case(rate, confidence, glove=(0.2, 0.9, 0.3)):
    first = draw_with_hands(POSE, seed=0)
    lik = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.0, hand_rate=rate))
    lik.initialize(first[None], POSE[None])
    before = lik.hands_
    later = draw_with_hands(POSE, colour=glove, seed=1)  # the same pose, green gloves now
    lik.prepare(later[None])
    lik.update(later[None], POSE[None], torch.full((1, 2), confidence))
    return before, lik.hands_, later


def test_hands_follow_a_confident_frame_only():

    before, after, later = _update_case(0.5, 0.95)
    assert not torch.equal(before.histogram, after.histogram)
    assert torch.equal(before.usable, after.usable)
    torch.testing.assert_close(after.histogram.sum(-1), torch.ones(1, 1))
    # the new colour's share grows: the hand histogram moves towards this frame's
    lik = ImageLikelihood(BODY, CAM)
    small = lik._model_features(later[None])
    centres = hand_centres(POSE[None], BODY, CAM)
    inside = limb_masks(POSE[None], BODY, CAM, *small.shape[-2:], stride=2)
    mask = fit_hands(small, inside, centres, 0.3 * BODY.hand_length * CAM.scale, bins=8,
                     stride=2).histogram
    green = mask[0, 0].argmax()
    assert float(after.histogram[0, 0, green]) > float(before.histogram[0, 0, green]) + 0.01
    for rate, conf in ((0.0, 0.95), (0.5, 0.2)):  # off, or below fg_min_confidence
        b, a, _ = _update_case(rate, conf)
        assert torch.equal(b.histogram, a.histogram) and torch.equal(b.clothes, a.clothes)


def test_hands_out_of_the_frame_are_not_usable():
    frame = draw_with_hands(POSE)
    small = frame[None]
    inside = limb_masks(POSE[None], BODY, CAM, *frame.shape[-2:], grow=-1.0)
    far = torch.tensor([[[-50.0, -50.0], [-80.0, 400.0]]])  # both centres off the image
    model = fit_hands(small, inside, far, 0.3 * BODY.hand_length * CAM.scale, bins=8)
    assert not bool(model.usable.any())
    with pytest.raises(ShapeError):
        fit_hands(small, inside, far[:, :1], 4.0, bins=8)


def test_proposal_score_is_the_hand_term_or_the_whole_likelihood():
    frame = draw_with_hands(POSE)
    lik = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.5))
    lik.initialize(frame[None], POSE[None])
    obs = lik.prepare(frame[None])
    angles = POSE + 0.2 * torch.randn(1, 9, 2, 4, generator=torch.Generator().manual_seed(2))
    pts = hand_samples(angles, BODY, CAM)
    want = hand_log_likelihood(obs.hand_ratio, pts, weight=1.5, clip=2.0, stride=2)
    torch.testing.assert_close(lik.proposal_log_likelihood_arms(angles, obs), want)
    # no usable hands: the proposal score is the likelihood itself
    plain = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(hand_weight=1.5))
    bare = draw_figure(POSE, cam=CAM, size=SIZE)
    plain.initialize(bare[None], POSE[None])
    o2 = plain.prepare(bare[None])
    assert torch.equal(plain.proposal_log_likelihood_arms(angles, o2),
                       plain.log_likelihood_arms(angles, o2))
