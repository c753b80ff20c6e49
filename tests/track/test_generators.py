"""One generator per video: draws, grouped draws, resampling, whole tracks alone vs in a batch."""

from __future__ import annotations

import pytest
import torch

from torchballet.errors import ShapeError
from torchballet.track import generators as G
from torchballet.track.resampling import resample_if_needed


def test_dense_draws_per_video(seed):
    gens = [torch.Generator().manual_seed(seed + i) for i in range(3)]
    x = G.randn((3, 4, 2), gens)
    for i in range(3):
        alone = torch.randn((1, 4, 2), generator=torch.Generator().manual_seed(seed + i))
        assert torch.equal(x[i : i + 1], alone)
    u = G.rand((3, 5), gens, torch.float64)
    assert u.dtype == torch.float64 and u.shape == (3, 5)
    k = G.randint(0, 7, (3, 6), gens)
    assert k.dtype == torch.long and int(k.max()) < 7


def test_single_generator_is_plain_torch(seed):
    g1, g2 = torch.Generator().manual_seed(seed), torch.Generator().manual_seed(seed)
    assert torch.equal(G.randn((4, 3), g1), torch.randn((4, 3), generator=g2))
    g1, g2 = torch.Generator().manual_seed(seed), torch.Generator().manual_seed(seed)
    assert torch.equal(G.rand((2, 3), [g1]), torch.rand((2, 3), generator=g2))


def test_dense_draw_exception_batch_mismatch():
    gens = G.video_generators(0, 2)
    with pytest.raises(ShapeError, match="leading dim"):
        G.randn((3, 4), gens)


def test_by_video_groups_rows(seed):
    gens = G.video_generators(seed, 3)
    mask = torch.tensor([[True, False, True], [False, False, False], [True, True, True]])
    counts = G.counts_by_video(mask)
    assert counts == [2, 0, 3]
    rows = torch.arange(9.0).reshape(3, 3)[mask]

    def noisy(x: torch.Tensor, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        return x + torch.rand(x.shape, generator=g), x

    out, same = G.by_video(noisy, counts, gens, rows)
    assert torch.equal(same, rows)
    # Video 2 drew its 3 numbers first from its own generator, as it would alone.
    alone = torch.rand(3, generator=torch.Generator().manual_seed(seed))
    assert torch.equal(out[2:], rows[2:] + alone)
    with pytest.raises(ShapeError):
        G.by_video(noisy, [2, 3], gens, rows)


def test_resample_per_video_only_when_needed(seed):
    gens = G.video_generators(seed, 2)
    lw = torch.zeros(4, 8)  # video 0: rows 0-1 (uniform: no resampling); video 1: rows 2-3
    lw[3, 0] = 20.0  # a peaked row: video 1 resamples both its rows
    idx, new_lw, done = resample_if_needed(lw, 0.5, "multinomial", gens)
    assert done.tolist() == [False, False, False, True]
    assert torch.equal(idx[:2], torch.arange(8).expand(2, 8))
    # Video 0 drew nothing: its generator is where it started.
    assert torch.equal(gens[0].get_state(), torch.Generator().manual_seed(seed).get_state())
    g_alone = torch.Generator().manual_seed(seed)
    alone, _, _ = resample_if_needed(lw[2:], 0.5, "multinomial", g_alone)
    assert torch.equal(idx[2:], alone)


# --------------------------------------------------------------------------- whole tracks


def _model():
    from torchballet.learn.model import MotionModel, Primitive

    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 8).unsqueeze(1)
    prims = []
    for i in range(4):
        a, b = torch.rand(2, 4, generator=g) - 0.5
        kind = "static" if i == 3 else "dynamic"
        mean = a.unsqueeze(0) if kind == "static" else a + (b - a) * t
        prims.append(Primitive(f"p{i}", kind, mean, 0.95 * torch.eye(4), 0.05 * a,
                               0.02 * torch.eye(4), 8.0, 2.0, 0.1))
    trans = torch.rand(4, 4, generator=g)
    return MotionModel(prims, trans / trans.sum(1, keepdim=True), torch.full((4,), 0.25), fps=25.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"dynamics": "constant_velocity"},
        {"factor_arms": False, "resampling": "residual"},
        {"resampling": "multinomial", "ess_threshold": 0.9},
    ],
    ids=["mixture", "cv", "joint-residual", "multinomial"],
)
def test_track_alone_equals_in_batch(kwargs, seed):
    from torchballet.likelihood.angles import AngleLikelihood
    from torchballet.track import Tracker
    from torchballet.track.mixture import MixtureConfig

    model = _model()
    g = torch.Generator().manual_seed(seed)
    obs = 0.4 * torch.randn(3, 12, 2, 4, generator=g).cumsum(1) * 0.2  # three different videos
    init = obs[:, 0]
    cfg = MixtureConfig(relocate_fraction=0.05, jump_fraction=0.02)
    tr = Tracker(model, AngleLikelihood(0.15), n_particles=48, seed=seed, mixture_config=cfg,
                 **kwargs)
    batch = tr.track(obs, init)
    for b in range(3):
        alone = tr.track(obs[b], init[b])
        assert torch.equal(batch.angles[b], alone.angles[0]), b
        assert torch.equal(batch.ess[b], alone.ess[0])
        assert torch.equal(batch.log_evidence[b], alone.log_evidence[0])
    # Batch order does not matter either.
    swapped = tr.track(obs[[2, 0]], init[[2, 0]])
    assert torch.equal(swapped.angles[0], batch.angles[2])
    assert torch.equal(swapped.angles[1], batch.angles[0])
