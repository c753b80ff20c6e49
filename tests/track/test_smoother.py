from __future__ import annotations

import pytest
import torch

import torchballet.track.pseudo_observations as pseudo_observations
import torchballet.track.rts as rts
from tests.track.smoothing_cases import (
    CV,
    FPS,
    corrupt,
    run_cv,
    smooth_truth,
    up_down_model,
)
from torchballet.errors import ConfigError
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import ConstantVelocityDynamics, MixtureConfig, MixtureDynamics, Tracker
from torchballet.track.smoother import (
    GaussianTrack,
    SmootherConfig,
    SmoothResult,
    history_log_likelihoods,
    likelihood_information,
    rts_smooth,
    smooth,
)


def observation_reference(obs: torch.Tensor, std: float, cfg: SmootherConfig) -> torch.Tensor:
    """The Gaussian pass on the observations themselves, (T, A, J)."""
    x = obs.double().permute(1, 0, 2)
    seen = ~torch.isnan(x)
    prec = seen.double() / std**2
    g = rts_smooth(
        torch.diag_embed(prec),
        torch.where(seen, x, torch.zeros_like(x)) * prec,
        x[:, 0],
        dt=1 / FPS,
        accel_std=cfg.accel_std,
        init_std=cfg.init_std,
        init_velocity_std=cfg.init_velocity_std,
        velocity_damping=cfg.velocity_damping,
        position_std=cfg.position_std,
    )
    return g.mean.permute(1, 0, 2).float()


def test_smoother_re_exports_its_parts() -> None:
    assert rts_smooth is rts.rts_smooth and GaussianTrack is rts.GaussianTrack
    assert likelihood_information is pseudo_observations.likelihood_information
    assert history_log_likelihoods is pseudo_observations.history_log_likelihoods


def test_smooth_smoke_and_cardinality() -> None:
    truth = smooth_truth(40, 1)
    obs, miss = corrupt(truth, 0.05, 1, [(12, 20)])
    res, dyn = run_cv(obs, 0.05, 64)
    out = smooth(res, dyn, FPS)
    assert isinstance(out, SmoothResult) and out.n_frames == 40
    assert out.angles.shape == (1, 40, 2, 4) and out.std.shape == (1, 40, 2, 4)
    assert out.covariance.shape == (1, 40, 2, 4, 4)
    assert out.particle_angles.shape == (1, 40, 2, 4)
    assert out.log_weights.shape == (1, 40, 64, 2) and out.ess.shape == (1, 40, 2)
    torch.testing.assert_close(out.log_weights.exp().sum(2), torch.ones(1, 40, 2))
    assert out.primitive_probs is None and out.free_probs is None
    assert out.informative[0, ~miss].all() and not out.informative[0, miss].any()
    assert torch.isfinite(out.angles).all() and torch.isfinite(out.particle_angles).all()


def test_smooth_equals_the_gaussian_pass_on_the_observations(seed: int) -> None:
    truth = smooth_truth(60, seed)
    obs, _ = corrupt(truth, 0.05, seed, [(15, 25), (40, 44)])
    res, dyn = run_cv(obs, 0.05)
    cfg = SmootherConfig()
    out = smooth(res, dyn, FPS, cfg)
    torch.testing.assert_close(
        out.angles[0], observation_reference(obs, 0.05, cfg), atol=1e-3, rtol=0
    )


def test_smooth_fills_gaps_and_denoises(seed: int) -> None:
    truth = smooth_truth(100, seed)
    std = 0.08
    obs, miss = corrupt(truth, std, seed, [(20, 32), (60, 70)])
    res, dyn = run_cv(obs, std)
    out = smooth(res, dyn, FPS)
    err = (out.angles[0] - truth).pow(2).mean(dim=(1, 2)).sqrt()
    raw = (obs[~miss] - truth[~miss]).pow(2).mean().sqrt()
    hold = torch.cat([obs[19:20].expand(12, 2, 4), obs[59:60].expand(10, 2, 4)])
    hold_err = (hold - truth[miss]).pow(2).mean().sqrt()
    assert float(err[~miss].pow(2).mean().sqrt()) < 0.8 * float(raw)
    assert float(err[miss].pow(2).mean().sqrt()) < 0.5 * float(hold_err)
    # The posterior is wider inside a gap than on the seen frames beside it.
    assert bool((out.std[0, 26] > 2 * out.std[0, 19]).all())


def test_smooth_mixture_primitive_probs(seed: int) -> None:
    model = up_down_model()
    truth = smooth_truth(45, seed)
    obs, _ = corrupt(truth, 0.05, seed, [(20, 26)])
    dyn = MixtureDynamics(model, MixtureConfig.for_mocap())
    res = Tracker(model, AngleLikelihood(0.05), 64, dynamics=dyn, seed=seed).track(
        obs, obs[0], keep_history=True
    )
    out = smooth(res, dyn, FPS)
    assert out.primitive_probs is not None and out.primitive_probs.shape == (1, 45, 2, 2)
    total = out.primitive_probs.sum(-1)
    if out.free_probs is not None:  # the free mode's particle-arms are in no primitive
        total = total + out.free_probs
    torch.testing.assert_close(total, torch.ones(1, 45, 2))


def test_smooth_whole_particle_weights() -> None:
    truth = smooth_truth(30, 3)
    obs, miss = corrupt(truth, 0.05, 3, [(10, 16)])
    res, dyn = run_cv(obs, 0.05, 96, factor_arms=False)
    out = smooth(res, dyn, FPS)
    assert out.angles.shape == (1, 30, 2, 4) and out.covariance.shape == (1, 30, 2, 4, 4)
    ref = observation_reference(obs, 0.05, SmootherConfig())
    torch.testing.assert_close(out.angles[0], ref, atol=1e-3, rtol=0)
    assert not out.informative[0, miss].any()


def test_smooth_exceptions() -> None:
    truth = smooth_truth(10, 0)
    dyn = ConstantVelocityDynamics(CV)
    res = Tracker(up_down_model(), AngleLikelihood(0.1), 16, dynamics=dyn).track(truth, truth[0])
    with pytest.raises(ConfigError, match="keep_history"):
        smooth(res, dyn, FPS)
    res = Tracker(up_down_model(), AngleLikelihood(0.1), 16, dynamics=dyn).track(
        truth, truth[0], keep_history=True
    )
    with pytest.raises(ConfigError, match="fps"):
        smooth(res, dyn, 0.0)
    with pytest.raises(ConfigError, match="DynamicsModel"):
        smooth(res, "constant_velocity", FPS)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "field,value",
    [("accel_std", 0.0), ("init_std", -1.0), ("velocity_damping", -1.0), ("accel_std", ())],
)
def test_smoother_config_exception(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        SmootherConfig(**{field: value})  # type: ignore[arg-type]
