from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import pytest
import torch

from tests.toy_models import L, up_down_model
from torchballet.body import ArmBody, Camera, keypoints_2d
from torchballet.errors import ConfigError, ShapeError, TorchballetError, ValueRangeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track.contracts import DynamicsModel, MeasurementModel
from torchballet.track.mixture import MixtureConfig, MixtureDynamics
from torchballet.track.tracker import Tracker, TrackResult, segments_from_probs


def up_down_truth(n_frames: int, offset: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Angles (T, 2, 4) alternating up / down (arm 1 lagging by ``offset``) and labels (T, 2)."""
    m = up_down_model()
    traj = torch.cat([m.primitives[0].mean, m.primitives[1].mean], 0)  # one cycle, 2L frames
    out, lab = [], []
    for arm_shift in (0, offset):
        idx = (torch.arange(n_frames) + arm_shift) % (2 * L)
        out.append(traj[idx])
        lab.append((idx >= L).long())
    return torch.stack(out, 1), torch.stack(lab, 1)


def noisy(truth: torch.Tensor, std: float, seed: int, missing: float = 0.0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    obs = truth + std * torch.randn(truth.shape, generator=g)
    if missing:
        drop = torch.rand(truth.shape[:-2], generator=g) < missing
        obs[drop] = float("nan")
    return obs


def rmse(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(((a - b) ** 2).mean().sqrt())


def test_smoke_shapes() -> None:
    truth, _ = up_down_truth(20)
    res = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=64,
                  mixture_config=MixtureConfig(free_mode=True))
    res = res.track(noisy(truth, 0.1, 0), truth[0])
    assert isinstance(res, TrackResult)
    assert res.angles.shape == (1, 20, 2, 4)
    assert res.primitive_probs is not None and res.primitive_probs.shape == (1, 20, 2, 2)
    # the primitives and the free mode share each arm's probability
    assert res.free_probs is not None and res.free_probs.shape == (1, 20, 2)
    total = res.primitive_probs.sum(-1) + res.free_probs
    assert torch.allclose(total, torch.ones(1, 20, 2), atol=1e-5)
    assert res.ess.shape == (1, 20) and res.degenerate.shape == (1, 20)
    assert res.log_evidence.shape == (1,) and torch.isfinite(res.log_evidence).all()
    assert res.keypoints is None  # the angle likelihood has no camera
    assert len(res.segments) == 1 and len(res.segments[0]) == 2
    assert res.n_frames == 20


def test_batch_of_sequences(seed: int) -> None:
    truth, _ = up_down_truth(30, offset=7)
    truth2, _ = up_down_truth(30, offset=3)
    obs = torch.stack([noisy(truth, 0.1, seed), noisy(truth2, 0.1, seed + 10)])
    init = torch.stack([truth[0], truth2[0]])
    res = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=128, seed=seed).track(
        obs, init
    )
    assert res.angles.shape == (2, 30, 2, 4)
    assert rmse(res.angles[0], truth) < 0.08
    assert rmse(res.angles[1], truth2) < 0.08


def test_same_seed_same_result() -> None:
    truth, _ = up_down_truth(25)
    obs = noisy(truth, 0.1, 0, missing=0.3)
    a = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=64, seed=5).track(obs, truth[0])
    tr = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=64, seed=5)
    b = tr.track(obs, truth[0])
    b2 = tr.track(obs, truth[0])  # the generator restarts at every call
    c = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=64, seed=6).track(obs, truth[0])
    assert torch.equal(a.angles, b.angles) and torch.equal(b.angles, b2.angles)
    assert torch.equal(a.primitive_probs, b.primitive_probs)  # type: ignore[arg-type]
    assert not torch.equal(a.angles, c.angles)


def test_mixture_beats_constant_velocity_and_segments(seed: int) -> None:
    truth, labels = up_down_truth(90, offset=5)
    obs = noisy(truth, 0.15, seed, missing=0.3)
    kw: dict[str, Any] = {"n_particles": 256, "seed": seed}
    mix = Tracker(up_down_model(), AngleLikelihood(0.15), **kw).track(obs, truth[0])
    cv = Tracker(up_down_model(), AngleLikelihood(0.15), dynamics="constant_velocity", **kw).track(
        obs, truth[0]
    )
    e_mix, e_cv = rmse(mix.angles[0], truth), rmse(cv.angles[0], truth)
    assert e_mix < 0.7 * e_cv, (e_mix, e_cv)
    assert cv.primitive_probs is None and cv.segments == [[[], []]]
    # Fig. 6: the most probable primitive per frame matches the truth most of the time
    best = mix.primitive_probs[0].argmax(-1)  # type: ignore[index]
    assert float((best == labels).float().mean()) > 0.85
    segs = mix.segments[0][0]
    assert segs[0][0] == 0 and segs[-1][1] == 90
    assert all(s[1] == n[0] for s, n in zip(segs, segs[1:]))
    assert all(s[2] != n[2] for s, n in zip(segs, segs[1:]))


class DeadFrames(MeasurementModel):
    """Angle likelihood that rejects every particle of video 0 at some frames."""

    observation_ndim = 2

    def __init__(self, dead: set[int]) -> None:
        self.inner = AngleLikelihood(0.1)
        self.dead = dead
        self.t = -1

    def prepare(self, observations: torch.Tensor) -> torch.Tensor:
        self.t += 1
        return self.inner.prepare(observations)

    def log_likelihood_arms(self, angles: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        ll = self.inner.log_likelihood_arms(angles, observation)
        if self.t in self.dead:
            ll[0] = -math.inf
            ll[1, ::2] = float("nan")
        return ll


def test_degenerate_frames_are_flagged_and_recovered() -> None:
    truth, _ = up_down_truth(30)
    obs = torch.stack([noisy(truth, 0.1, 1), noisy(truth, 0.1, 2)])
    res = Tracker(up_down_model(), DeadFrames({5, 6, 20}), n_particles=64).track(obs, truth[0])
    flagged = res.degenerate[0].nonzero().flatten().tolist()
    assert flagged == [5, 6, 20]
    assert not res.degenerate[1].any()  # NaN on half the particles is not degenerate
    assert torch.isfinite(res.angles).all() and torch.isfinite(res.log_evidence).all()
    assert rmse(res.angles[0, 22:], truth[22:]) < 0.1


class FakeImageLikelihood(MeasurementModel):
    """Image-shaped likelihood implementing only the contract (and keypoints)."""

    def __init__(self) -> None:
        self.body = ArmBody()
        self.camera = Camera.fit_to_image(self.body, 24, 32)
        self.fitted: tuple[torch.Tensor, torch.Tensor] | None = None

    def initialize(self, first_observation: torch.Tensor, pose: torch.Tensor) -> None:
        self.fitted = (first_observation[0], pose[0])

    def prepare(self, frames: torch.Tensor) -> torch.Tensor:
        assert frames.shape[1:] == (3, 24, 32)
        return frames.mean(dim=(1, 2, 3))

    def log_likelihood_arms(self, angles: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return -((angles - obs.view(-1, 1, 1, 1)) ** 2).sum(-1)

    def keypoints(self, angles: torch.Tensor) -> torch.Tensor:
        return keypoints_2d(angles, self.body, self.camera)


def test_video_iterator_and_appearance() -> None:
    frames = [torch.full((3, 24, 32), 0.1 * i) for i in range(6)]
    lik = FakeImageLikelihood()
    init = torch.zeros(2, 4)
    res = Tracker(up_down_model(), lik, n_particles=32).track(iter(frames), init)
    assert res.angles.shape == (1, 6, 2, 4)
    assert res.keypoints is not None and res.keypoints.shape == (1, 6, 2, 3, 2)
    assert lik.fitted is not None and lik.fitted[0].shape == (3, 24, 32)
    assert torch.equal(lik.fitted[1], init)
    # uint8 video tensor (T, 3, H, W) works too and is scaled to [0, 1]
    vid = (torch.stack(frames) * 255).clamp(0, 255).to(torch.uint8)
    res2 = Tracker(up_down_model(), FakeImageLikelihood(), n_particles=32).track(vid, init)
    assert res2.angles.shape == (1, 6, 2, 4)


class Duck:
    """Has the methods but does not declare the contract."""

    def prepare(self, x: torch.Tensor) -> torch.Tensor:
        return x

    def log_likelihood_arms(self, angles: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return angles.sum(-1)


def test_likelihood_must_implement_the_contract() -> None:
    truth, _ = up_down_truth(5)
    with pytest.raises(ConfigError, match="MeasurementModel"):
        Tracker(up_down_model(), Duck(), n_particles=8).track(truth, truth[0])  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="DynamicsModel"):
        Tracker(up_down_model(), AngleLikelihood(0.1), dynamics=object()).track(  # type: ignore[arg-type]
            truth, truth[0]
        )


def test_bad_input() -> None:
    truth, _ = up_down_truth(10)
    tr = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=16)
    with pytest.raises(ShapeError, match="init_angles"):
        tr.track(truth, torch.zeros(3, 4))
    bad = truth[0].clone()
    bad[1, 1] = float("nan")
    with pytest.raises(ValueRangeError, match="init_angles"):
        tr.track(truth, bad)
    with pytest.raises(ShapeError, match="B=3"):
        tr.track(torch.stack([truth, truth]), torch.zeros(3, 2, 4))
    with pytest.raises(ValueRangeError, match="no frames"):
        tr.track(torch.zeros(0, 2, 4), torch.zeros(2, 4))
    with pytest.raises(ValueRangeError, match="no frames"):
        tr.track(iter([]), torch.zeros(2, 4))
    with pytest.raises(ShapeError, match="dims"):
        tr.track(torch.zeros(5), torch.zeros(2, 4))
    with pytest.raises(ConfigError, match="dynamics"):
        Tracker(up_down_model(), AngleLikelihood(0.1), dynamics="kalman").track(truth, truth[0])
    with pytest.raises(ValueError, match="systematic"):
        Tracker(up_down_model(), AngleLikelihood(0.1), resampling="nope").track(truth, truth[0])
    with pytest.raises(ConfigError, match="n_particles"):
        Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=0).track(truth, truth[0])
    with pytest.raises(TorchballetError, match="no such file"):
        tr.track("/nonexistent/video.mp4", torch.zeros(2, 4))


def test_segments_from_probs() -> None:
    p = torch.zeros(1, 5, 2, 3)
    p[0, :, 0, 2] = 1
    p[0, :2, 1, 0] = 1
    p[0, 2:, 1, 1] = 1
    assert segments_from_probs(p) == [[[(0, 5, 2)], [(0, 2, 0), (2, 5, 1)]]]


def _moving_truth(n: int) -> torch.Tensor:
    # right arm raises sideways, left arm bends the elbow: both clearly visible frontally
    t = torch.linspace(0, 1, n)
    a = torch.zeros(n, 2, 4)
    a[:, 0, 2] = 0.6 * t
    a[:, 1, 3] = 0.8 * t
    return a


def _image_model(truth: torch.Tensor) -> MotionModel:
    eye = torch.eye(4)
    prims = [
        Primitive(
            f"arm{a}",
            "dynamic",
            truth[:, a],
            eye,
            truth[1, a] - truth[0, a],
            0.01 * eye,
            float(truth.shape[0]),
            1.0,
            0.1,
        )
        for a in range(2)
    ]
    return MotionModel(prims, torch.full((2, 2), 0.5), torch.full((2,), 0.5), fps=25.0)


def test_end_to_end_image_likelihood() -> None:
    image = pytest.importorskip("torchballet.likelihood.image")
    render = pytest.importorskip("torchballet.render")
    body = ArmBody()
    cam = Camera.fit_to_image(body, 60, 80)
    truth = _moving_truth(6)
    frames = render.render_video(truth, body, cam, height=60, width=80, seed=0)
    res = Tracker(_image_model(truth), image.ImageLikelihood(body, cam), n_particles=48).track(
        frames, truth[0]
    )
    assert res.keypoints is not None
    kp = keypoints_2d_of(truth, body, cam)
    err = (res.keypoints[0] - kp)[:, :, 1:].norm(dim=-1).mean()
    arm_px = body.arm_length * cam.scale
    assert float(err) < 0.15 * arm_px
    assert not res.degenerate.any()


def keypoints_2d_of(angles: torch.Tensor, body: ArmBody, cam: Camera) -> torch.Tensor:
    from torchballet.body import keypoints_2d

    return keypoints_2d(angles, body, cam)


def test_track_command(tmp_path: Any) -> None:
    pytest.importorskip("torchballet.likelihood.image")
    render = pytest.importorskip("torchballet.render")
    import argparse
    import json

    from torchballet.commands import track as track_cmd

    body = ArmBody()
    cam = Camera.fit_to_image(body, 60, 80)
    truth = _moving_truth(3)
    video = tmp_path / "clip"  # a folder of PNGs: lossless, no codec needed
    render.write_video(video, render.render_video(truth, body, cam, height=60, width=80), 25.0)
    _image_model(truth).save(tmp_path / "model.pt")
    (tmp_path / "init.json").write_text(json.dumps(truth[0].tolist()))
    parser = argparse.ArgumentParser()
    track_cmd.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "out"
    argv = [
        "track",
        str(video),
        "--model",
        str(tmp_path / "model.pt"),
        "--init",
        str(tmp_path / "init.json"),
        "--out",
        str(out),
        "--particles",
        "16",
        "--no-progress",
    ]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    doc = json.loads((out / "track.json").read_text())
    assert len(doc["angles"]) == 3 and len(doc["keypoints"][0]) == 2
    assert (out / "track.npz").is_file() and (out / "primitive_probs.png").is_file()
    # existing outputs are not overwritten without --overwrite
    assert args.func(parser.parse_args(argv)) == 2
    assert args.func(parser.parse_args([*argv, "--overwrite"])) == 0
    bad = tmp_path / "bad.json"
    bad.write_text("[[1, 2, 3]]")
    assert args.func(parser.parse_args([*argv[:5], str(bad), *argv[6:], "--overwrite"])) == 2


def test_factor_arms_modes_agree_in_quality(seed: int) -> None:
    truth, _ = up_down_truth(40, offset=6)
    obs = noisy(truth, 0.1, seed)
    kw: dict[str, Any] = {"n_particles": 128, "seed": seed}
    joint = Tracker(up_down_model(), AngleLikelihood(0.1), factor_arms=False, **kw).track(
        obs, truth[0]
    )
    split = Tracker(up_down_model(), AngleLikelihood(0.1), factor_arms=True, **kw).track(
        obs, truth[0]
    )
    assert rmse(split.angles[0], truth) < 0.08 and rmse(joint.angles[0], truth) < 0.1
    assert rmse(split.angles[0], truth) <= rmse(joint.angles[0], truth) + 0.01


@pytest.mark.parametrize("factor_arms", [True, False])
def test_jump_prior_discounts_jumped_particles(factor_arms: bool) -> None:
    from torchballet.track import MixtureConfig

    # Frames after the first carry no observation: the weights are the prior's alone.
    # Half the particle-arms jump to random model states every frame; with the jump as
    # part of the prior they drag the estimate towards the model's average pose, as a
    # defensive proposal of small prior mass they hardly count.
    truth, _ = up_down_truth(4)
    obs = truth.clone()
    obs[1:] = float("nan")
    errs = {}
    for name, cfg in (
        ("prior", MixtureConfig(jump_fraction=0.5, free_mode=False)),
        ("proposal", MixtureConfig(jump_fraction=0.5, jump_prior=1e-6, free_mode=False)),
        ("none", MixtureConfig(jump_fraction=0.0, free_mode=False)),
    ):
        tr = Tracker(
            up_down_model(),
            AngleLikelihood(0.1),
            n_particles=256,
            seed=1,
            mixture_config=cfg,
            factor_arms=factor_arms,
        )
        res = tr.track(obs, truth[0])
        errs[name] = rmse(res.angles[0, 1:], truth[1:])
    assert errs["prior"] > 2 * errs["proposal"]
    assert errs["proposal"] < errs["none"] + 0.05  # fewer effective particles, no bias


class RandomWalkState(NamedTuple):
    angles: torch.Tensor  # (B, P, A, J)


class RandomWalk(DynamicsModel[RandomWalkState]):
    """A user-written dynamics implementing only the three required methods."""

    def initialize(
        self, init_angles: torch.Tensor, n_particles: int, generator: torch.Generator | None
    ) -> RandomWalkState:
        b, a, j = init_angles.shape
        return RandomWalkState(init_angles.unsqueeze(1).expand(b, n_particles, a, j).clone())

    def predict(self, state: RandomWalkState, generator: torch.Generator | None) -> RandomWalkState:
        noise = torch.randn(state.angles.shape, generator=generator)
        return RandomWalkState(state.angles + 0.05 * noise)

    def angles(self, state: RandomWalkState) -> torch.Tensor:
        return state.angles


def test_user_dynamics_and_history(seed: int) -> None:
    truth, _ = up_down_truth(30)
    obs = noisy(truth, 0.05, seed)
    res = Tracker(up_down_model(), AngleLikelihood(0.05), n_particles=128, seed=seed,
                  dynamics=RandomWalk()).track(obs, truth[0], keep_history=True)
    assert res.primitive_probs is None and res.free_probs is None
    assert rmse(res.angles[0], truth) < 0.1  # follows the truth through the moves
    assert res.history is not None and len(res.history) == 30
    step = res.history[-1]
    assert step.ancestors.shape == (1, 128, 2) and step.log_weights.shape == (1, 128, 2)
    # the recorded weights reproduce the estimate
    w = step.log_weights.exp()
    est = torch.einsum("bpa,bpaj->baj", w, step.state.angles)
    torch.testing.assert_close(est, res.angles[:, -1], atol=1e-5, rtol=1e-5)


def test_free_mode_probability_rises_off_model(seed: int) -> None:
    # 30 frames of the learned up/down moves, then 30 frames of a steady drift the
    # model has never seen (every joint ramps away from the trajectories).
    on, _ = up_down_truth(30)
    ramp = on[-1] + 0.06 * torch.arange(1, 31, dtype=torch.float32).view(30, 1, 1)
    truth = torch.cat([on, ramp])
    obs = noisy(truth, 0.03, seed)
    res = Tracker(up_down_model(), AngleLikelihood(0.03), n_particles=256, seed=seed,
                  mixture_config=MixtureConfig(free_mode=True)).track(obs, truth[0])
    assert res.free_probs is not None
    before = float(res.free_probs[0, 5:30].mean())
    after = float(res.free_probs[0, 40:].mean())
    assert after > 0.5 and after > before + 0.3
    # and it still follows the unmodelled drift
    assert rmse(res.angles[0, 40:], truth[40:]) < 0.1
    paper = Tracker(up_down_model(), AngleLikelihood(0.03), n_particles=256, seed=seed,
                    mixture_config=MixtureConfig.paper()).track(obs, truth[0])
    assert rmse(res.angles[0, 40:], truth[40:]) < rmse(paper.angles[0, 40:], truth[40:])


def test_save_load_roundtrip_and_confidence(tmp_path: Any) -> None:
    truth, _ = up_down_truth(12)
    res = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=32).track(
        noisy(truth, 0.1, 0), truth[0]
    )
    assert res.confidence is not None and res.confidence.shape == (1, 12, 2)
    assert bool(((res.confidence >= 0) & (res.confidence <= 1)).all())
    paths = res.save(tmp_path / "out", primitive_names=["up", "down"], fps=25.0)
    assert sorted(p.name for p in paths) == ["track.json", "track.npz"]
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".tmp")]
    back = TrackResult.load(tmp_path / "out")
    torch.testing.assert_close(back.angles, res.angles)
    assert back.confidence is not None
    torch.testing.assert_close(back.confidence, res.confidence)
    assert back.segments == res.segments
    assert "T=12" in repr(back) and "tensor" not in repr(back)
    with pytest.raises(TorchballetError, match="track"):
        TrackResult.load(tmp_path / "missing")


def test_confidence_drops_when_the_observations_stop() -> None:
    truth, _ = up_down_truth(30)
    obs = noisy(truth, 0.05, 0)
    obs[15:] = float("nan")  # no information: the cloud spreads
    res = Tracker(up_down_model(), AngleLikelihood(0.05), n_particles=256).track(obs, truth[0])
    assert res.confidence is not None
    assert float(res.confidence[0, 25:].mean()) < float(res.confidence[0, 5:15].mean()) - 0.2


class _NoCorrection(MixtureDynamics):
    def log_weight_correction(self, state: Any) -> None:
        return None


@pytest.mark.parametrize("steps", [1, 3])
def test_gradient_refinement_keeps_the_posterior_unbiased(seed: int, steps: int) -> None:
    # Every arm free, prior x ~ N(0, 0.3^2) per joint, observation 0.5 with noise 0.2:
    # the exact posterior mean is 0.5 * 0.09 / (0.09 + 0.04).
    cfg = MixtureConfig(free_mode=True, free_enter=1.0, free_leave=0.0, free_velocity_std=0.3,
                        free_position_std=0.0, init_std=0.0, jump_fraction=0.0,
                        relocate_fraction=0.0, gradient_steps=steps)
    obs = torch.stack([torch.zeros(2, 4), torch.full((2, 4), 0.5)])
    exact = 0.5 * 0.09 / 0.13
    lik = AngleLikelihood(0.2, wrap=False)
    kw: dict[str, Any] = {"n_particles": 4000, "seed": seed}
    dyn = MixtureDynamics(up_down_model(), cfg)
    res = Tracker(up_down_model(), lik, dynamics=dyn, **kw).track(obs, torch.zeros(2, 4))
    assert abs(float(res.angles[0, 1].mean()) - exact) < 0.015
    biased = Tracker(up_down_model(), lik, dynamics=_NoCorrection(up_down_model(), cfg),
                     **kw).track(obs, torch.zeros(2, 4))
    assert abs(float(biased.angles[0, 1].mean()) - exact) > 0.04  # the test can fail


def test_no_init_angles_asks_the_likelihood() -> None:
    truth, _ = up_down_truth(6)
    with pytest.raises(ConfigError, match="init_angles"):
        Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=8).track(truth)

    class FirstFrameIsThePose(AngleLikelihood):
        def initial_pose(self, first_observation: torch.Tensor, model: Any) -> torch.Tensor:
            return first_observation

    res = Tracker(up_down_model(), FirstFrameIsThePose(0.1), n_particles=32).track(truth)
    assert rmse(res.angles[0], truth) < 0.1


def _far_jump(sharp: float = 0.02) -> tuple[torch.Tensor, MixtureConfig, AngleLikelihood]:
    # Every arm free with a wide prior N(0, 0.5^2) per joint; the arm jumps 0.6 rad on
    # every joint and the likelihood is sharp: a 64-particle draw rarely lands near it.
    cfg = MixtureConfig(free_mode=True, free_enter=1.0, free_leave=0.0, free_velocity_std=0.5,
                        free_position_std=0.0, init_std=0.0, jump_fraction=0.0,
                        relocate_fraction=0.0)
    obs = torch.stack([torch.zeros(2, 4), torch.full((2, 4), 0.6)])
    return obs, cfg, AngleLikelihood(sharp, wrap=False)


def test_annealed_layers_find_a_far_sharp_peak() -> None:
    obs, cfg, lik = _far_jump()
    errs = {}
    for layers in (0, 3):
        c = dataclasses.replace(cfg, anneal_layers=layers)
        e = []
        for seed in range(6):
            res = Tracker(up_down_model(), lik, n_particles=64, seed=seed,
                          mixture_config=c).track(obs, torch.zeros(2, 4))
            e.append(float((res.angles[0, 1] - 0.6).abs().mean()))
        errs[layers] = sum(e) / len(e)
    assert errs[3] < 0.5 * errs[0], errs


def test_annealed_layers_resample_every_frame_and_keep_videos_apart() -> None:
    obs, cfg, lik = _far_jump(0.1)
    c = dataclasses.replace(cfg, anneal_layers=2)
    dyn = MixtureDynamics(up_down_model(), c)
    assert dyn.resamples_in_refine and not MixtureDynamics(up_down_model(), cfg).resamples_in_refine
    tr = Tracker(up_down_model(), lik, n_particles=32, seed=3, mixture_config=c,
                 ess_threshold=0.0)
    one = tr.track(obs, torch.zeros(2, 4), keep_history=True)
    assert one.history is not None and all(bool(h.resampled.all()) for h in one.history[1:])
    both = tr.track(torch.stack([obs, obs + 0.1]), torch.zeros(2, 2, 4))
    assert torch.equal(both.angles[0], one.angles[0])
    again = tr.track(obs, torch.zeros(2, 4))
    assert torch.equal(again.angles, one.angles)


def test_anneal_config_is_checked() -> None:
    with pytest.raises(ConfigError, match="anneal"):
        MixtureConfig(anneal_layers=-1)
    with pytest.raises(ConfigError, match="anneal"):
        MixtureConfig(anneal_survival=1.0)


def test_default_mixture_has_no_free_mode() -> None:
    # Chosen on the tuning world (docs/results/tracking.md): the free mode is opt-in.
    truth, _ = up_down_truth(8)
    res = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=16).track(truth, truth[0])
    assert res.free_probs is None and res.primitive_probs is not None
    assert not MixtureConfig().free_mode and MixtureConfig.free_only().free_mode


def test_image_search_preset_redraws_free_arms() -> None:
    cfg = MixtureConfig.image_search()
    assert cfg.free_mode and cfg.image_jump_fraction > 0 and cfg.bank_size == 128
    assert MixtureConfig().image_jump_fraction == 0.0  # opt-in (too slow, see its docs)
    truth, _ = up_down_truth(8)
    plain = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=32).track(truth, truth[0])
    image = Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=32,
                    mixture_config=cfg).track(truth, truth[0])
    assert image.free_probs is not None and plain.free_probs is None
    assert not torch.equal(image.angles, plain.angles)


def test_cheap_image_proposal() -> None:
    # AngleLikelihood's proposal score is its likelihood: drawing by it changes nothing
    truth, _ = up_down_truth(8)
    runs = [
        Tracker(up_down_model(), AngleLikelihood(0.1), n_particles=32,
                mixture_config=MixtureConfig(free_mode=True, image_jump_fraction=0.2,
                                             image_proposal=how)).track(truth, truth[0])
        for how in ("likelihood", "cheap")
    ]
    assert torch.equal(runs[0].angles, runs[1].angles)
    with pytest.raises(ConfigError, match="image_proposal"):
        MixtureConfig(image_proposal="hands")


def test_mocap_preset_keeps_the_free_mode() -> None:
    # torchballet clean and the smoothing study were measured with it on.
    assert MixtureConfig.for_mocap().free_mode
