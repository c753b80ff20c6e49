import pytest

from tests.learn.test_refine import _piecewise
from torchballet.errors import ShapeError
from torchballet.learn.instances import initial_segments


def test_initial_segments_smoke_static_cut():
    # "ab" word then "c": a is long (a held pose), b short, c long
    runs = [[(0, 20, 0), (20, 25, 1), (25, 50, 2)]]
    init = initial_segments(runs, ["abc"], [["ab", "c"]], [50], fps=25.0)
    names = [init.names[k] for _, _, k in init.segments[0]]
    assert names == ["static:a", "b", "static:c"]
    assert init.segments[0][0][:2] == (0, 20) and init.segments[0][-1][1] == 50
    assert init.kinds[init.names.index("b")] == "dynamic"


def test_initial_segments_short_runs_stay_dynamic():
    runs = [[(0, 5, 0), (5, 10, 1), (10, 15, 0), (15, 20, 1)]]
    init = initial_segments(runs, ["abab"], [["ab", "ab"]], [20], fps=25.0)
    assert init.names == ["ab"] and init.kinds == ["dynamic"]
    assert init.segments[0] == [(0, 10, 0), (10, 20, 0)]


def test_initial_segments_group_moves_names_by_poses():
    runs = [[(0, 20, 0), (20, 24, 1), (24, 28, 2), (28, 50, 3)]]
    init = initial_segments(runs, ["abcd"], [["a", "b", "c", "d"]], [50], 25.0, group_moves=True)
    names = [init.names[k] for _, _, k in init.segments[0]]
    assert names == ["static:a", "move:a->d", "static:d"]


def test_initial_segments_trim_moves_boundary_to_onset():
    seqs, truth = _piecewise(0, n_seq=1, noise=0.005)
    segs = truth[0][:-1]  # end on a hold
    x = seqs[0][: segs[-1][1]]
    # one run per true segment, but the holds' runs swallow 5 frames of each move
    runs = []
    for j, (s, e, k) in enumerate(segs):
        if k >= 2:
            runs.append((max(0, s - 5), e + 5 if j < len(segs) - 1 else e, 0))
        else:
            runs.append((s + 5, e - 5, 1))
    sent = "".join("x" if k >= 2 else "m" for _, _, k in segs)
    init = initial_segments([runs], [sent], [list(sent)], [x.shape[0]], 25.0, sequences=[x])
    got = [s for s, _, _ in init.segments[0][1:]]
    want = [s for s, _, _ in segs[1:]]
    assert len(got) == len(want)
    assert max(abs(a - b) for a, b in zip(got, want)) <= 3
    # without the data the runs' boundaries stay where they were, 5 frames off
    plain = initial_segments([runs], [sent], [list(sent)], [x.shape[0]], 25.0)
    assert max(abs(s - b) for (s, _, _), b in zip(plain.segments[0][1:], want)) == 5


def test_initial_segments_exceptions():
    with pytest.raises(ShapeError):
        initial_segments([[(0, 5, 0)]], ["ab"], [["ab"]], [5], 25.0)
    with pytest.raises(ShapeError, match="does not spell"):
        initial_segments([[(0, 5, 0), (5, 9, 1)]], ["ab"], [["ba"]], [9], 25.0)
    with pytest.raises(ShapeError):
        initial_segments([], ["a"], [["a"]], [3], 25.0)
