"""Tests of torchballet.report.primitive_figures."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from torchballet.errors import ConfigError
from torchballet.learn import fit
from torchballet.report.primitive_figures import plot_primitives


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    t = torch.linspace(0, 12.56, 300)
    x = torch.stack([t.sin(), t.cos(), 0 * t, (t / 2).sin() ** 2], 1)
    return fit([x, x], fps=25.0, n_clusters=8, n_symbols=4)


def test_plot_primitives_writes_png(model, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = plot_primitives(model, tmp_path / "sub" / "prims.png", n_poses=3)
    assert out.is_file() and out.stat().st_size > 1000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_primitives_subset_and_names(model, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    names = [f"p{k}" for k in range(model.n_primitives)]
    out = plot_primitives(model, tmp_path / "one.png", names=names, primitives=[0])
    assert out.is_file()


def test_plot_primitives_errors(model, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError):
        plot_primitives(model, tmp_path / "x.png", n_poses=0)
    with pytest.raises(ConfigError):
        plot_primitives(model, tmp_path / "x.png", names=["a"] * (model.n_primitives + 1))
    with pytest.raises(ConfigError):
        plot_primitives(model, tmp_path / "x.png", primitives=[model.n_primitives])
