from __future__ import annotations

import math

import pytest
import torch

from tests.data.mocap_texts import MINI_ASF, cached_clip
from torchballet.body import ArmBody, euler_xyz, forward_kinematics
from torchballet.body.kinematics import rot_x, rot_y, rot_z
from torchballet.data import body_from_asf, parse_asf, skeleton_fk
from torchballet.errors import ShapeError

ARM_BONES = (("rclavicle", "rhumerus", "rradius"), ("lclavicle", "lhumerus", "lradius"))
S = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)


def unit(x: torch.Tensor) -> torch.Tensor:
    return x / x.norm(dim=-1, keepdim=True)


def random_angles(gen: torch.Generator, *shape: int) -> torch.Tensor:
    return (torch.rand(*shape, 2, 4, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi


def directions_agree(fk, angles, body, tol):
    """Shoulder->elbow and elbow->wrist unit directions: arm FK vs full-skeleton FK.

    The full-skeleton vectors are expressed in the clavicle's global frame (the
    humerus's parent), which is the body frame of :func:`forward_kinematics`.
    """
    pts = forward_kinematics(angles.double(), body)
    worst = 0.0
    for arm, (clav, hum, rad) in enumerate(ARM_BONES):
        g_t = fk[clav][1].transpose(-1, -2)
        upper = (g_t @ (fk[hum][0] - fk[clav][0]).unsqueeze(-1)).squeeze(-1)
        fore = (g_t @ (fk[rad][0] - fk[hum][0]).unsqueeze(-1)).squeeze(-1)
        pairs = ((upper, pts[:, arm, 1] - pts[:, arm, 0]), (fore, pts[:, arm, 2] - pts[:, arm, 1]))
        for ref, got in pairs:
            worst = max(worst, (unit(ref) - unit(got)).abs().max().item())
    assert worst < tol, worst


def test_smoke():
    out = forward_kinematics(torch.zeros(5, 2, 4))
    assert out.shape == (5, 2, 3, 3)
    assert out.dtype == torch.float32


@pytest.mark.parametrize("shape", [(), (3,), (2, 5), (2, 3, 4)])
def test_cardinality(shape):
    gen = torch.Generator().manual_seed(0)
    ang = random_angles(gen, *shape)
    out = forward_kinematics(ang)
    assert out.shape == (*shape, 2, 3, 3)
    flat = forward_kinematics(ang.reshape(-1, 2, 4)).reshape(out.shape)
    torch.testing.assert_close(out, flat)


def test_exception():
    with pytest.raises(ShapeError, match=r"\(\.\.\., 2, 4\)"):
        forward_kinematics(torch.zeros(5, 4))
    with pytest.raises(ShapeError):
        forward_kinematics(torch.zeros(5, 3, 4))
    with pytest.raises(ShapeError):
        forward_kinematics(torch.zeros(2, 3))
    with pytest.raises(ShapeError, match="torch.Tensor"):
        forward_kinematics([[0.0] * 4] * 2)  # type: ignore[arg-type]


def test_dtype():
    assert forward_kinematics(torch.zeros(2, 4, dtype=torch.float64)).dtype == torch.float64
    assert forward_kinematics(torch.zeros(2, 4, dtype=torch.int64)).dtype == torch.float32


def test_rest_pose():
    body = ArmBody()
    out = forward_kinematics(torch.zeros(2, 4, dtype=torch.float64), body)
    w, lu, lf = body.shoulder_half_width, body.upper_arm_length, body.forearm_length
    want = torch.tensor(
        [
            [[-w, 0, 0], [-w - lu, 0, 0], [-w - lu - lf, 0, 0]],
            [[w, 0, 0], [w + lu, 0, 0], [w + lu + lf, 0, 0]],
        ],
        dtype=torch.float64,
    )
    torch.testing.assert_close(out, want, atol=1e-12, rtol=0)


def test_rotations():
    a = torch.tensor([0.3, -1.2], dtype=torch.float64)
    for r in (rot_x(a), rot_y(a), rot_z(a)):
        torch.testing.assert_close(
            r @ r.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand(2, 3, 3)
        )
        torch.testing.assert_close(torch.linalg.det(r), torch.ones(2, dtype=torch.float64))
    e = euler_xyz(torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64))
    want = (
        rot_z(torch.tensor(0.3)).double()
        @ rot_y(torch.tensor(0.2)).double()
        @ rot_x(torch.tensor(0.1)).double()
    )
    torch.testing.assert_close(e, want, atol=1e-6, rtol=0)


def test_bone_lengths(seed):
    gen = torch.Generator().manual_seed(seed)
    body = ArmBody()
    pts = forward_kinematics(random_angles(gen, 64), body)
    torch.testing.assert_close(
        (pts[..., 1, :] - pts[..., 0, :]).norm(dim=-1),
        torch.full((64, 2), body.upper_arm_length, dtype=torch.float64),
    )
    torch.testing.assert_close(
        (pts[..., 2, :] - pts[..., 1, :]).norm(dim=-1),
        torch.full((64, 2), body.forearm_length, dtype=torch.float64),
    )


def test_elbow_moves_only_wrist(seed):
    gen = torch.Generator().manual_seed(seed)
    ang = random_angles(gen, 16)
    bent = ang.clone()
    bent[..., 3] += 0.7
    a, b = forward_kinematics(ang), forward_kinematics(bent)
    torch.testing.assert_close(a[..., :2, :], b[..., :2, :])
    assert (a[..., 2, :] - b[..., 2, :]).norm(dim=-1).min() > 1e-3


@pytest.mark.parametrize("which", ["default", "mini_asf"])
def test_mirror(seed, which, tmp_path):
    # The same stored values on both arms give mirror images: left = S right.
    body = ArmBody()
    if which == "mini_asf":
        (tmp_path / "m.asf").write_text(MINI_ASF)
        body = body_from_asf(tmp_path / "m.asf")
    gen = torch.Generator().manual_seed(seed)
    right = random_angles(gen, 32)[:, 0]
    ang = torch.stack([right, right], dim=1)
    pts = forward_kinematics(ang, body)
    torch.testing.assert_close(pts[:, 1], pts[:, 0] * S, atol=1e-12, rtol=0)


def test_mirror_raw_amc(tmp_path):
    # Raw AMC values (rx, ry, rz) on the right and (rx, -ry, -rz) on the left are
    # mirror-symmetric in the full skeleton; the stored angles are then equal.
    gen = torch.Generator().manual_seed(0)
    (tmp_path / "m.asf").write_text(MINI_ASF)
    sk = parse_asf(tmp_path / "m.asf")
    deg = (torch.rand(10, 4, generator=gen, dtype=torch.float64) * 2 - 1) * 90
    vals = {
        "rhumerus": deg[:, :3],
        "rradius": deg[:, 3:],
        "lhumerus": deg[:, :3] * torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64),
        "lradius": deg[:, 3:],
    }
    fk = skeleton_fk(sk, vals)
    for (_, rh, rr), (_, lh, lr) in [ARM_BONES]:
        # Directions only: the mini skeleton's two arms differ in length.
        r_el = unit(fk[rr][0] - fk[rh][0])
        l_el = unit(fk[lr][0] - fk[lh][0])
        torch.testing.assert_close(l_el, r_el * S, atol=1e-12, rtol=0)


def test_gradcheck():
    gen = torch.Generator().manual_seed(0)
    ang = random_angles(gen, 3).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: forward_kinematics(a, ArmBody()), (ang,))


def test_matches_skeleton_fk_mini(tmp_path, seed):
    # Random values on every joint (root, thorax and clavicles move too).
    gen = torch.Generator().manual_seed(seed)
    (tmp_path / "m.asf").write_text(MINI_ASF)
    sk = parse_asf(tmp_path / "m.asf")
    vals = {
        j: (torch.rand(50, len(sk.dof(j)), generator=gen, dtype=torch.float64) * 2 - 1) * 170
        for j in sk.joints
        if sk.dof(j)
    }
    mirror = torch.tensor([1.0, -1.0, -1.0, 1.0], dtype=torch.float64)
    angles = torch.stack(
        [
            torch.cat([vals["rhumerus"], vals["rradius"]], -1),
            torch.cat([vals["lhumerus"], vals["lradius"]], -1) * mirror,
        ],
        dim=1,
    ).deg2rad()
    directions_agree(skeleton_fk(sk, vals), angles, body_from_asf(sk), tol=1e-9)


@pytest.mark.parametrize("subject, trial", [("05", "05_02"), ("86", "86_01")])
def test_matches_skeleton_fk_real(cmu_dir, subject, trial):
    clip = cached_clip(cmu_dir / f"{subject}.asf", cmu_dir / f"{trial}.amc")
    body = body_from_asf(clip.skeleton.asf)
    # float32 angles against the float64 text values: ~1e-7.
    directions_agree(clip.skeleton.fk(), clip.angles, body, tol=1e-4)


def test_wrist_bone_continues_radius(cmu_dir):
    # The CMU wrist bone lies along the radius, so the forearm length may include it.
    clip = cached_clip(cmu_dir / "05.asf", cmu_dir / "05_02.amc")
    fk = clip.skeleton.fk(slice(None, None, 7))
    for side in "rl":
        a = unit(fk[f"{side}radius"][0] - fk[f"{side}humerus"][0])
        b = unit(fk[f"{side}wrist"][0] - fk[f"{side}radius"][0])
        assert (a - b).abs().max() < 1e-6


def test_default_body_is_cmu_05(cmu_dir):
    body = body_from_asf(cmu_dir / "05.asf")
    ref = ArmBody()
    for name in ("humerus_axis", "radius_axis"):
        torch.testing.assert_close(
            torch.tensor(getattr(body, name)), torch.tensor(getattr(ref, name)), atol=1e-9, rtol=0
        )
    for name in ("humerus_direction", "radius_direction"):
        torch.testing.assert_close(
            torch.tensor(getattr(body, name)), torch.tensor(getattr(ref, name)), atol=1e-4, rtol=0
        )
    assert body.shoulder_half_width == pytest.approx(ref.shoulder_half_width, abs=0.01)


@pytest.mark.parametrize(
    "device",
    [
        "cpu",
        pytest.param(
            "cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
        ),
    ],
)
def test_device(device):
    ang = torch.zeros(3, 2, 4, device=device)
    assert forward_kinematics(ang).device.type == device
