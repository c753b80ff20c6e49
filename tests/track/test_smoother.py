from __future__ import annotations

import math

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.likelihood.angles import AngleLikelihood
from torchballet.track import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    MixtureConfig,
    MixtureDynamics,
    Tracker,
)
from torchballet.track.smoother import (
    SmootherConfig,
    SmoothResult,
    history_log_likelihoods,
    likelihood_information,
    rts_smooth,
    smooth,
)

L = 15
FPS = 25.0
CV = ConstantVelocityConfig(position_std=0.05, velocity_std=0.02)


def up_down_model() -> MotionModel:
    t = torch.linspace(0, 1, L).unsqueeze(1)
    up = torch.cat([0.8 * t, -0.6 * t, 0.4 * t, 1.2 * t], dim=1)
    down = up.flip(0)
    eye = torch.eye(4)
    prims = [
        Primitive("up", "dynamic", up, eye, up[1] - up[0], 0.01 * eye, float(L), 1.0, 0.1),
        Primitive("down", "dynamic", down, eye, down[1] - down[0], 0.01 * eye, float(L), 1.0, 0.1),
    ]
    return MotionModel(
        prims, torch.tensor([[0.0, 1.0], [1.0, 0.0]]), torch.tensor([0.5, 0.5]), fps=FPS
    )


def smooth_truth(n_frames: int, seed: int) -> torch.Tensor:
    """Slow random sinusoids per arm and joint, radians (T, 2, 4)."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(n_frames, dtype=torch.float32).view(-1, 1, 1) / FPS
    freq = 0.3 + 0.5 * torch.rand(1, 2, 4, generator=g)
    phase = 2 * math.pi * torch.rand(1, 2, 4, generator=g)
    return 0.6 * torch.sin(2 * math.pi * freq * t + phase)


def corrupt(truth: torch.Tensor, std: float, seed: int, gaps: list[tuple[int, int]]):
    g = torch.Generator().manual_seed(100 + seed)
    obs = truth + std * torch.randn(truth.shape, generator=g)
    miss = torch.zeros(truth.shape[0], dtype=torch.bool)
    for s, e in gaps:
        miss[s:e] = True
    obs[miss] = math.nan
    return obs, miss


def run_cv(obs: torch.Tensor, std: float, n_particles: int = 128, factor_arms: bool = True):
    dyn = ConstantVelocityDynamics(CV)
    tracker = Tracker(
        up_down_model(),
        AngleLikelihood(std),
        n_particles=n_particles,
        dynamics=dyn,
        seed=0,
        factor_arms=factor_arms,
    )
    return tracker.track(obs, obs[0], keep_history=True), dyn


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


# --------------------------------------------------------------------------- pseudo-observations


def test_likelihood_information_recovers_a_gaussian(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    x = 0.3 * torch.randn(3, 200, 4, generator=g, dtype=torch.float64)
    mode = 0.2 * torch.randn(3, 4, generator=g, dtype=torch.float64)
    a = torch.randn(3, 4, 4, generator=g, dtype=torch.float64)
    lam_true = a @ a.transpose(1, 2) + 4 * torch.eye(4, dtype=torch.float64)
    d = x - mode.unsqueeze(1)
    ll = -0.5 * torch.einsum("npi,nij,npj->np", d, lam_true, d) + 7.0
    lam, eta, ok = likelihood_information(x, ll, fit_range=1e9)
    assert ok.all()
    torch.testing.assert_close(lam, lam_true, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(torch.linalg.solve(lam, eta), mode, rtol=1e-6, atol=1e-6)


def test_likelihood_information_flat_and_dead_blocks_carry_nothing() -> None:
    x = torch.randn(3, 64, 4, dtype=torch.float64)
    ll = torch.zeros(3, 64, dtype=torch.float64)
    ll[1] = -0.5 * (x[1] ** 2).sum(-1) / 0.01
    ll[2] = -math.inf  # every likelihood zero (a degenerate frame)
    lam, eta, ok = likelihood_information(x, ll)
    assert ok.tolist() == [False, True, False]
    assert lam[0].abs().max() == 0 and eta[0].abs().max() == 0
    assert lam[2].abs().max() == 0 and torch.isfinite(lam).all() and torch.isfinite(eta).all()


def test_likelihood_information_ignores_particles_a_turn_away() -> None:
    lik = AngleLikelihood(0.05)
    g = torch.Generator().manual_seed(0)
    obs = torch.tensor([[0.3, -0.2, 0.1, 0.5], [0.0, 0.1, -0.3, 0.9]])
    x = obs + 0.05 * torch.randn(1, 128, 2, 4, generator=g)
    x[:, :20, :, 0] += 2 * math.pi  # same poses, another branch of rx
    ll = lik.log_likelihood_arms(x, lik.prepare(obs.unsqueeze(0)))  # (1, P, A)
    blocks = x[0].transpose(0, 1).double()  # (A, P, J)
    lam, eta, ok = likelihood_information(blocks, ll[0].T)
    assert ok.all()
    mode = torch.linalg.solve(lam, eta)
    turns = torch.round((mode - obs.double()) / (2 * math.pi))
    torch.testing.assert_close(mode - 2 * math.pi * turns, obs.double(), atol=1e-4, rtol=0)
    eye = torch.eye(4, dtype=torch.float64).expand(2, 4, 4)
    torch.testing.assert_close(lam, eye / 0.05**2, atol=0.05, rtol=1e-4)  # float32 values


def test_likelihood_information_refuses_a_non_quadratic_fit() -> None:
    x = torch.linspace(-3, 3, 200, dtype=torch.float64).view(1, 200, 1)
    ll = torch.cos(3 * x[..., 0])  # periodic, nothing like a parabola
    _, _, ok = likelihood_information(x, ll, fit_range=1e9, wrap=False)
    assert not ok.any()


def test_likelihood_information_exception() -> None:
    with pytest.raises(ShapeError):
        likelihood_information(torch.zeros(2, 10, 4), torch.zeros(2, 9))


# --------------------------------------------------------------------------- Gaussian pass


def dense_posterior(lam, eta, init_mean, dt, q, init_std, init_vstd, rho=1.0, pos_std=0.0):
    """The same model's posterior by one dense solve over all frames (reference)."""
    t_len, d = eta.shape[1], eta.shape[2]
    s = 2 * d
    eye = torch.eye(d, dtype=torch.float64)
    f = torch.cat([torch.cat([eye, dt * eye], 1), torch.cat([0 * eye, rho * eye], 1)], 0)
    qm = torch.cat(
        [
            torch.cat([(q * dt**3 / 3 + pos_std**2 * dt) * eye, q * dt**2 / 2 * eye], 1),
            torch.cat([q * dt**2 / 2 * eye, q * dt * eye], 1),
        ],
        0,
    )
    qi = torch.linalg.inv(qm)
    big = torch.zeros(t_len * s, t_len * s, dtype=torch.float64)
    vec = torch.zeros(t_len * s, dtype=torch.float64)
    p0i = torch.diag(
        torch.cat([torch.full((d,), init_std**-2), torch.full((d,), init_vstd**-2)])
    ).double()
    big[:s, :s] += p0i
    vec[:d] += init_mean[0] / init_std**2
    for t in range(t_len):
        big[t * s : t * s + d, t * s : t * s + d] += lam[0, t]
        vec[t * s : t * s + d] += eta[0, t]
        if t > 0:
            a, b = (t - 1) * s, t * s
            big[a : a + s, a : a + s] += f.T @ qi @ f
            big[b : b + s, b : b + s] += qi
            big[a : a + s, b : b + s] -= f.T @ qi
            big[b : b + s, a : a + s] -= qi @ f
    cov = torch.linalg.inv(big)
    mean = cov @ vec
    idx = torch.cat([torch.arange(t * s, t * s + d) for t in range(t_len)])
    m = mean[idx].view(t_len, d)
    c = torch.stack([cov[t * s : t * s + d, t * s : t * s + d] for t in range(t_len)])
    return m, c


@pytest.mark.parametrize("damping,pos_std", [(0.0, 0.0), (8.0, 0.3)])
def test_rts_smooth_is_the_exact_gaussian_posterior(seed: int, damping: float, pos_std: float):
    g = torch.Generator().manual_seed(seed)
    t_len, d, dt = 12, 2, 0.04
    a = torch.randn(1, t_len, d, d, generator=g, dtype=torch.float64)
    lam = a @ a.transpose(-1, -2) * 30
    lam[0, 4:8] = 0.0  # a gap
    eta = torch.randn(1, t_len, d, generator=g, dtype=torch.float64) * 10
    init = torch.randn(1, d, generator=g, dtype=torch.float64)
    out = rts_smooth(
        lam,
        eta,
        init,
        dt=dt,
        accel_std=3.0,
        init_std=0.7,
        init_velocity_std=2.0,
        velocity_damping=damping,
        position_std=pos_std,
    )
    m, c = dense_posterior(
        lam, eta, init, dt, 9.0, 0.7, 2.0, rho=math.exp(-damping * dt), pos_std=pos_std
    )
    torch.testing.assert_close(out.mean[0], m, rtol=1e-6, atol=1e-8)
    torch.testing.assert_close(out.cov[0], c, rtol=1e-6, atol=1e-9)


def test_rts_smooth_per_joint_settings_and_bad_count() -> None:
    lam = torch.eye(4, dtype=torch.float64).expand(2, 6, 4, 4) * 10
    eta = torch.ones(2, 6, 4, dtype=torch.float64)
    kw = dict(dt=0.04, init_std=1.0, init_velocity_std=1.0)
    per = rts_smooth(lam, eta, torch.zeros(2, 4), accel_std=(1.0, 2.0, 3.0, 4.0), **kw)
    one = rts_smooth(lam[..., :1, :1], eta[..., :1], torch.zeros(2, 1), accel_std=3.0, **kw)
    torch.testing.assert_close(per.mean[..., 2], one.mean[..., 0])
    with pytest.raises(ShapeError):
        rts_smooth(lam, eta, torch.zeros(2, 4), accel_std=(1.0, 2.0, 3.0), **kw)


def test_rts_smooth_gradcheck() -> None:
    lam = torch.eye(1, dtype=torch.float64).expand(1, 5, 1, 1) * 20
    eta = torch.randn(1, 5, 1, dtype=torch.float64, requires_grad=True)

    def f(e: torch.Tensor) -> torch.Tensor:
        return rts_smooth(
            lam, e, torch.zeros(1, 1), dt=0.1, accel_std=2.0, init_std=1.0, init_velocity_std=1.0
        ).mean

    assert torch.autograd.gradcheck(f, (eta,))


# --------------------------------------------------------------------------- the stored run


def test_history_log_likelihoods_are_the_likelihood_up_to_a_constant() -> None:
    truth = smooth_truth(30, 0)
    obs, _ = corrupt(truth, 0.05, 0, [(10, 15)])
    res, dyn = run_cv(obs, 0.05, 64)
    lik = AngleLikelihood(0.05)
    assert res.history is not None
    lls = history_log_likelihoods(res.history, dyn)
    for t in (0, 3, 20):
        true = lik.log_likelihood_arms(dyn.angles(res.history[t].state), obs[t : t + 1])
        diff = lls[t] - true.double()
        assert float((diff - diff.mean(1, keepdim=True)).abs().max()) < 1e-3
    assert float(lls[12].std()) < 1e-6  # a missing frame: flat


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
