"""The project's error types: one base class and a few subclasses.

Every error that torchballet raises on bad user input derives from
:class:`TorchballetError`, so ``except TorchballetError`` catches them all.
"""

from __future__ import annotations

__all__ = [
    "TorchballetError",
    "ParseError",
    "ShapeError",
    "ValueRangeError",
    "NotFittedError",
    "ConfigError",
    "InitializationError",
]


class TorchballetError(Exception):
    """Base class of every error raised by torchballet on bad input."""


class ParseError(TorchballetError, ValueError):
    """A file could not be parsed; the message names the file and line.

    Args:
        message: what is wrong.
        path: the file being read, if any.
        line: the 1-based line number, if known.
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None) -> None:
        self.path = path
        self.line = line
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(where + message)


class ShapeError(TorchballetError, ValueError):
    """A tensor argument has the wrong shape (message gives expected and actual)."""


class ValueRangeError(TorchballetError, ValueError):
    """A value is outside its valid range (NaN, infinite, negative, ...)."""


class NotFittedError(TorchballetError, RuntimeError):
    """A method that needs a fitted state was called before fitting."""


class ConfigError(TorchballetError, ValueError):
    """An option or hyper-parameter is invalid."""


class InitializationError(TorchballetError, ValueError):
    """No dancer could be found to initialise from (constant frame, no person)."""
