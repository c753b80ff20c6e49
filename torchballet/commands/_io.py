"""What every subcommand shares: one error path, option and input checks, atomic outputs.

* :func:`run_command` turns every user mistake (a :class:`~torchballet.errors.TorchballetError`,
  an ordinary file error, undecodable text, an interrupt) into one line on stderr,
  ``torchballet <command>: error: ...``, and exit code 2 (130 for an interrupt);
  anything else is a bug and keeps its traceback.
* :class:`OneLineParser` makes argparse's own errors one line too, and the ``type=``
  helpers (:func:`finite_float`, :func:`positive_float`, :func:`int_at_least`,
  :func:`seed_int`) refuse ``inf``, ``nan`` and out-of-range values while parsing.
* :func:`input_file`, :func:`input_path` and :func:`reading` check inputs before any
  work and name the file in every message.
* :class:`OutputPlan` checks every output target before any work and then writes each
  output under a temporary name beside its target (a file, or a whole folder as one
  unit), renaming it into place only when everything was written. An error or an
  interrupt removes the temporary names, so nothing is left half-written and a rerun is
  never blocked; nothing that exists is replaced without ``--overwrite``, and a folder
  holding anything the command did not write is never replaced at all.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import shutil
import sys
import tempfile
import warnings
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from torchballet.errors import ConfigError, ParseError, TorchballetError

__all__ = [
    "OneLineParser",
    "run_command",
    "describe_error",
    "finite_float",
    "positive_float",
    "int_at_least",
    "seed_int",
    "input_file",
    "input_path",
    "reading",
    "load_quietly",
    "OutputPlan",
    "EXIT_USAGE",
    "EXIT_INTERRUPTED",
    "MAX_SEED",
]

T = TypeVar("T")

#: Exit code of every user mistake (argparse uses the same).
EXIT_USAGE = 2
#: Exit code after Ctrl-C (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130
#: Largest seed a ``torch.Generator`` takes.
MAX_SEED = 2**63 - 1


# --------------------------------------------------------------------------- errors


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line: ``PROG: error: MESSAGE``."""

    def error(self, message: str) -> NoReturn:
        """Print one line (with a pointer to ``--help``) on stderr and exit with code 2."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def describe_error(exc: BaseException) -> str:
    """A one-line description of a user-facing error, naming the file where there is one."""
    if isinstance(exc, OSError) and not isinstance(exc, TorchballetError):
        what = exc.strerror or str(exc) or type(exc).__name__
        if exc.filename is not None:
            where = os.fsdecode(exc.filename)
            if exc.filename2 is not None:
                where += f" -> {os.fsdecode(exc.filename2)}"
            return f"{where}: {what}"
        return what
    if isinstance(exc, UnicodeDecodeError):
        return f"not {exc.encoding} text (byte {exc.start}: {exc.reason})"
    if isinstance(exc, MemoryError):
        return "out of memory (try fewer --particles or a shorter input)"
    return str(exc) or type(exc).__name__


def _one_line(text: str) -> str:
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def run_command(command: str, func: Callable[[argparse.Namespace], int], args: Any) -> int:
    """Run ``func(args)``; user mistakes become one stderr line and exit code 2.

    Args:
        command: the subcommand's name, used as ``torchballet <command>: error: ...``.
        func: the subcommand's implementation; returns the exit code.
        args: its parsed arguments.

    Returns:
        ``func``'s exit code; 2 after a :class:`~torchballet.errors.TorchballetError`,
        an ``OSError`` (missing file, folder given as a file, permission, disk full, ...),
        a ``UnicodeError`` or a ``MemoryError``; 130 after ``KeyboardInterrupt``. Any
        other exception is a bug and propagates with its traceback.
    """
    prog = f"torchballet {command}"
    try:
        return int(func(args))
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no partial output was kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (TorchballetError, OSError, UnicodeError, MemoryError) as exc:
        print(f"{prog}: error: {_one_line(describe_error(exc))}", file=sys.stderr)
        return EXIT_USAGE


# --------------------------------------------------------------------------- option types


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """Parse a finite float for argparse ``type=`` (``inf`` and ``nan`` refused)."""
    return _number(text)


def positive_float(text: str) -> float:
    """Parse a finite float > 0 for argparse ``type=``."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """Parse a finite float >= 0 for argparse ``type=``."""
    value = _number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def int_at_least(low: int, high: int | None = None) -> Callable[[str], int]:
    """Parser for argparse ``type=``: an int in ``[low, high]`` (``high`` None: unbounded)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            bound = f">= {low}" if high is None else f"between {low} and {high}"
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {text!r}")
        return value

    parse.__name__ = "int"  # argparse names the type in some messages
    return parse


#: Parser for argparse ``type=``: a seed in ``[0, 2**63 - 1]``.
seed_int = int_at_least(0, MAX_SEED)


# --------------------------------------------------------------------------- inputs


def input_file(path: str | os.PathLike[str], option: str) -> Path:
    """Check that ``path`` names an existing regular file (followed through links).

    Args:
        path: the path the user gave.
        option: how the user gave it (``"--model"``, ``"INPUT"``), for the message.

    Returns:
        the path.

    Raises:
        ParseError: when it does not exist or is not a file.
    """
    p = Path(path)
    if not p.exists():
        raise ParseError(f"no such file (given as {option})", path=str(p))
    if p.is_dir():
        raise ParseError(f"is a folder, but {option} must be a file", path=str(p))
    if not p.is_file():
        raise ParseError(f"is not a regular file (given as {option})", path=str(p))
    return p


def input_path(path: str | os.PathLike[str], option: str) -> Path:
    """Check that ``path`` names an existing file or folder.

    Raises:
        ParseError: when it does not exist, or exists but is neither a file nor a folder.
    """
    p = Path(path)
    if not p.exists():
        raise ParseError(f"no such file or folder (given as {option})", path=str(p))
    if not (p.is_file() or p.is_dir()):
        raise ParseError(f"is neither a file nor a folder (given as {option})", path=str(p))
    return p


@contextlib.contextmanager
def reading(path: str | os.PathLike[str]) -> Iterator[None]:
    """Name ``path`` in any decoding error raised while reading it.

    ``UnicodeDecodeError`` does not know which file it came from; inside this block
    it becomes a :class:`~torchballet.errors.ParseError` that says. File errors that
    carry no file name get this one.
    """
    try:
        yield
    except UnicodeDecodeError as exc:
        raise ParseError(describe_error(exc), path=os.fspath(path)) from None
    except OSError as exc:
        if exc.filename is None and not isinstance(exc, TorchballetError):
            exc.filename = os.fspath(path)
        raise


def load_quietly(load: Callable[[], T]) -> T:
    """Call ``load()``; its warnings are shown only when it succeeds.

    A file that fails to load is reported in one line; the warnings the reader raised
    on the way (torch's note on an unexpected pickle protocol, say) would only bury it.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = load()
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return result


# --------------------------------------------------------------------------- outputs


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable_parent(target: Path, option: str) -> None:
    """The folder ``target`` goes into must be (or become) a writable folder."""
    anchor = _nearest_existing(target.parent)
    if not anchor.is_dir():
        raise ConfigError(f"{target}: {anchor} is not a folder, so {option} cannot go there")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise ConfigError(f"{target}: cannot write into the folder {anchor} (permission denied)")


class OutputPlan:
    """Check output targets now, write them under temporary names, publish them together.

    Usage::

        plan = OutputPlan("track", overwrite=args.overwrite)
        out = plan.folder(args.out, OUTPUT_FILES, "--out")  # checked now, before any work
        ... parse inputs ...
        with plan.staged() as staged:                         # temporary names created
            write into staged[out] ...
        # here every output is in place; after an exception none is, and none half-written

    Args:
        command: the subcommand, for messages.
        overwrite: the user's ``--overwrite``: replace existing outputs (a file, or a
            folder that holds only files this command writes).
    """

    def __init__(self, command: str, overwrite: bool) -> None:
        self.command = command
        self.overwrite = overwrite
        self._files: list[Path] = []
        self._folders: list[Path] = []
        self._names: dict[Path, tuple[frozenset[str], str]] = {}

    def _claim(self, target: Path) -> None:
        key = os.path.abspath(target)
        for other in (*self._files, *self._folders):
            o = os.path.abspath(other)
            if key == o or key.startswith(o + os.sep) or o.startswith(key + os.sep):
                raise ConfigError(f"outputs {other} and {target} overlap; give separate paths")

    def file(self, target: str | os.PathLike[str], option: str) -> Path:
        """Plan one output file; refuse it now if it cannot be written.

        Raises:
            ConfigError: the target exists (without ``overwrite``), is a folder, or its
                folder is a file or not writable.
        """
        t = Path(target)
        if t.name in ("", ".", ".."):
            raise ConfigError(f"{option} {target!r} must name a file")
        self._claim(t)
        if t.is_dir():
            raise ConfigError(f"{t} is a folder; {option} must name a file")
        if t.exists() or t.is_symlink():
            if not self.overwrite:
                raise ConfigError(
                    f"{t} already exists; pass --overwrite to replace it or choose another {option}"
                )
            if not t.is_file():
                raise ConfigError(f"{t} exists and is not a regular file; not replacing it")
        _check_writable_parent(t, option)
        self._files.append(t)
        return t

    def folder(self, target: str | os.PathLike[str], names: Collection[str], option: str) -> Path:
        """Plan one output folder, written as a unit; refuse it now if it cannot be.

        Args:
            target: the folder.
            names: the files this command may write into it; an existing folder holding
                only (some of) these is a previous run, replaced with ``overwrite``.
            option: the option that named it, for messages.

        Raises:
            ConfigError: the target is a file; it holds outputs of a previous run
                (without ``overwrite``); it holds anything else (always: nothing of the
                user's is deleted); its parent is a file or not writable.
        """
        t = Path(target)
        if t.resolve() == Path.cwd().resolve() or t.resolve() == t.resolve().parent:
            raise ConfigError(f"{option} {target!r}: give a folder of its own, not this one")
        self._claim(t)
        if t.exists() and not t.is_dir():
            raise ConfigError(f"{t} exists and is not a folder; choose another {option}")
        if t.is_symlink():
            raise ConfigError(f"{t} is a symbolic link; choose another {option}")
        if t.is_dir():
            entries = self._check_only_ours(t, names, option)
            if entries and not self.overwrite:
                raise ConfigError(
                    f"{t} already holds {', '.join(entries)}; pass --overwrite to replace "
                    f"them or choose another {option}"
                )
        _check_writable_parent(t, option)
        self._folders.append(t)
        self._names[t] = (frozenset(names), option)
        return t

    def _check_only_ours(self, folder: Path, names: Collection[str], option: str) -> list[str]:
        """The folder's entries; refuse it if any is not a file this command writes."""
        entries = sorted(os.listdir(folder))
        foreign = [e for e in entries if e not in names or not (folder / e).is_file()]
        if foreign:
            shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
            raise ConfigError(
                f"{folder} holds files torchballet {self.command} did not write ({shown}); "
                f"they are not replaced, even with --overwrite: choose another {option}"
            )
        return entries

    @contextlib.contextmanager
    def staged(self) -> Iterator[dict[Path, Path]]:
        """Create a temporary name beside each target; publish all of them on success.

        Yields:
            a dict from each planned target to the temporary path to write instead
            (a file path for files, an existing empty folder for folders).

        Raises:
            ConfigError: a target appeared meanwhile (without ``overwrite``).
            OSError: the temporary names or the final renames cannot be made.
        """
        made_parents: list[Path] = []
        staged: dict[Path, Path] = {}
        published: list[Path] = []
        mask = _umask()
        try:
            for target in (*self._files, *self._folders):
                made_parents.extend(_make_parents(target.parent))
                prefix = f".{target.name}.tmp-"
                if target in self._files:
                    fd, name = tempfile.mkstemp(prefix=prefix, dir=target.parent)
                    os.close(fd)
                    os.chmod(name, 0o666 & ~mask)
                else:
                    name = tempfile.mkdtemp(prefix=prefix, dir=target.parent)
                    os.chmod(name, 0o777 & ~mask)
                staged[target] = Path(name)
            yield staged
            for target in (*self._files, *self._folders):
                existed = target.exists()
                if target in self._files:
                    self._publish_file(staged[target], target)
                else:
                    self._publish_folder(staged[target], target)
                del staged[target]
                if not existed:
                    published.append(target)
        except BaseException:
            for tmp in staged.values():
                _remove(tmp)
            for target in published:  # a later output failed: take back the new ones
                _remove(target)
            for d in reversed(made_parents):
                with contextlib.suppress(OSError):
                    d.rmdir()  # only if still empty
            raise

    def _publish_file(self, tmp: Path, target: Path) -> None:
        if self.overwrite:
            os.replace(tmp, target)
            return
        try:
            os.link(tmp, target)  # fails if the target appeared meanwhile: never replaced
        except FileExistsError:
            raise ConfigError(
                f"{target} appeared while torchballet {self.command} ran; not replacing it"
            ) from None
        except OSError:  # a file system without hard links
            if target.exists():
                raise ConfigError(
                    f"{target} appeared while torchballet {self.command} ran; not replacing it"
                ) from None
            os.replace(tmp, target)
            return
        os.unlink(tmp)

    def _publish_folder(self, tmp: Path, target: Path) -> None:
        if not target.exists():
            os.rename(tmp, target)
            return
        entries = os.listdir(target)
        if not entries:
            shutil.copymode(target, tmp)
            os.rename(tmp, target)  # POSIX rename replaces an empty folder
            return
        if not self.overwrite:
            raise ConfigError(
                f"{target} was filled while torchballet {self.command} ran; not replacing it"
            )
        self._check_only_ours(target, *self._names[target])  # again: it may have changed
        # Set the previous run aside, move the new folder in, then delete the old one;
        # if the second rename fails the previous run is put back.
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rmdir(old)
        shutil.copymode(target, tmp)
        os.rename(target, old)
        try:
            os.rename(tmp, target)
        except BaseException:
            os.rename(old, target)
            raise
        shutil.rmtree(old, ignore_errors=True)


def _make_parents(folder: Path) -> list[Path]:
    """``mkdir -p folder``; returns the folders it created, outermost first."""
    missing: list[Path] = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    missing.reverse()
    for d in missing:
        d.mkdir()
    return missing


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
