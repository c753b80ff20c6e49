"""The scripts stay thin shells over torchballet.evaluate (read as text, never run here).

Their logic is tested through the package (tests/evaluate/); these checks keep the
evaluation logic from creeping back into scripts/.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

_DIR = Path(__file__).resolve().parents[2] / "scripts"
#: The scripts checked here (others join the list once they are shells too).
NAMES = ("eval_cmu_video", "eval_learn", "eval_track", "eval_worlds", "study_likelihood_peak",
         "study_words", "eval_segmentation", "study_behaviours")
SCRIPTS = [_DIR / f"{n}.py" for n in NAMES]


def test_the_scripts_exist() -> None:
    assert all(p.is_file() for p in SCRIPTS)


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.name)
def test_script_is_a_thin_shell(path: Path) -> None:
    text = path.read_text()
    assert len(text.splitlines()) <= 130, f"{path.name} is not a thin shell"
    tree = ast.parse(text)
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert any(m.startswith("torchballet.evaluate") for m in modules), path.name
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert funcs == ["main"], f"{path.name} defines {funcs}: move logic to torchballet.evaluate"
    assert not [n for n in tree.body if isinstance(n, ast.ClassDef)]


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.name)
def test_no_private_lost_frame_rule_or_arm_length(path: Path) -> None:
    text = path.read_text()
    # the lost-frame rule and the arm length come only from torchballet.evaluate.metrics
    for bad in ("0.15", "arm_length", "upper_arm_length", ".scale"):
        assert bad not in text, f"{path.name} computes {bad!r} itself"
