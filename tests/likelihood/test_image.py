import math

import cv2
import numpy as np
import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.body.projection import project_limbs, torso_lines
from torchballet.errors import ConfigError, NotFittedError, ShapeError, ValueRangeError
from torchballet.likelihood.image import (
    ImageLikelihood,
    ImageLikelihoodConfig,
    LikelihoodTerms,
    Observation,
    scale_widths,
)

BODY = ArmBody()
H, W = 120, 160
CAM = Camera.fit_to_image(BODY, H, W)
POSE = torch.tensor([[0.3, 0.2, 0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])
LIMB_COLOURS = [(0.9, 0.3, 0.2), (0.9, 0.8, 0.3), (0.3, 0.8, 0.3), (0.8, 0.3, 0.8)]


def draw_figure(angles, seed=0, noise=0.02, thickness=1.0, colours=LIMB_COLOURS, wall=0.25,
                cam=CAM, size=(H, W)):
    """A frame with the torso box and the four limbs as filled polygons (OpenCV)."""
    rng = np.random.default_rng(seed)
    img = np.full((*size, 3), wall, np.float32)
    torso = torso_lines(BODY, cam)[:, 0].numpy()
    cv2.fillPoly(img, [np.round(torso).astype(np.int32)], (0.2, 0.5, 0.8))
    proj = project_limbs(angles[None, None].double(), BODY, cam)
    proj = scale_widths(proj, torch.full((1, 1, 4), thickness, dtype=torch.float64))
    for limb in range(4):
        b = proj.boundaries[0, 0, limb].numpy()
        poly = np.array([b[0, 0], b[0, 1], b[1, 1], b[1, 0]])
        cv2.fillPoly(img, [np.round(poly).astype(np.int32)], colours[limb])
    img += rng.normal(0, noise, img.shape).astype(np.float32)
    return torch.from_numpy(np.clip(img, 0, 1)).permute(2, 0, 1).contiguous()


@pytest.fixture(scope="module")
def fitted():
    frame = draw_figure(POSE)
    lik = ImageLikelihood(BODY, CAM).fit_appearance(frame, POSE)
    return lik, frame


def test_smoke(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None].expand(2, -1, -1, -1))
    assert isinstance(obs, Observation) and obs.batch_size == 2
    angles = POSE.expand(2, 5, 2, 4)
    ll = lik.log_likelihood(angles, obs)
    assert ll.shape == (2, 5) and bool(torch.isfinite(ll).all())
    terms = lik.terms(angles, obs)
    assert isinstance(terms, LikelihoodTerms)
    assert terms.edge.shape == terms.texture.shape == (2, 5)
    assert terms.edge_limbs.shape == terms.texture_limbs.shape == (2, 5, 4)
    assert terms.length_ratio.shape == (2, 5, 4)
    assert lik.reference_ is not None and lik.reference_.shape == (1, 4, 6, 27)
    h, w = H // 2, W // 2  # the models work at half resolution by default
    assert lik.background_ is not None and lik.background_.mean.shape == (1, 3, h, w)
    assert lik.appearance_ is not None and lik.appearance_.histogram.shape == (1, 4, 512)
    assert obs.log_ratio is not None and obs.log_ratio.shape == (2, 4, h, w)
    assert obs.foreground is None  # made only for the contrast weights
    assert lik.foreground_probability(frame[None]).shape == (1, 1, h, w)
    contrast = lik.with_config(ImageLikelihoodConfig(edge_contrast=True)).prepare(frame[None])
    assert contrast.foreground is not None and contrast.foreground.shape == (1, 1, h, w)
    full = lik.with_config(ImageLikelihoodConfig(model_stride=1))
    full.initialize(frame[None], POSE[None])
    assert full.prepare(frame[None]).log_ratio.shape == (1, 4, H, W)


def test_exception(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    with pytest.raises(NotFittedError):
        ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(texture_model="kl")).log_likelihood(
            POSE[None, None], obs
        )
    with pytest.raises(NotFittedError):
        ImageLikelihood(BODY, CAM).prepare(frame[None])
    with pytest.raises(NotFittedError):
        ImageLikelihood(BODY, CAM).update(frame[None], POSE[None], torch.ones(1, 2))
    with pytest.raises(ShapeError):
        lik.update(frame[None], POSE[None], torch.ones(1, 3))
    with pytest.raises(ShapeError):
        lik.prepare(torch.zeros(1, 3, H + 4, W))  # not the size it was initialised on
    kl_obs = lik.with_config(ImageLikelihoodConfig(texture_model="kl")).prepare(frame[None])
    with pytest.raises(ShapeError, match="ratio"):
        lik.log_likelihood(POSE[None, None], kl_obs)
    with pytest.raises(ShapeError):
        lik.log_likelihood(POSE[None], obs)  # (1, 2, 4): no particle axis
    with pytest.raises(ShapeError, match="B=2"):
        lik.log_likelihood(POSE.expand(2, 3, 2, 4), obs)
    bad = POSE.expand(1, 3, 2, 4).clone()
    bad[0, 1, 0, 2] = math.nan
    with pytest.raises(ValueRangeError):
        lik.log_likelihood(bad, obs)
    with pytest.raises(ShapeError):
        lik.prepare(torch.zeros(1, 3, 0, 10))
    with pytest.raises(ShapeError):
        lik.prepare(torch.zeros(0, 3, 10, 10))
    with pytest.raises(ShapeError):
        lik.prepare(frame)  # (3, H, W): missing batch axis
    with pytest.raises(ShapeError):
        lik.log_likelihood(POSE[None, None], "not an observation")  # type: ignore[arg-type]
    with pytest.raises(ShapeError):
        ImageLikelihood(BODY, CAM).fit_appearance(frame[None], POSE)
    with pytest.raises(ConfigError):
        ImageLikelihoodConfig(spring_sigma=0.0)
    with pytest.raises(ConfigError):
        ImageLikelihoodConfig(canny_low=0.3, canny_high=0.2)
    with pytest.raises(ConfigError, match="opencv, kornia"):
        ImageLikelihoodConfig(edge_detector="sobel")
    with pytest.raises(ConfigError, match="ratio, kl"):
        ImageLikelihoodConfig(texture_model="chi2")
    for bad in ({"bg_rate": 1.5}, {"fg_uniform": 0.0}, {"colour_bins": 1}, {"bg_window": 4},
                {"bg_inpaint_weight": 1.0}, {"width_scales": ()}, {"ratio_clip": 0.0},
                {"model_stride": 0}):
        with pytest.raises(ConfigError):
            ImageLikelihoodConfig(**bad)


def test_true_pose_scores_best(fitted, seed):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    g = torch.Generator().manual_seed(seed)
    wrong = POSE + 0.35 * torch.randn(64, 2, 4, generator=g)
    angles = torch.cat([POSE[None], wrong])[None]
    for ll in (
        lik.log_likelihood(angles, obs),
        lik.terms(angles, obs).edge,
        lik.terms(angles, obs).texture,
    ):
        assert int(ll.argmax()) == 0
        assert float(ll[0, 0] - ll[0, 1:].median()) > 1.0


def test_edges_alone_and_texture_alone(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    angles = POSE + 0.1 * torch.randn(1, 8, 2, 4, generator=torch.Generator().manual_seed(0))
    t = lik.terms(angles, obs)
    combined = lik.log_likelihood(angles, obs, distortion=False)
    torch.testing.assert_close(t.edge + t.texture, combined)
    edge_only = lik.with_config(ImageLikelihoodConfig(ratio_weight=0.0, texture_weight=0.0))
    torch.testing.assert_close(edge_only.log_likelihood(angles, obs, distortion=False), t.edge)


def test_distortion_switch(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    angles = POSE + 0.2 * torch.randn(1, 16, 2, 4, generator=torch.Generator().manual_seed(1))
    with_d = lik.log_likelihood(angles, obs, distortion=True)
    without = lik.log_likelihood(angles, obs, distortion=False)
    assert not torch.allclose(with_d, without)
    # blending with the mean can only shrink the spread of the particles' scores
    assert float(with_d.max() - with_d.min()) <= float(without.max() - without.min()) + 1e-4


@pytest.fixture(scope="module")
def two_videos(fitted):
    lik, frame = fitted
    frame2 = draw_figure(POSE + 0.2, seed=5)
    both = lik.prepare(torch.stack([frame, frame2]))
    singles = [lik.prepare(frame[None]), lik.prepare(frame2[None])]
    return both, singles


def test_batching_equivalence(fitted, two_videos, seed):
    lik, _ = fitted
    obs, singles = two_videos
    g = torch.Generator().manual_seed(seed)
    angles = POSE + 0.2 * torch.randn(2, 4, 2, 4, generator=g)
    for distortion in (False, True):
        batched = lik.log_likelihood(angles, obs, distortion=distortion)
        for b, single in enumerate(singles):
            alone = lik.log_likelihood(angles[b : b + 1], single, distortion=distortion)[0]
            torch.testing.assert_close(batched[b], alone, atol=1e-4, rtol=1e-5)
            if not distortion:  # per particle, one at a time
                for p in range(4):
                    one = lik.log_likelihood(angles[b : b + 1, p : p + 1], single, distortion=False)
                    torch.testing.assert_close(batched[b, p], one[0, 0], atol=1e-4, rtol=1e-5)


def test_both_textures_add_up(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    angles = POSE + 0.1 * torch.randn(1, 6, 2, 4, generator=torch.Generator().manual_seed(2))
    parts = [lik.with_config(ImageLikelihoodConfig(texture_model=m)).terms(angles, obs).texture
             for m in ("ratio", "kl", "both")]
    torch.testing.assert_close(parts[0] + parts[1], parts[2])


@pytest.mark.parametrize("texture_model", ["ratio", "kl"])
def test_gradcheck(fitted, texture_model):
    lik, frame = fitted
    lik = lik.with_config(ImageLikelihoodConfig(texture_model=texture_model))
    obs = lik.prepare(frame[None])
    g = torch.Generator().manual_seed(3)
    angles = POSE.double() + 0.05 * torch.randn(1, 2, 2, 4, generator=g, dtype=torch.float64)
    angles.requires_grad_()
    assert torch.autograd.gradcheck(
        lambda a: lik.log_likelihood_arms(a, obs), (angles,), atol=1e-5
    )


def test_one_model_per_video(seed):
    """Each video of a batch learns its own background and colours, as if alone."""
    other = [(0.2, 0.3, 0.9), (0.3, 0.3, 0.95), (0.9, 0.2, 0.9), (0.8, 0.3, 0.8)]
    frames = torch.stack([draw_figure(POSE, seed), draw_figure(POSE, seed, colours=other,
                                                                wall=0.6)])
    poses = POSE.expand(2, 2, 4)
    config = ImageLikelihoodConfig(update_every=1)
    both = ImageLikelihood(BODY, CAM, config)
    both.initialize(frames, poses)
    assert both.background_ is not None and both.background_.batch_size == 2
    assert both.appearance_ is not None and both.appearance_.batch_size == 2
    assert not torch.allclose(both.appearance_.histogram[0], both.appearance_.histogram[1])
    g = torch.Generator().manual_seed(seed)
    later = torch.stack([draw_figure(POSE + 0.1, seed + 1),
                         draw_figure(POSE + 0.1, seed + 1, colours=other, wall=0.6)])
    est = poses + 0.1 + 0.02 * torch.randn(2, 2, 4, generator=g)
    conf = torch.tensor([[0.9, 0.8], [0.7, 0.95]])
    both.update(later, est, conf)
    angles = POSE + 0.2 * torch.randn(2, 6, 2, 4, generator=g)
    batched = both.log_likelihood_arms(angles, both.prepare(later))
    for b in range(2):
        alone = ImageLikelihood(BODY, CAM, config)
        alone.initialize(frames[b : b + 1], poses[b : b + 1])
        alone.update(later[b : b + 1], est[b : b + 1], conf[b : b + 1])
        single = alone.log_likelihood_arms(angles[b : b + 1], alone.prepare(later[b : b + 1]))
        torch.testing.assert_close(batched[b], single[0], atol=1e-4, rtol=1e-5)


@pytest.mark.parametrize(
    ("n_particles", "chunk_size", "prune_sigmas"),
    [(37, 4096, 8.0), (400, 4096, 8.0), (40, 16, 8.0), (37, 4096, None)],
)
def test_batch_equals_alone_bitwise(seed, n_particles, chunk_size, prune_sigmas):
    """A video's numbers in a batch are bitwise those it gets alone, frame after frame.

    The videos differ (poses, colours, walls), so their segment counts differ; 400
    particles score them in passes of two and one video (``PASS_PARTICLES`` = 1024), a
    chunk size of 16 splits each video's particles into chunks; without pruning every
    segment of a video counts.
    """
    other = [(0.2, 0.3, 0.9), (0.3, 0.3, 0.95), (0.9, 0.2, 0.9), (0.8, 0.3, 0.8)]
    looks = [{}, {"colours": other, "wall": 0.6}, {"wall": 0.45, "noise": 0.04}]
    poses = torch.stack([POSE, POSE + 0.15, POSE - 0.1])
    g = torch.Generator().manual_seed(seed)
    frames = [torch.stack([draw_figure(poses[b] + 0.08 * t, seed + t, **looks[b])
                           for b in range(3)]) for t in range(3)]
    angles = [poses[:, None] + 0.2 * torch.randn(3, n_particles, 2, 4, generator=g)
              for _ in range(3)]
    weights = [torch.softmax(torch.randn(3, n_particles, 2, generator=g), dim=1)
               for _ in range(3)]
    config = ImageLikelihoodConfig(chunk_size=chunk_size, prune_sigmas=prune_sigmas)

    def run(videos: slice) -> list[torch.Tensor]:
        lik = ImageLikelihood(BODY, CAM, config)
        lik.initialize(frames[0][videos], poses[videos])
        out = []
        for t in (1, 2):
            obs = lik.prepare(frames[t][videos])
            ll = lik.log_likelihood_arms(angles[t][videos], obs)
            conf = lik.confidence(angles[t][videos], weights[t][videos])
            lik.update(frames[t][videos], poses[videos] + 0.08 * t, conf)
            assert lik.background_ is not None and lik.appearance_ is not None
            out += [ll, conf, lik.appearance_.histogram, *lik.background_]
        return out

    batched = run(slice(0, 3))
    for b in range(3):
        alone = run(slice(b, b + 1))
        for x, y in zip(batched, alone):
            assert torch.equal(x[b], y[0])


@pytest.mark.parametrize("thickness", [0.7, 1.0, 1.4])
def test_fitted_widths_follow_the_video(thickness):
    cam = Camera.fit_to_image(BODY, 240, 320)
    frame = draw_figure(POSE, thickness=thickness, cam=cam, size=(240, 320))
    lik = ImageLikelihood(BODY, cam).fit_appearance(frame, POSE)
    assert lik.radius_scale_ is not None and lik.radius_scale_.shape == (1, 4)
    assert float((lik.radius_scale_ - thickness).abs().max()) <= 0.15, lik.radius_scale_
    fixed = ImageLikelihood(BODY, cam, ImageLikelihoodConfig(fit_widths=False))
    assert fixed.fit_appearance(frame, POSE).radius_scale_ is None


def test_update_follows_a_lighting_change():
    """After dimmer frames are learned, the background explains a dim frame better."""
    config = ImageLikelihoodConfig(gain_compensation=False)
    lik = ImageLikelihood(BODY, CAM, config).fit_appearance(draw_figure(POSE), POSE)
    dim = (draw_figure(POSE, seed=3) * 0.6).clamp(0, 1)
    before = lik.background_log_density(dim[None])
    for k in range(30):
        lik.update((draw_figure(POSE, seed=10 + k) * 0.6)[None], POSE[None], torch.ones(1, 2))
    after = lik.background_log_density(dim[None])
    assert float(after.median()) > float(before.median()) + 5.0


def test_gain_compensation_absorbs_a_global_dimming():
    lik = ImageLikelihood(BODY, CAM).fit_appearance(draw_figure(POSE), POSE)
    same = lik.background_log_density(draw_figure(POSE, seed=3)[None])
    dim = lik.background_log_density((draw_figure(POSE, seed=3) * 0.7).clamp(0, 1)[None])
    off = lik.with_config(ImageLikelihoodConfig(gain_compensation=False))
    dim_off = off.background_log_density((draw_figure(POSE, seed=3) * 0.7).clamp(0, 1)[None])
    assert float(dim.median()) > float(dim_off.median()) + 5.0
    assert abs(float(dim.median()) - float(same.median())) < 1.5


def test_chunks_agree_with_one_pass(fitted, seed):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    g = torch.Generator().manual_seed(seed)
    angles = POSE + 0.1 * torch.randn(1, 10, 2, 4, generator=g)
    chunked = lik.with_config(ImageLikelihoodConfig(chunk_size=3))
    for distortion in (False, True):
        torch.testing.assert_close(
            chunked.log_likelihood(angles, obs, distortion=distortion),
            lik.log_likelihood(angles, obs, distortion=distortion),
            atol=1e-4,
            rtol=1e-5,
        )
    with pytest.raises(ConfigError):
        ImageLikelihoodConfig(chunk_size=0)


def test_edge_detectors_give_similar_likelihoods(fitted, seed):
    lik, frame = fitted
    other = lik.with_config(ImageLikelihoodConfig(edge_detector="kornia"))
    obs, obs_k = lik.prepare(frame[None]), other.prepare(frame[None])
    assert obs.edges.shape == obs_k.edges.shape
    g = torch.Generator().manual_seed(seed)
    angles = POSE + 0.3 * torch.randn(1, 64, 2, 4, generator=g)
    a = lik.log_likelihood(angles, obs)[0]
    b = other.log_likelihood(angles, obs_k)[0]
    # the two Canny implementations rank the particles alike
    rank_a, rank_b = a.argsort().argsort().float(), b.argsort().argsort().float()
    assert float(torch.corrcoef(torch.stack([rank_a, rank_b]))[0, 1]) > 0.9


def test_feature_cache_never_serves_another_frame(fitted):
    lik, frame = fitted
    a = frame[None].clone()
    first = lik.prepare(a).log_ratio
    a.mul_(0.5)  # modified in place: the cache must not answer
    assert not torch.allclose(lik.prepare(a).log_ratio, first)
    b = draw_figure(POSE + 0.3, seed=9)[None]
    other = lik.with_config(lik.config)
    torch.testing.assert_close(lik.prepare(b).log_ratio, other.prepare(b).log_ratio)


def test_update_every_second_frame(fitted):
    lik, frame = fitted
    every2 = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(update_every=2))
    every2.initialize(frame[None], POSE[None])
    before = every2.background_
    later = draw_figure(POSE + 0.4, seed=4)[None]
    every2.update(later, (POSE + 0.4)[None], torch.ones(1, 2))
    assert every2.background_ is before  # the first call only counts
    every2.update(later, (POSE + 0.4)[None], torch.ones(1, 2))
    assert every2.background_ is not before
    with pytest.raises(ShapeError):  # a skipped call still checks its input
        every2.update(later, POSE, torch.ones(1, 2))
    with pytest.raises(ConfigError):
        ImageLikelihoodConfig(update_every=0)
