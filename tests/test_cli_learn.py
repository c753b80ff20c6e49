import argparse

from torchballet.commands import learn as learn_cmd
from torchballet.learn import MotionModel


def _parser():
    p = argparse.ArgumentParser(prog="torchballet")
    sub = p.add_subparsers(dest="command")
    learn_cmd.register(sub)
    return p


def test_cli_learn_synthetic_writes_model_and_plots(tmp_path, capsys):
    out = tmp_path / "model.pt"
    args = _parser().parse_args(
        [
            "learn",
            "synthetic",
            "--out",
            str(out),
            "--plots",
            str(tmp_path / "plots"),
            "--n-sequences",
            "1",
            "--n-moves",
            "6",
            "--n-clusters",
            "16",
            "--n-symbols",
            "12",
            "--seed",
            "5",
        ]
    )
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "vocabulary:" in text and "MotionModel: K=" in text
    model = MotionModel.load(out)
    assert model.n_primitives >= 2
    for name in ("sentences.png", "vocabulary_graph.png", "segmentation.png", "energy.png"):
        f = tmp_path / "plots" / name
        assert f.is_file() and f.stat().st_size > 1000


def test_cli_learn_amc_needs_asf(tmp_path, capsys):
    (tmp_path / "x.amc").write_text(":FULLY-SPECIFIED\n1\n")
    args = _parser().parse_args(["learn", str(tmp_path / "x.amc"), "--out", str(tmp_path / "m.pt")])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs --asf" in err and "x.amc" in err
    assert not (tmp_path / "m.pt").exists()


def test_cli_learn_amc(cmu_dir, tmp_path):
    out = tmp_path / "m.pt"
    args = _parser().parse_args(
        [
            "learn",
            str(cmu_dir / "05_02.amc"),
            "--asf",
            str(cmu_dir / "05.asf"),
            "--out",
            str(out),
            "--n-clusters",
            "16",
            "--n-symbols",
            "12",
        ]
    )
    assert args.func(args) == 0
    assert MotionModel.load(out).fps == 25.0
