"""torchballet.track.many: the lazy shim kept while track_many moves to the commands."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_shim_names_are_the_commands_objects() -> None:
    import torchballet.commands.many as moved
    import torchballet.track.many as shim

    for name in shim.__all__:
        assert getattr(shim, name) is getattr(moved, name), name
    assert shim._client is moved._client  # private names too (benchmarks/bench_many.py)


def test_shim_imports_nothing_until_used() -> None:
    code = (
        "import sys, torchballet.track.many as m; "
        "assert 'torchballet.commands.many' not in sys.modules; "
        "assert 'torchballet.commands._track_job' not in sys.modules; "
        "m.track_many; assert 'torchballet.commands.many' in sys.modules"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_shim_unknown_name() -> None:
    import torchballet.track.many as shim

    with pytest.raises(AttributeError):
        shim.no_such_name  # noqa: B018
