import pytest
import torch

from torchballet.body import ArmBody, Camera
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel, Primitive
from torchballet.synth import random_walk, synthesize_video


def _toy_model() -> MotionModel:
    j = 4
    up = torch.linspace(0, 1, 10).unsqueeze(1).repeat(1, j)
    prims = [
        Primitive(
            "ab", "dynamic", up, torch.eye(j), torch.zeros(j), 0.01 * torch.eye(j), 10.0, 1.0
        ),
        Primitive(
            "ba",
            "dynamic",
            up.flip(0),
            torch.eye(j),
            torch.zeros(j),
            0.01 * torch.eye(j),
            10.0,
            1.0,
        ),
    ]
    trans = torch.tensor([[0.0, 1.0], [1.0, 0.0]])
    return MotionModel(prims, trans, torch.tensor([1.0, 0.0]), fps=25.0)


def test_random_walk_shape_and_determinism():
    m = _toy_model()
    a = random_walk(m, 50, generator=torch.Generator().manual_seed(3))
    b = random_walk(m, 50, generator=torch.Generator().manual_seed(3))
    c = random_walk(m, 50, generator=torch.Generator().manual_seed(4))
    assert a.shape == (50, 2, 4)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_random_walk_follows_transitions():
    # The toy model alternates up and down ramps: the walk must rise then fall.
    a = random_walk(_toy_model(), 20, generator=torch.Generator().manual_seed(0))[:, 0, 0]
    assert a[:8].diff().mean() > 0
    assert a[11:19].diff().mean() < 0


def test_random_walk_coupled():
    a = random_walk(_toy_model(), 30, generator=torch.Generator().manual_seed(1), coupled=True)
    assert torch.equal(a[:, 0], a[:, 1])


def test_random_walk_bad_length():
    with pytest.raises(ConfigError, match="n_frames"):
        random_walk(_toy_model(), 0)


def test_synthesize_video_smoke():
    body = ArmBody()
    cam = Camera.fit_to_image(body, 60, 80)
    v = synthesize_video(_toy_model(), 4, body=body, camera=cam, height=60, width=80, seed=2)
    assert v.frames.shape == (4, 3, 60, 80)
    assert v.angles.shape == (4, 2, 4)
    assert v.keypoints.shape == (4, 2, 3, 2)
    assert 0.0 <= float(v.frames.min()) and float(v.frames.max()) <= 1.0
