from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from torchballet.commands import clean as clean_cmd
from torchballet.commands.clean import parse_frame_ranges
from torchballet.data import load_amc, parse_asf
from torchballet.errors import ConfigError
from torchballet.learn.model import MotionModel, Primitive

ARM = ("rhumerus", "rradius", "lhumerus", "lradius")
N_FRAMES = 120  # one second at 120 fps


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="torchballet")
    sub = p.add_subparsers(dest="command")
    clean_cmd.register(sub)
    return p


def _run(argv: list[str]) -> int:
    args = _parser().parse_args(["clean", *argv])
    return int(args.func(args))


@pytest.fixture()
def files(cmu_dir: Path, tmp_path: Path) -> dict[str, Path]:
    """The first second of 05_02 (120 fps) with nan arm values, its ASF, a model file.

    File frames 40-54 (indices 39-53) lack the right humerus and left radius, frame 80
    (index 79) the left humerus ry.
    """
    lines = (cmu_dir / "05_02.amc").read_text(encoding="latin-1").splitlines(keepends=True)
    end = next(i for i, ln in enumerate(lines) if ln.strip() == str(N_FRAMES + 1))
    frame = 0
    out = []
    for ln in lines[:end]:
        toks = ln.split()
        if len(toks) == 1 and toks[0].isdigit():
            frame = int(toks[0])
        elif toks and 40 <= frame < 55 and toks[0] in ("rhumerus", "lradius"):
            ln = toks[0] + " nan" * (len(toks) - 1) + "\n"  # a 15-frame gap
        elif toks and frame == 80 and toks[0] == "lhumerus":
            ln = f"lhumerus {toks[1]} NaN {toks[3]}\n"  # one dof missing
        out.append(ln)
    amc = tmp_path / "gappy.amc"
    amc.write_text("".join(out), encoding="latin-1")
    t = torch.linspace(0, 1, 20).unsqueeze(1)
    mean = torch.cat([0.3 * t, 0.2 * t, -0.2 * t, 0.5 * t], 1)
    eye = torch.eye(4)
    prim = Primitive("move", "dynamic", mean, eye, mean[1] - mean[0], 0.01 * eye, 60.0, 10.0)
    model = MotionModel([prim], torch.ones(1, 1), torch.ones(1), fps=120.0)
    model.save(tmp_path / "m.pt")
    return {"amc": amc, "asf": cmu_dir / "05.asf", "model": tmp_path / "m.pt", "dir": tmp_path}


def _base(files: dict[str, Path], out: Path) -> list[str]:
    return [
        str(files["amc"]),
        "--asf",
        str(files["asf"]),
        "--model",
        str(files["model"]),
        "--out",
        str(out),
        "--particles",
        "64",
        "--noise-deg",
        "1",
    ]


def test_clean_amc_fills_gaps_keeps_other_joints(files, capsys) -> None:
    out = files["dir"] / "clean.amc"
    assert _run(_base(files, out)) == 0
    assert "cleaned 120 frames (16 with missing arm values)" in capsys.readouterr().out
    sk = parse_asf(files["asf"])
    cleaned = load_amc(sk, out)
    truth = load_amc(sk, files["asf"].parent / "05_02.amc")
    assert cleaned.n_frames == N_FRAMES and torch.isfinite(cleaned.angles).all()
    # Every other joint keeps its values exactly (their lines are copied byte for byte).
    got, ref = cleaned.skeleton.motion.values, truth.skeleton.motion.values
    for joint, values in got.items():
        if joint not in ARM:
            assert torch.equal(values, ref[joint][:N_FRAMES]), joint
    # The gap is filled near the truth and the seen frames stay near their values.
    err = (cleaned.angles - truth.angles[:N_FRAMES]).abs()
    assert float(err[39:54].amax()) < math.radians(15)
    assert float(err[:39].amax()) < math.radians(5)
    # The lines of other joints are identical text.
    a = [ln for ln in out.read_text(encoding="latin-1").splitlines() if ln.split()[:1] != []]
    b = [ln for ln in files["amc"].read_text(encoding="latin-1").splitlines()]
    assert [x for x in a if x.split()[0] not in ARM] == [x for x in b if x.split()[0] not in ARM]


def test_clean_fill_only_keeps_seen_values(files) -> None:
    out = files["dir"] / "fill.amc"
    assert _run([*_base(files, out), "--fill-only", "--missing", "100-104"]) == 0
    sk = parse_asf(files["asf"])
    cleaned = load_amc(sk, out).angles
    src = load_amc(sk, files["asf"].parent / "05_02.amc").angles[:N_FRAMES]
    seen = torch.ones(N_FRAMES, dtype=torch.bool)
    seen[39:54] = False
    seen[79] = False
    seen[99:104] = False  # file frames 100-104
    torch.testing.assert_close(cleaned[seen], src[seen], atol=1e-5, rtol=0)
    assert not torch.allclose(cleaned[99:104], src[99:104], atol=1e-6)


def test_clean_npz(files) -> None:
    out = files["dir"] / "clean.npz"
    assert _run(_base(files, out)) == 0
    with np.load(out) as z:
        assert z["angles"].shape == (N_FRAMES, 2, 4) and np.isfinite(z["angles"]).all()
        assert z["missing"][39:54, 0, :3].all() and z["missing"][79, 1, 1]
        assert not z["missing"][79, 1, 0] and not z["missing"][38].any()
        assert np.isnan(z["observed"][39:54, 0, :3]).all()
        assert z["std"][46, 0, 0] > z["std"][20, 0, 0]  # less sure inside the gap
        assert z["frame_numbers"][0] == 1 and float(z["fps"]) == 120.0
        assert z["primitive_probs"].shape == (N_FRAMES, 2, 1)


def test_clean_refuses_to_overwrite(files, capsys) -> None:
    out = files["dir"] / "o.amc"
    out.write_text("keep me")
    assert _run(_base(files, out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already exists" in err and "--overwrite" in err
    assert out.read_text() == "keep me"
    assert _run([*_base(files, out), "--overwrite"]) == 0
    assert out.read_text().startswith("#!OML:ASF")
    assert not list(files["dir"].glob(".o.amc.tmp-*"))


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--missing", "12-x"], "--missing"),
        (["--missing", "5000-5010"], "no such frames"),
    ],
)
def test_clean_bad_options(files, capsys, extra, message) -> None:
    out = files["dir"] / "bad.amc"
    assert _run([*_base(files, out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith("torchballet clean: error:")
    assert not out.exists()


def test_clean_bad_inputs(files, capsys) -> None:
    d = files["dir"]
    assert _run([*_base(files, d / "x.txt")]) == 2
    assert ".amc or .npz" in capsys.readouterr().err
    missing = [str(d / "none.amc"), *_base(files, d / "y.amc")[1:]]
    assert _run(missing) == 2
    assert "none.amc" in capsys.readouterr().err
    # nan in a joint the model does not cover: refused with the file and line.
    text = files["amc"].read_text(encoding="latin-1").replace("lowerback -18.546", "lowerback nan")
    other = d / "other.amc"
    other.write_text(text, encoding="latin-1")
    assert _run([str(other), *_base(files, d / "z.amc")[1:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "other.amc:6" in err and "lowerback" in err
    # A malformed frame names the original file, not a temporary copy.
    broken = d / "broken.amc"
    broken.write_text(text.replace("lowerback nan", "lowerback 1 2"), encoding="latin-1")
    assert _run([str(broken), *_base(files, d / "w.amc")[1:]]) == 2
    err = capsys.readouterr().err
    assert "broken.amc:6" in err and "tmp" not in err.split(":")[1]
    assert not any(d.glob("[xyzw].amc"))


def test_clean_input_is_not_the_output(files, capsys) -> None:
    assert _run([*_base(files, files["amc"]), "--overwrite"]) == 2
    assert "input file" in capsys.readouterr().err


def test_parse_frame_ranges() -> None:
    assert parse_frame_ranges("1-3,7, 9-9") == [(1, 3), (7, 7), (9, 9)]
    assert parse_frame_ranges(None) == []
    with pytest.raises(ConfigError):
        parse_frame_ranges("3-1")
