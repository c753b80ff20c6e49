"""Hold symbols of torchballet.learn.quantize.symbolize (one letter per held pose)."""

from __future__ import annotations

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.learn.quantize import SYMBOLS, symbolize

POSES = torch.tensor([[0.0, 0.0, 0.0, 0.0], [1.2, 0.3, -0.5, 0.8], [-0.4, 1.1, 0.6, 1.5]])


def _dance(
    seed: int, plan: list[int], move: int = 15
) -> tuple[torch.Tensor, list[tuple[int, int, int]]]:
    """Holds at POSES[plan[i]] (20-35 frames) joined by ``move``-frame moves; held spans."""
    g = torch.Generator().manual_seed(seed)
    chunks, held, t = [], [], 0
    for i, p in enumerate(plan):
        n = int(torch.randint(20, 36, (), generator=g))
        pose = POSES[p] + 0.03 * torch.randn(4, generator=g)
        chunks.append(pose.expand(n, 4))
        held.append((t, t + n, p))
        t += n
        if i + 1 < len(plan):
            s = (1 - torch.cos(torch.linspace(0, 1, move) * torch.pi))[:, None] / 2
            chunks.append(pose + s * (POSES[plan[i + 1]] - pose))
            t += move
    x = torch.cat(chunks) + 0.005 * torch.randn(t, 4, generator=g)
    return x, held


def test_each_held_pose_is_one_letter(seed: int) -> None:
    plans = [[0, 1, 2, 0, 1, 0], [2, 1, 0, 2, 0, 1]]
    data = [_dance(seed * 10 + i, p) for i, p in enumerate(plans)]
    sym = symbolize(
        [x for x, _ in data], n_clusters=12, n_symbols=6, hold_speed=0.1, refine_iter=20
    )
    n_hold = sym.centers.shape[0] - 6
    assert n_hold == 3  # three poses, each its own symbol
    letter_of: dict[int, set[str]] = {0: set(), 1: set(), 2: set()}
    for (_, held), lab in zip(data, sym.labels):
        for a, b, p in held:
            core = lab[a + 5 : b - 5]  # inside the hold
            assert core.unique().numel() == 1, (a, b, core.unique())
            # its centre is the held pose (a hold symbol, not an FCM centre)
            assert float((sym.centers[int(core[0])] - POSES[p]).norm()) < 0.1
            letter_of[p].add(SYMBOLS[int(core[0])])
    assert all(len(v) == 1 for v in letter_of.values())
    assert len(set().union(*letter_of.values())) == 3
    # memberships: one-hot at held frames, rows still sum to one
    for u in sym.memberships:
        assert torch.allclose(u.sum(1), torch.ones(u.shape[0], dtype=u.dtype), atol=1e-5)


def test_repeated_moves_spell_the_same_string(seed: int) -> None:
    x, held = _dance(seed, [0, 1, 0, 1, 0, 1, 0], move=30)
    sym = symbolize([x], n_clusters=12, n_symbols=6, hold_speed=0.1)
    sent = sym.sentences[0]
    hold_letters = {SYMBOLS[int(sym.labels[0][(a + b) // 2])] for a, b, _ in held}
    assert len(hold_letters) == 2
    moves, cur = [], ""
    for ch in sent:
        if ch in hold_letters:
            if cur:
                moves.append(cur)
            cur = ""
        else:
            cur += ch
    assert len(moves) == 6
    assert len(set(moves[0::2])) == 1 and len(set(moves[1::2])) == 1  # 0->1 and 1->0


def test_without_holds_unchanged() -> None:
    x, _ = _dance(0, [0, 1, 2])
    a = symbolize([x], n_clusters=10, n_symbols=5)
    b = symbolize([x], n_clusters=10, n_symbols=5, hold_speed=0.0)
    assert a.sentences == b.sentences and torch.equal(a.centers, b.centers)


@pytest.mark.parametrize("kwargs", [{"hold_speed": -0.1}, {"hold_min": 0}, {"hold_distance": -1.0}])
def test_hold_options_errors(kwargs: dict) -> None:
    x, _ = _dance(0, [0, 1])
    with pytest.raises(ConfigError):
        symbolize([x], n_clusters=8, n_symbols=4, **kwargs)


def test_fit_with_hold_symbols_keeps_holds_out_of_words(seed: int) -> None:
    from torchballet.learn import fit
    from torchballet.learn.estimator import _vocabulary  # the vocabulary fit uses

    x, _ = _dance(seed, [0, 1, 0, 1, 0, 2, 0, 2, 0], move=30)
    sym = symbolize([x], n_clusters=12, n_symbols=6, hold_speed=0.1)
    holds = [SYMBOLS[k] for k in sym.hold_symbols]
    assert len(holds) == 3
    model = fit([x, x], fps=25.0, n_clusters=12, n_symbols=6, symbol_holds=True)
    from torchballet.learn.estimator import FitConfig

    voc = _vocabulary(sym.sentences, holds, FitConfig(symbol_holds=True))
    assert ["".join(p) for p in voc.parses] == sym.sentences
    for w in voc.words:
        assert len(w) == 1 or not any(h in w for h in holds), w
    assert model.n_primitives >= 3
