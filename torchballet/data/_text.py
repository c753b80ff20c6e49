"""Reading the text of mocap files: lines, numbers, and messages with file and line."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

from torchballet.errors import ParseError

__all__ = ["PathLike", "read_lines", "parse_float", "parse_floats", "parse_vec3"]

PathLike = str | os.PathLike[str]

_BOM = "\xef\xbb\xbf"  # the UTF-8 byte-order mark read as latin-1


def read_lines(path: PathLike) -> tuple[str, list[str]]:
    """The path as a string and the file's lines (a leading UTF-8 BOM removed).

    Raises:
        ParseError: when the file is missing, a folder or cannot be read.
    """
    p = os.fspath(path)
    try:
        # latin-1 never fails to decode: stray bytes become tokens that fail as numbers.
        with open(p, encoding="latin-1", newline=None) as fh:
            text = fh.read()
    except FileNotFoundError:
        raise ParseError("no such file", p) from None
    except IsADirectoryError:
        raise ParseError("is a folder, not a file", p) from None
    except OSError as exc:
        raise ParseError(f"cannot read the file ({exc.strerror or exc})", p) from None
    if text.startswith(_BOM):
        text = text[len(_BOM) :]
    return p, text.splitlines()


def parse_float(tok: str, path: str, line: int, what: str) -> float:
    """``tok`` as a finite float, or a :class:`ParseError` naming ``what``, file and line."""
    try:
        v = float(tok)
    except ValueError:
        raise ParseError(f"{what}: {tok!r} is not a number", path, line) from None
    if not math.isfinite(v):
        raise ParseError(f"{what}: {tok!r} is not a finite number", path, line)
    return v


def parse_floats(toks: Sequence[str], n: int, path: str, line: int, what: str) -> tuple[float, ...]:
    """Exactly ``n`` finite floats."""
    if len(toks) != n:
        raise ParseError(
            f"{what} needs {n} numbers, got {len(toks)}: {' '.join(toks)!r}", path, line
        )
    return tuple(parse_float(t, path, line, what) for t in toks)


def parse_vec3(toks: Sequence[str], path: str, line: int, what: str) -> tuple[float, float, float]:
    """Three finite floats."""
    x, y, z = parse_floats(toks, 3, path, line, what)
    return (x, y, z)
