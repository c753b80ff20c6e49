import pytest
import torch

from torchballet._warp import interp_rows, time_warp


def test_time_warp_smoke_and_cardinality():
    m = torch.randn(7, 4, dtype=torch.float64)
    for n in (1, 2, 7, 20):
        out = time_warp(m, n)
        assert out.shape == (n, 4) and out.dtype == m.dtype
        assert torch.equal(out[0], m[0])
    assert torch.allclose(time_warp(m, 20)[-1], m[-1])
    assert torch.equal(time_warp(m, 7), m)  # same length: unchanged


def test_time_warp_matches_numpy_interp(seed):
    import numpy as np

    g = torch.Generator().manual_seed(seed)
    m = torch.randn(9, 3, generator=g, dtype=torch.float64)
    n = 23
    x = np.linspace(0, 8, n)
    want = np.stack([np.interp(x, np.arange(9), m[:, j].numpy()) for j in range(3)], 1)
    assert torch.allclose(time_warp(m, n), torch.from_numpy(want), atol=1e-12)


def test_time_warp_one_row_holds():
    m = torch.tensor([[1.0, 2.0]])
    assert torch.equal(time_warp(m, 4), m.expand(4, 2))


def test_interp_rows_clamps_and_respects_upper():
    t = torch.arange(10.0).view(5, 2)  # rows [0,1], [2,3], ...
    out = interp_rows(t, torch.tensor([0.0, 1.5, 10.0]))
    assert out.tolist() == [[0.0, 1.0], [3.0, 4.0], [8.0, 9.0]]
    # a per-position last row: position 3.5 with upper 2 reads row 2
    out = interp_rows(t, torch.tensor([3.5, 0.5]), torch.tensor([2, 4]))
    assert out.tolist() == [[4.0, 5.0], [1.0, 2.0]]
    # trailing dimensions of the table are kept
    cube = torch.arange(24.0).view(4, 2, 3)
    assert interp_rows(cube, torch.tensor([[0.5]])).shape == (1, 1, 2, 3)


def test_interp_rows_gradcheck():
    t = torch.randn(6, 2, dtype=torch.float64, requires_grad=True)
    pos = torch.tensor([0.3, 2.7, 4.9], dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda x: interp_rows(x, pos), (t,))


@pytest.mark.parametrize("n", [1, 5])
def test_time_warp_module_users_agree(n):
    # the model's sampling and the segmentation read mean trajectories the same way
    from torchballet.learn.refine import resample_segments

    m = torch.randn(6, 4, dtype=torch.float64)
    got, _ = resample_segments(m, torch.tensor([0]), torch.tensor([6]), torch.tensor([n]))
    assert torch.allclose(got[0, :n], time_warp(m, n), atol=1e-12)
