from __future__ import annotations

import pytest
import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.track.constant_velocity import (
    ConstantVelocityConfig,
    ConstantVelocityDynamics,
    ConstantVelocityState,
)
from torchballet.track.mixture import MixtureConfig, MixtureDynamics, MixtureState, mean_at_phase

QUIET = MixtureConfig(
    noise_scale=0.0,
    min_noise_std=0.0,
    speed_walk_std=0.0,
    init_std=0.0,
    pull=0.5,
    jump_fraction=0.0,
    relocate_fraction=0.0,
    free_mode=False,
)


def ramp_model(transitions: list[list[float]] | None = None, speed_std: float = 0.0) -> MotionModel:
    """up: 0 -> 1 in 11 samples; down: 1 -> 0; hold: pose 2 (static, 30 frames); far: 5 -> 6."""
    t = torch.linspace(0, 1, 11).unsqueeze(1).repeat(1, 4)
    eye = torch.eye(4)
    up = Primitive("up", "dynamic", t, eye, torch.full((4,), 0.1), 0.01 * eye, 10.0, 0.0, speed_std)
    down = Primitive(
        "down", "dynamic", 1 - t, eye, torch.full((4,), -0.1), 0.01 * eye, 10.0, 0.0, speed_std
    )
    pose = torch.full((1, 4), 2.0)
    hold = Primitive(
        "hold", "static", pose, 0.9 * eye, 0.1 * pose[0], 0.01 * eye, 30.0, 5.0, speed_std
    )
    far = Primitive(
        "far", "dynamic", 5 + t, eye, torch.full((4,), 0.1), 0.01 * eye, 10.0, 0.0, speed_std
    )
    trans = torch.tensor(
        transitions
        or [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )
    return MotionModel([up, down, hold, far], trans, torch.full((4,), 0.25), fps=30.0)


def test_mean_at_phase_interpolates() -> None:
    means = torch.tensor([[[0.0], [1.0], [3.0]], [[7.0], [7.0], [7.0]]])
    lengths = torch.tensor([3, 1])
    k = torch.tensor([0, 0, 0, 1])
    ph = torch.tensor([0.0, 0.25, 1.0, 0.6])
    out = mean_at_phase(means, lengths, k, ph)
    assert torch.allclose(out[:, 0], torch.tensor([0.0, 0.5, 3.0, 7.0]))


def test_initialize_shapes_and_ranges(seed: int) -> None:
    dyn = MixtureDynamics(ramp_model())
    init = torch.zeros(3, 2, 4)
    s = dyn.initialize(init, 50, torch.Generator().manual_seed(seed))
    assert isinstance(s, MixtureState)
    assert s.angles.shape == (3, 50, 2, 4)
    assert s.primitive.shape == s.phase.shape == s.speed.shape == (3, 50, 2)
    assert s.primitive.dtype == torch.long
    assert bool((s.phase >= 0).all() and (s.phase < 1).all() and (s.speed > 0).all())


def test_initialize_picks_nearby_primitive_and_phase(seed: int) -> None:
    dyn = MixtureDynamics(ramp_model())
    init = torch.zeros(1, 2, 4)
    init[0, 0] = 5.3  # arm 0 is on "far" at phase 0.3; arm 1 at 0 (start of up / end of down)
    s = dyn.initialize(init, 400, torch.Generator().manual_seed(seed))
    arm0 = s.primitive[0, :, 0]
    assert float((arm0 == 3).float().mean()) > 0.95
    assert abs(float(s.phase[0, arm0 == 3, 0].mean()) - 0.3) < 0.1
    arm1 = s.primitive[0, :, 1]
    assert float(((arm1 == 0) | (arm1 == 1)).float().mean()) > 0.95
    on_up = arm1 == 0
    assert float(s.phase[0, on_up, 1].mean()) < 0.2
    assert float(s.phase[0, arm1 == 1, 1].mean()) > 0.8


def test_noise_free_particle_follows_mean_and_transitions() -> None:
    dyn = MixtureDynamics(ramp_model(), QUIET)
    s = MixtureState(
        torch.zeros(1, 1, 2, 4),
        torch.zeros(1, 1, 2, dtype=torch.long),
        torch.zeros(1, 1, 2),
        torch.ones(1, 1, 2),
    )
    traj = []
    for _ in range(20):
        s = dyn.predict(s, torch.Generator().manual_seed(0))
        traj.append((s.angles[0, 0, 0, 0].item(), s.primitive[0, 0, 0].item()))
    # up takes 10 frames from 0 to 1, then down (deterministic transition) back to 0
    assert traj[4][0] == pytest.approx(0.5, abs=1e-4)
    assert traj[9][1] == 1  # switched to "down" at the end of "up"
    assert traj[9][0] == pytest.approx(1.0, abs=1e-4)
    assert traj[14][0] == pytest.approx(0.5, abs=1e-4)
    assert traj[19][1] == 0


def test_transition_frequencies_follow_the_matrix(seed: int) -> None:
    trans = [[0.0, 0.3, 0.0, 0.7], [1.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, 0]]
    dyn = MixtureDynamics(ramp_model(trans), QUIET)
    n = 4000
    s = MixtureState(
        torch.zeros(1, n, 2, 4),
        torch.zeros(1, n, 2, dtype=torch.long),
        torch.full((1, n, 2), 0.95),
        torch.ones(1, n, 2),
    )
    s = dyn.predict(s, torch.Generator().manual_seed(seed))
    share = float((s.primitive == 3).float().mean())
    assert abs(share - 0.7) < 0.04
    assert bool(((s.primitive == 1) | (s.primitive == 3)).all())
    assert bool((s.phase < 0.1).all())


def test_static_primitive_holds_pose_for_its_duration(seed: int) -> None:
    trans = [[0.0, 1, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, 0], [0, 0, 0, 1.0]]
    dyn = MixtureDynamics(
        ramp_model(trans),
        MixtureConfig(
            noise_scale=0.0,
            min_noise_std=0.0,
            speed_walk_std=0.0,
            jump_fraction=0.0,
            relocate_fraction=0.0,
        ),
    )
    g = torch.Generator().manual_seed(seed)
    n = 300
    prim = torch.full((1, n, 2), 2, dtype=torch.long)
    s = MixtureState(
        torch.full((1, n, 2, 4), 2.0), prim, torch.zeros(1, n, 2), dyn._draw_speed(prim, g)
    )
    left_at = torch.full((n, 2), -1)
    for t in range(150):
        s = dyn.predict(s, g)
        still = s.primitive[0] == 2
        assert torch.allclose(s.angles[0][still], torch.full_like(s.angles[0][still], 2.0))
        newly = (~still) & (left_at < 0)
        left_at[newly] = t + 1
    assert bool((left_at > 0).all())
    # duration_mean 30, duration_std 5 frames
    assert abs(float(left_at.float().mean()) - 30.0) < 2.5
    assert 2.0 < float(left_at.float().std()) < 9.0


def test_speed_walk_stays_positive(seed: int) -> None:
    dyn = MixtureDynamics(
        ramp_model(speed_std=0.5),
        MixtureConfig(speed_walk_std=1.0, jump_fraction=0.0, relocate_fraction=0.0),
    )
    g = torch.Generator().manual_seed(seed)
    s = dyn.initialize(torch.zeros(2, 2, 4), 100, g)
    for _ in range(10):
        s = dyn.predict(s, g)
    c = dyn.config
    assert bool((s.speed >= c.min_speed).all() and (s.speed <= c.max_speed).all())
    assert bool((s.phase >= 0).all() and (s.phase < 1).all())
    assert torch.isfinite(s.angles).all()


def test_same_generator_seed_same_particles() -> None:
    dyn = MixtureDynamics(ramp_model(speed_std=0.2))

    def run(seed: int) -> MixtureState:
        g = torch.Generator().manual_seed(seed)
        s = dyn.initialize(torch.zeros(1, 2, 4), 64, g)
        for _ in range(15):
            s = dyn.predict(s, g)
        return s

    a, b, c = run(1), run(1), run(2)
    assert all(x is None and y is None or torch.equal(x, y) for x, y in zip(a, b))
    assert not torch.equal(a.angles, c.angles)


def test_mixture_bad_input() -> None:
    dyn = MixtureDynamics(ramp_model())
    with pytest.raises(ShapeError, match="init_angles"):
        dyn.initialize(torch.zeros(2, 4), 10)
    bad = torch.zeros(1, 2, 4)
    bad[0, 1, 2] = float("nan")
    with pytest.raises(ValueRangeError, match="init_angles"):
        dyn.initialize(bad, 10)
    with pytest.raises(ConfigError, match="n_particles"):
        dyn.initialize(torch.zeros(1, 2, 4), 0)
    with pytest.raises(ConfigError, match="pull"):
        MixtureConfig(pull=2.0)
    with pytest.raises(ConfigError, match="min_speed"):
        MixtureConfig(min_speed=0.0)
    # A MotionModel is frozen and validated: negative transitions never reach the mixture.
    with pytest.raises(ValueRangeError, match="negative"):
        ramp_model([[-1.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, 0], [0, 0, 0, 1.0]])


def test_zero_transition_row_restarts_from_initial() -> None:
    trans = [[0.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, 0], [0, 0, 0, 1.0]]
    dyn = MixtureDynamics(ramp_model(trans), QUIET)
    assert torch.allclose(dyn.transitions.sum(-1), torch.ones(4))


def test_constant_velocity() -> None:
    dyn = ConstantVelocityDynamics(ConstantVelocityConfig(0.0, 0.0, init_std=0.0))
    s = dyn.initialize(torch.zeros(2, 2, 4), 5, torch.Generator().manual_seed(0))
    assert isinstance(s, ConstantVelocityState)
    s = ConstantVelocityState(s.angles, torch.full_like(s.angles, 0.1))
    for _ in range(3):
        s = dyn.predict(s, torch.Generator().manual_seed(0))
    assert torch.allclose(s.angles, torch.full((2, 5, 2, 4), 0.3))
    noisy = ConstantVelocityDynamics()
    g = torch.Generator().manual_seed(0)
    s = noisy.initialize(torch.zeros(1, 2, 4), 2000, g)
    s = noisy.predict(s, g)
    assert (
        abs(float(s.velocity.std()) - noisy.config.velocity_std) < 0.1 * noisy.config.velocity_std
    )
    with pytest.raises(ConfigError):
        ConstantVelocityConfig(damping=1.5)
    with pytest.raises(ShapeError):
        noisy.initialize(torch.zeros(1, 3, 4), 4)


def test_optional_moves_keep_state_valid(seed: int) -> None:
    cfg = MixtureConfig(entry_window=0.3, free_fraction=0.2, resync_distance=0.3)
    dyn = MixtureDynamics(ramp_model(speed_std=0.2), cfg)
    g = torch.Generator().manual_seed(seed)
    s = dyn.initialize(torch.zeros(2, 2, 4), 200, g)
    for _ in range(30):
        s = dyn.predict(s, g)
    assert bool((s.phase >= 0).all() and (s.phase < 1).all())
    assert torch.isfinite(s.angles).all()
    # a particle far from its primitive is re-assigned to the nearest one ("far" at 5..6)
    far = MixtureState(
        torch.full((1, 1, 2, 4), 5.5),
        torch.zeros(1, 1, 2, dtype=torch.long),
        torch.zeros(1, 1, 2),
        torch.ones(1, 1, 2),
    )
    quiet = MixtureDynamics(
        ramp_model(),
        MixtureConfig(
            resync_distance=0.5, min_noise_std=0.0, jump_fraction=0.0, relocate_fraction=0.0
        ),
    )
    out = quiet.predict(far, g)
    assert out.primitive.tolist() == [[[3, 3]]]
    with pytest.raises(ConfigError, match="free_fraction"):
        MixtureConfig(free_fraction=1.5)


def test_jump_recovery_draws_uniform_model_states(seed: int) -> None:
    # jump_fraction=1: every particle-arm lands on a uniformly drawn primitive and
    # phase, at that primitive's mean pose.
    cfg = MixtureConfig(jump_fraction=1.0, init_std=0.0, noise_scale=0.0, min_noise_std=0.0)
    dyn = MixtureDynamics(ramp_model(), cfg)
    n = 4000
    s = MixtureState(
        torch.full((1, n, 2, 4), 9.0),
        torch.zeros(1, n, 2, dtype=torch.long),
        torch.zeros(1, n, 2),
        torch.ones(1, n, 2),
    )
    s = dyn.predict(s, torch.Generator().manual_seed(seed))
    counts = torch.bincount(s.primitive.flatten(), minlength=4).float() / (2 * n)
    assert torch.allclose(counts, torch.full((4,), 0.25), atol=0.03)
    assert float(s.angles.max()) <= 6.0 + 1e-5  # nobody kept the far-off pose 9
    # jump_fraction=0 (the paper): nobody jumps.
    quiet = MixtureDynamics(ramp_model(), QUIET)
    s0 = MixtureState(
        torch.zeros(1, n, 2, 4),
        torch.zeros(1, n, 2, dtype=torch.long),
        torch.zeros(1, n, 2),
        torch.ones(1, n, 2),
    )
    assert bool((quiet.predict(s0, torch.Generator().manual_seed(seed)).primitive == 0).all())


def test_relocation_keeps_angles_and_moves_to_nearby_branches(seed: int) -> None:
    # relocate_fraction=1: every particle-arm keeps its predicted angles and takes the
    # primitive and phase of a mean-trajectory point near them.
    base = dict(
        pull=0.0,
        dynamics_weight=0.0,
        noise_scale=0.0,
        min_noise_std=0.0,
        speed_walk_std=0.0,
        jump_fraction=0.0,
        init_temperature=0.02,
    )
    model = ramp_model()
    moved = MixtureDynamics(model, MixtureConfig(relocate_fraction=1.0, **base))
    still = MixtureDynamics(model, MixtureConfig(relocate_fraction=0.0, **base))
    n = 2000
    # Half the particles sit at 5.5 but are labelled "up" (which spans 0..1): they
    # must land on "far" (5..6) near its middle. The other half sit at 0.5 on "up",
    # where "up" and "down" cross: both branches must be taken.
    angles = torch.cat([torch.full((1, n, 1, 4), 5.5), torch.full((1, n, 1, 4), 0.5)], dim=2)
    s = MixtureState(
        angles,
        torch.zeros(1, n, 2, dtype=torch.long),
        torch.full((1, n, 2), 0.5),
        torch.ones(1, n, 2),
    )
    a = moved.predict(s, torch.Generator().manual_seed(seed))
    b = still.predict(s, torch.Generator().manual_seed(seed))
    torch.testing.assert_close(a.angles, b.angles)
    assert bool((b.primitive == 0).all())  # without relocation nobody changes
    assert bool((a.primitive[..., 0] == 3).all())
    pos = 5.0 + a.phase[..., 0]  # the far trajectory runs 5 -> 6 over the phase
    assert float((pos - a.angles[..., 0, 0]).abs().max()) < 0.1
    share_down = float((a.primitive[..., 1] == 1).float().mean())
    assert bool(((a.primitive[..., 1] == 0) | (a.primitive[..., 1] == 1)).all())
    assert 0.4 < share_down < 0.6
    with pytest.raises(ConfigError, match="relocate_fraction"):
        MixtureConfig(relocate_fraction=-0.1)


def test_jump_prior_weights_jumped_particles_by_the_proposal_ratio(seed: int) -> None:
    import math

    g = torch.Generator().manual_seed(seed)
    cfg = MixtureConfig(jump_fraction=0.5, jump_prior=0.05, free_mode=False)
    dyn = MixtureDynamics(ramp_model(), cfg)
    s = dyn.predict(dyn.initialize(torch.zeros(2, 2, 4), 400, g), g)
    assert s.jumped is not None and s.jumped.shape == (2, 400, 2)
    share = float(s.jumped.float().mean())
    assert 0.4 < share < 0.6
    fix = dyn.log_weight_correction(s)
    assert fix is not None and fix.shape == (2, 400, 2)
    torch.testing.assert_close(fix[s.jumped], torch.full_like(fix[s.jumped], math.log(0.1)))
    torch.testing.assert_close(fix[~s.jumped], torch.full_like(fix[~s.jumped], math.log(1.9)))
    # jump_prior None (or equal to jump_fraction): the jump is part of the prior.
    for other in (
        MixtureConfig(jump_fraction=0.5),
        MixtureConfig(jump_fraction=0.5, jump_prior=0.5),
    ):
        d2 = MixtureDynamics(ramp_model(), other)
        assert d2.log_weight_correction(d2.predict(s, g)) is None
    with pytest.raises(ConfigError, match="jump_prior"):
        MixtureConfig(jump_prior=0.0)


def test_free_mode_switching_rates_and_velocity(seed: int) -> None:
    cfg = MixtureConfig(free_mode=True, free_enter=0.2, free_leave=0.5, free_velocity_std=0.0,
                        free_position_std=0.0, jump_fraction=0.0, relocate_fraction=0.0)
    dyn = MixtureDynamics(ramp_model(), cfg)
    g = torch.Generator().manual_seed(seed)
    s = dyn.initialize(torch.zeros(1, 2, 4), 4000, g)
    assert s.free is not None and s.velocity is not None
    # the chain starts at its stationary share enter / (enter + leave)
    assert abs(float(s.free.float().mean()) - 0.2 / 0.7) < 0.03
    s = s._replace(velocity=torch.full_like(s.angles, 0.1))
    was_free = s.free
    nxt = dyn.predict(s, g)
    assert nxt.free is not None
    stay = float(nxt.free[was_free].float().mean())
    enter = float(nxt.free[~was_free].float().mean())
    assert abs(stay - 0.5) < 0.05 and abs(enter - 0.2) < 0.04
    # free arms move with their velocity (noise off)
    both = was_free & nxt.free
    torch.testing.assert_close(nxt.angles[both], s.angles[both] + 0.1)
    w = torch.full((1, 4000, 2), 1 / 4000)
    free_p = dyn.free_probs(nxt, w)
    assert free_p is not None
    torch.testing.assert_close(dyn.primitive_probs(nxt, w).sum(-1) + free_p, torch.ones(1, 2))


def test_paper_preset_has_no_free_mode() -> None:
    dyn = MixtureDynamics(ramp_model(), MixtureConfig.paper())
    s = dyn.initialize(torch.zeros(1, 2, 4), 8, torch.Generator().manual_seed(0))
    assert s.free is None and dyn.free_probs(s, torch.full((1, 8, 2), 0.125)) is None
    with pytest.raises(ConfigError, match="free_enter"):
        MixtureConfig(free_enter=1.5)


def test_image_jump_weights_keep_the_prior_share(seed: int) -> None:
    from torchballet.track.contracts import FrameScore

    # A flat likelihood: the proposal re-draws 30% of arms, the prior only 5%; after
    # the importance factors the re-drawn arms must carry 5% of the weight.
    cfg = MixtureConfig(image_jump_fraction=0.3, image_jump_prior=0.05, bank_size=64)
    dyn = MixtureDynamics(ramp_model(), cfg)
    g = torch.Generator().manual_seed(seed)
    prev = dyn.initialize(torch.zeros(2, 2, 4), 4000, g)
    flat = FrameScore(lambda a: torch.zeros(a.shape[:3]), lambda a: torch.zeros_like(a))
    s = dyn.refine(dyn.predict(prev, g), prev, flat, g)
    assert s.image_jumped is not None
    assert abs(float(s.image_jumped.float().mean()) - 0.3) < 0.02
    logw = dyn.log_weight_correction(s)
    assert logw is not None
    w = torch.softmax(logw, dim=1)  # (B, P, A): normalised over particles
    share = (w * s.image_jumped).sum(1)
    assert torch.allclose(share, torch.full_like(share, 0.05), atol=0.01)


def test_image_jump_finds_a_far_pose_in_one_frame(seed: int) -> None:
    from torchballet.track.contracts import FrameScore

    # The frame shows the 'far' primitive's pose (5 -> 6); the particles are at 0.
    cfg = MixtureConfig(image_jump_fraction=0.2, bank_size=64, free_mode=False)
    dyn = MixtureDynamics(ramp_model(), cfg)
    g = torch.Generator().manual_seed(seed)
    prev = dyn.initialize(torch.zeros(1, 2, 4), 512, g)

    def arms(a: torch.Tensor) -> torch.Tensor:
        return -((a - 5.5) ** 2).sum(-1) / (2 * 0.1**2)

    s = dyn.refine(dyn.predict(prev, g), prev, FrameScore(arms, torch.zeros_like), g)
    logw = arms(s.angles) + dyn.log_weight_correction(s)
    w = torch.softmax(logw, dim=1)
    est = torch.einsum("bpa,bpaj->baj", w, s.angles)
    assert torch.allclose(est, torch.full_like(est, 5.5), atol=0.15)
