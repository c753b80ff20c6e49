from __future__ import annotations

import math
from typing import NamedTuple

import torch

from torchballet.track.filter import condensation_step, gather_particles, reweight


class Toy(NamedTuple):
    x: torch.Tensor  # (B, P, 1)
    tag: torch.Tensor  # (B, P)


def test_gather_particles() -> None:
    s = Toy(torch.arange(6.0).view(1, 6, 1).repeat(2, 1, 1), torch.arange(6).repeat(2, 1))
    idx = torch.tensor([[5, 5, 0, 1, 2, 3], [0, 0, 0, 0, 0, 0]])
    out = gather_particles(s, idx)
    assert isinstance(out, Toy)
    assert out.x[0, :, 0].tolist() == [5, 5, 0, 1, 2, 3]
    assert out.tag[1].tolist() == [0] * 6


def test_reweight_normalises_and_flags() -> None:
    prior = torch.log(torch.tensor([[0.5, 0.5, 0.0], [0.2, 0.3, 0.5], [0.2, 0.3, 0.5]]))
    ll = torch.tensor(
        [[0.0, math.log(3.0), 5.0], [-math.inf] * 3, [float("nan"), 0.0, float("nan")]]
    )
    post, ev, degen = reweight(prior, ll)
    assert degen.tolist() == [False, True, False]
    assert not torch.isnan(post).any() and not torch.isnan(ev).any()
    assert torch.allclose(post[0].exp(), torch.tensor([0.25, 0.75, 0.0]))
    assert torch.allclose(post[1].exp(), torch.tensor([0.2, 0.3, 0.5]))  # prior kept
    assert torch.allclose(post[2].exp(), torch.tensor([0.0, 1.0, 0.0]))
    assert ev[1] == 0.0
    assert torch.isclose(ev[0], torch.tensor(math.log(0.5 * 1 + 0.5 * 3)))


def test_gaussian_posterior_matches_conjugate(seed: int) -> None:
    # x ~ N(0, 1), y | x ~ N(x, 1): posterior mean y / 2, variance 1/2.
    g = torch.Generator().manual_seed(seed)
    b, p = 3, 8000
    y = torch.tensor([-1.0, 0.5, 2.0])
    s = Toy(
        torch.randn(b, p, 1, generator=g, dtype=torch.float64), torch.zeros(b, p, dtype=torch.long)
    )
    res = condensation_step(
        s,
        torch.zeros(b, p, dtype=torch.float64),
        log_likelihood=lambda st: -0.5 * (st.x[..., 0] - y.double().unsqueeze(1)) ** 2,
        ess_threshold=0.0,
        generator=g,
    )
    w = res.log_weights.exp()
    mean = (w * res.state.x[..., 0]).sum(1)
    assert torch.allclose(mean, y.double() / 2, atol=0.05)
    assert not res.resampled.any()


def test_step_resamples_predicts_and_recovers(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    b, p = 2, 256
    s = Toy(torch.randn(b, p, 1, generator=g), torch.arange(p).repeat(b, 1))
    lw = torch.full((b, p), -math.log(p))

    def move(st: Toy) -> Toy:
        return Toy(st.x + 0.1 * torch.randn(st.x.shape, generator=g), st.tag)

    def dead_first(st: Toy) -> torch.Tensor:
        ll = -0.5 * (st.x[..., 0] / 0.3) ** 2
        ll[0] = -math.inf  # video 0 loses every particle this frame
        return ll

    res = condensation_step(s, lw, log_likelihood=dead_first, predict=move, generator=g)
    assert res.degenerate.tolist() == [True, False]
    assert res.resampled.tolist() == [False, True]
    assert torch.allclose(res.log_weights[0], lw[0])
    assert torch.isclose(res.ess[0], torch.tensor(float(p)))
    # the resampled row's particles are copies of the weighted ones
    assert set(res.next_state.tag[1].tolist()) <= set(res.state.tag[1].tolist())
    assert not torch.equal(res.state.x, s.x)  # predicted
    # next frame: finite likelihoods again, the filter recovers
    res2 = condensation_step(
        res.next_state,
        res.next_log_weights,
        log_likelihood=lambda st: -0.5 * (st.x[..., 0] / 0.3) ** 2,
        predict=move,
        generator=g,
    )
    assert not res2.degenerate.any()
    assert torch.isfinite(res2.log_weights).any(1).all()
    assert not torch.isnan(res2.log_weights).any()
    assert torch.isfinite(res2.log_evidence).all()


def test_deterministic_by_seed() -> None:
    def run(seed: int) -> torch.Tensor:
        g = torch.Generator().manual_seed(seed)
        s = Toy(torch.randn(2, 64, 1, generator=g), torch.zeros(2, 64, dtype=torch.long))
        res = condensation_step(
            s,
            torch.zeros(2, 64),
            log_likelihood=lambda st: -(st.x[..., 0] ** 2) * 10,
            ess_threshold=1.0,
            generator=g,
        )
        return res.next_state.x

    assert torch.equal(run(4), run(4))
    assert not torch.equal(run(4), run(5))


class ArmToy(NamedTuple):
    x: torch.Tensor  # (B, P, A, 1)
    tag: torch.Tensor  # (B, P, A)


def test_gather_particles_per_arm() -> None:
    s = ArmToy(torch.arange(8.0).view(1, 4, 2, 1), torch.arange(8).view(1, 4, 2))
    idx = torch.tensor([[[3, 0], [3, 0], [2, 1], [2, 1]]])
    out = gather_particles(s, idx)
    assert out.tag[0, :, 0].tolist() == [6, 6, 4, 4]
    assert out.tag[0, :, 1].tolist() == [1, 1, 3, 3]
    assert torch.equal(out.x[..., 0], out.tag.float())


def test_condensation_step_weights_arms_separately(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    b, p = 2, 4000
    # arm 0 sees y0, arm 1 sees y1: each arm's posterior mean is its own y / 2
    y = torch.tensor([[1.0, -2.0], [0.0, 1.5]], dtype=torch.float64)  # (B, A)
    s = ArmToy(torch.randn(b, p, 2, 1, generator=g, dtype=torch.float64), torch.zeros(b, p, 2))

    def ll(st: ArmToy) -> torch.Tensor:
        out = -0.5 * (st.x[..., 0] - y.unsqueeze(1)) ** 2
        out[1, :, 1] = -math.inf  # video 1, arm 1: degenerate
        return out

    res = condensation_step(
        s,
        torch.zeros(b, p, 2, dtype=torch.float64),
        log_likelihood=ll,
        ess_threshold=0.5,
        generator=g,
    )
    assert res.log_weights.shape == (b, p, 2)
    assert res.ess.shape == res.degenerate.shape == res.resampled.shape == (b, 2)
    assert res.degenerate.tolist() == [[False, False], [False, True]]
    mean = (res.log_weights.exp() * res.state.x[..., 0]).sum(1)
    assert torch.allclose(mean[0], y[0] / 2, atol=0.06)
    assert torch.isclose(mean[1, 0], y[1, 0] / 2, atol=0.06)
    assert not torch.isnan(res.next_log_weights).any()
    assert torch.isfinite(res.log_evidence).all() and res.log_evidence.shape == (b,)
