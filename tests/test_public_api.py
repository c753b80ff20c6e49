from __future__ import annotations

import torchballet


def test_top_level_names_resolve() -> None:
    for name in torchballet.__all__:
        assert hasattr(torchballet, name), name
    assert issubclass(torchballet.ParseError, torchballet.TorchballetError)
    assert issubclass(torchballet.InitializationError, torchballet.TorchballetError)
    assert "InitializationError" in torchballet.errors.__all__


def test_reprs_are_short() -> None:
    import torch

    from torchballet.learn.model import Primitive

    prim = Primitive("a", "dynamic", torch.zeros(5, 4), torch.eye(4), torch.zeros(4),
                     0.01 * torch.eye(4), 5.0, 1.0)
    model = torchballet.MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=30.0)
    tr = torchballet.Tracker(model, torchballet.AngleLikelihood(0.1), n_particles=16)
    assert "0x" not in repr(tr) and len(repr(tr)) < 200
    res = tr.track(torch.zeros(4, 2, 4), torch.zeros(2, 4))
    assert "tensor(" not in repr(res) and len(repr(res)) < 200
