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
)

BODY = ArmBody()
H, W = 120, 160
CAM = Camera.fit_to_image(BODY, H, W)
POSE = torch.tensor([[0.3, 0.2, 0.4, 0.8], [0.1, -0.3, 0.2, 0.5]])
LIMB_COLOURS = [(0.9, 0.3, 0.2), (0.9, 0.8, 0.3), (0.3, 0.8, 0.3), (0.8, 0.3, 0.8)]


def draw_figure(angles, seed=0, noise=0.02):
    """A frame with the torso box and the four limbs as filled polygons (OpenCV)."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 0.25, np.float32)
    torso = torso_lines(BODY, CAM)[:, 0].numpy()
    cv2.fillPoly(img, [np.round(torso).astype(np.int32)], (0.2, 0.5, 0.8))
    proj = project_limbs(angles[None].double(), BODY, CAM)
    for limb in range(4):
        b = proj.boundaries[0, limb].numpy()
        poly = np.array([b[0, 0], b[0, 1], b[1, 1], b[1, 0]])
        cv2.fillPoly(img, [np.round(poly).astype(np.int32)], LIMB_COLOURS[limb])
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
    assert lik.reference_ is not None and lik.reference_.shape == (4, 6, 27)


def test_exception(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    with pytest.raises(NotFittedError):
        ImageLikelihood(BODY, CAM).log_likelihood(POSE[None, None], obs)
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
    edge_only = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(texture_weight=0.0))
    edge_only.reference_ = lik.reference_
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


def test_gradcheck(fitted):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    g = torch.Generator().manual_seed(3)
    angles = POSE.double() + 0.05 * torch.randn(1, 2, 2, 4, generator=g, dtype=torch.float64)
    angles.requires_grad_()
    assert torch.autograd.gradcheck(lambda a: lik.log_likelihood(a, obs), (angles,), atol=1e-5)


def test_chunks_agree_with_one_pass(fitted, seed):
    lik, frame = fitted
    obs = lik.prepare(frame[None])
    g = torch.Generator().manual_seed(seed)
    angles = POSE + 0.1 * torch.randn(1, 10, 2, 4, generator=g)
    chunked = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(chunk_size=3))
    chunked.reference_ = lik.reference_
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
    other = ImageLikelihood(BODY, CAM, ImageLikelihoodConfig(edge_detector="kornia"))
    other.reference_ = lik.reference_
    obs, obs_k = lik.prepare(frame[None]), other.prepare(frame[None])
    assert obs.edges.shape == obs_k.edges.shape
    g = torch.Generator().manual_seed(seed)
    angles = POSE + 0.3 * torch.randn(1, 64, 2, 4, generator=g)
    a = lik.log_likelihood(angles, obs)[0]
    b = other.log_likelihood(angles, obs_k)[0]
    # the two Canny implementations rank the particles alike
    rank_a, rank_b = a.argsort().argsort().float(), b.argsort().argsort().float()
    assert float(torch.corrcoef(torch.stack([rank_a, rank_b]))[0, 1]) > 0.9
