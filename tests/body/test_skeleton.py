from __future__ import annotations

import pytest
import torch

from tests.data.mocap_texts import write
from torchballet.data import body_from_asf, load_amc, parse_asf, skeleton_fk
from torchballet.errors import ConfigError


def test_skeleton_fk_rest_pose(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {})
    eye = torch.eye(3, dtype=torch.float64)
    for pos, rot in fk.values():
        assert pos.shape == (3,) and rot.shape == (3, 3)
        torch.testing.assert_close(rot, eye)  # C I C^-1 = I everywhere
    # End points add length * direction along the chain.
    want = (
        6 * torch.tensor([0.0, 1, 0])
        + 3.3 * torch.tensor([-0.98, 0.17, 0.1])
        + 5.5 * torch.tensor([-1.0, 0, 0])
    )
    torch.testing.assert_close(fk["rhumerus"][0], want.double())


def test_skeleton_fk_root_motion(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {"root": [1.0, 2.0, 3.0, 0.0, 90.0, 0.0]})
    torch.testing.assert_close(fk["root"][0], torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64))
    # Ry(90) maps -x to +z: the right humerus end (at -x, ahead of the thorax) turns.
    rel = fk["rradius"][0] - fk["rhumerus"][0]
    torch.testing.assert_close(
        rel, torch.tensor([0.0, 0.0, 2.5], dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_skeleton_fk_dof_order(tmp_path):
    # M is the product of the dof rotations, first-listed applied first: Rz Ry Rx.
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    fk = skeleton_fk(sk, {"thorax": [90.0, 90.0, 0.0]})
    # Rx(90) then Ry(90): y -> z -> -x... Ry(90) z = +x.
    end = fk["thorax"][0] - fk["root"][0]
    torch.testing.assert_close(
        end, torch.tensor([6.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_skeleton_fk_cardinality(tmp_path):
    a, m = write(tmp_path)
    clip = load_amc(a, m)
    batched = clip.skeleton.fk()
    for t in range(3):
        one = clip.skeleton.fk(t)
        for b in ("root", "rwrist", "lradius", "hipjoint"):
            assert batched[b][0].shape == (3, 3) and batched[b][1].shape == (3, 3, 3)
            torch.testing.assert_close(batched[b][0][t], one[b][0])
            torch.testing.assert_close(batched[b][1][t], one[b][1])


def test_skeleton_fk_exception(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    with pytest.raises(ConfigError, match="unknown joint"):
        skeleton_fk(sk, {"nose": [1.0]})
    with pytest.raises(ConfigError, match="needs 3 values"):
        skeleton_fk(sk, {"rhumerus": [1.0, 2.0]})


def test_body_from_asf_mini(tmp_path):
    a, _ = write(tmp_path)
    sk = parse_asf(a)
    body = body_from_asf(sk)
    m = 0.0254 / 0.45
    assert body.upper_arm_length == pytest.approx(0.5 * (5.5 + 5.4) * m)
    # Left forearm has no wrist bone: radius only; right adds the wrist.
    assert body.forearm_length == pytest.approx(0.5 * (2.5 + 1.2 + 2.4) * m)
    assert body.shoulder_half_width == pytest.approx(0.5 * (3.3 * 0.98 + 3.5 * 0.98) * m)
    # Left axis stored mirrored: S C_l S equals the right arm's axis here.
    torch.testing.assert_close(
        torch.tensor(body.humerus_axis[1]), torch.tensor(body.humerus_axis[0]), atol=1e-12, rtol=0
    )
    assert body.humerus_direction[1] == pytest.approx((-1.0, 0.0, 0.0))
    # Path input works too.
    assert body_from_asf(a) == body


def test_real_body_from_asf(cmu_dir):
    body = body_from_asf(cmu_dir / "05.asf")
    m = 0.0254 / 0.45
    assert body.upper_arm_length == pytest.approx(0.5 * (5.58976 + 5.41917) * m)
    assert body.forearm_length == pytest.approx(0.5 * (2.4806 + 1.2403 + 2.44373 + 1.22186) * m)
    assert 0.25 < body.upper_arm_length < 0.40 and 0.15 < body.forearm_length < 0.35
    assert 0.12 < body.shoulder_half_width < 0.25
