"""The package's shape (ARCHITECTURE.md): which layer may import which, module sizes."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "torchballet"
MAX_LINES = 600
#: What ``torchballet.track`` must never import: the tracker knows a likelihood only
#: through ``track/contracts.py`` and reads no video.
FORBIDDEN_IN_TRACK = ("torchballet.likelihood", "torchballet.render")
#: Imported by ``torchballet.track`` for type checkers only (its names come lazily).
TYPE_ONLY_IN_TRACK = ("torchballet.initialize",)


def _modules(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.py"))


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """``(module, line, under TYPE_CHECKING)`` of every import statement of a file.

    ``from torchballet import likelihood`` counts as importing ``torchballet.likelihood``.
    """
    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, typing_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.body:
                    visit_one(sub, True)
                for sub in child.orelse:
                    visit_one(sub, typing_only)
            else:
                visit_one(child, typing_only)

    def visit_one(node: ast.AST, typing_only: bool) -> None:
        if isinstance(node, ast.Import):
            found.extend((a.name, node.lineno, typing_only) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, node.lineno, typing_only))
            found.extend((f"{node.module}.{a.name}", node.lineno, typing_only)
                         for a in node.names)
        visit(node, typing_only)

    visit(ast.parse(path.read_text(), filename=str(path)), False)
    return found


def _matches(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_track_imports_neither_likelihood_nor_render() -> None:
    files = _modules(PACKAGE / "track")
    assert len(files) > 5
    bad = [f"{p.relative_to(PACKAGE.parent)}:{line} imports {mod}"
           for p in files for mod, line, _ in _imports(p) if _matches(mod, FORBIDDEN_IN_TRACK)]
    bad += [f"{p.relative_to(PACKAGE.parent)}:{line} imports {mod} at run time"
            for p in files for mod, line, typing_only in _imports(p)
            if _matches(mod, TYPE_ONLY_IN_TRACK) and not typing_only]
    assert not bad, "\n".join(bad)


def test_the_import_check_sees_imports(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text(
        "import os\n"
        "from torchballet import likelihood\n"
        "def f():\n"
        "    import torchballet.render.io\n"
        "if TYPE_CHECKING:\n"
        "    from torchballet.initialize import initialize\n"
    )
    found = {(m, t) for m, _, t in _imports(src)}
    assert ("torchballet.likelihood", False) in found
    assert ("torchballet.render.io", False) in found
    assert ("torchballet.initialize", True) in found
    assert _matches("torchballet.render.io", FORBIDDEN_IN_TRACK)
    assert not _matches("torchballet.rendering", FORBIDDEN_IN_TRACK)


def test_no_module_over_600_lines() -> None:
    files = _modules(PACKAGE)
    assert len(files) > 50
    long = [f"{p.relative_to(PACKAGE.parent)}: {n} lines" for p in files
            if (n := len(p.read_text().splitlines())) > MAX_LINES]
    assert not long, f"modules over {MAX_LINES} lines:\n" + "\n".join(long)


@pytest.mark.parametrize(
    "name",
    ["initialize", "initialize_from_keypoints", "Initialization", "InitConfig",
     "candidate_poses", "foreground_logit"],
)
def test_track_reaches_the_initialisation_lazily(name: str) -> None:
    track = importlib.import_module("torchballet.track")
    init = importlib.import_module("torchballet.initialize")
    assert getattr(track, name) is getattr(init, name)
    assert name in track.__all__
    with pytest.raises(AttributeError, match="no attribute"):
        track.not_a_name  # noqa: B018
