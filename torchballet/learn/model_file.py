"""The MotionModel file: a plain dict of tensors, numbers, strings and lists.

:func:`model_to_dict` writes format version :data:`~torchballet.learn.model.FORMAT_VERSION`;
:func:`model_from_dict` checks every field (types, shapes, NaN, negative
durations, unknown kinds, stochastic rows) and names the file and the field in
its :class:`~torchballet.errors.ParseError`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import torch

from torchballet.errors import ParseError, TorchballetError
from torchballet.learn.free_mode import FreeModeStats
from torchballet.learn.model import FORMAT_VERSION, MotionModel, Primitive, TrainingReport

__all__ = ["model_to_dict", "model_from_dict", "load_model"]

_FORMAT = "torchballet.MotionModel"


def model_to_dict(model: MotionModel) -> dict[str, Any]:
    """Plain dict of a model (``torch.load(..., weights_only=True)``-loadable)."""
    tr = model.training
    return {
        "format": _FORMAT,
        "version": FORMAT_VERSION,
        "fps": float(model.fps),
        "primitives": [
            {
                "name": p.name,
                "kind": p.kind,
                "mean": p.mean.detach().clone(),
                "A": p.A.detach().clone(),
                "D": p.D.detach().clone(),
                "B": p.B.detach().clone(),
                "duration_mean": float(p.duration_mean),
                "duration_std": float(p.duration_std),
                "speed_std": float(p.speed_std),
                "duration_min": int(p.duration_min),
                "duration_max": int(p.duration_max),
            }
            for p in model.primitives
        ],
        "transitions": model.transitions.detach().clone(),
        "initial": model.initial.detach().clone(),
        "segments": [[[int(s), int(e), int(k)] for s, e, k in seq] for seq in tr.segments],
        "symbol_centers": None if tr.symbol_centers is None else tr.symbol_centers.detach().clone(),
        "vocabulary": list(tr.vocabulary),
        "sentences": list(tr.sentences),
        "energies": [float(v) for v in tr.energies],
        "behaviour_segments": [
            [[int(s), int(e), str(lab)] for s, e, lab in clip] for clip in tr.behaviour_segments
        ],
        "noise_var": float(model.noise_var),
        "segment_penalty": float(model.segment_penalty),
        "free_mode": None if model.free_mode is None else dataclasses.asdict(model.free_mode),
    }


class _Reader:
    """Typed access to the fields of one dict; errors name the file and the field."""

    def __init__(self, d: dict[str, Any], where: str, source: str) -> None:
        self.d, self.where, self.source = d, where, source

    def fail(self, key: str, message: str) -> ParseError:
        return ParseError(
            f"corrupt MotionModel file: {self.where}{key} {message}", path=self.source
        )

    def get(self, key: str) -> Any:
        if key not in self.d:
            raise self.fail(key, "is missing")
        return self.d[key]

    def tensor(self, key: str) -> torch.Tensor:
        v = self.get(key)
        if not isinstance(v, torch.Tensor) or not v.is_floating_point():
            raise self.fail(key, f"must be a floating tensor, got {type(v).__name__}")
        return v

    def number(self, key: str) -> float:
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number, got {type(v).__name__}")
        return float(v)

    def integer(self, key: str) -> int:
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an int, got {type(v).__name__}")
        return v

    def text(self, key: str) -> str:
        v = self.get(key)
        if not isinstance(v, str):
            raise self.fail(key, f"must be a str, got {type(v).__name__}")
        return v

    def items(self, key: str) -> list[Any]:
        v = self.get(key)
        if not isinstance(v, (list, tuple)):
            raise self.fail(key, f"must be a list, got {type(v).__name__}")
        return list(v)

    def texts(self, key: str) -> list[str]:
        out = self.items(key)
        if not all(isinstance(w, str) for w in out):
            raise self.fail(key, "must be a list of str")
        return out


def _segments(r: _Reader) -> list[list[tuple[int, int, int]]]:
    out = []
    for i, seq in enumerate(r.items("segments")):
        if not isinstance(seq, (list, tuple)):
            raise r.fail(f"segments[{i}]", "must be a list of [start, end, k]")
        segs = []
        for seg in seq:
            ok = isinstance(seg, (list, tuple)) and len(seg) == 3
            if not ok or not all(isinstance(v, int) and not isinstance(v, bool) for v in seg):
                raise r.fail(f"segments[{i}]", f"has {seg!r}, not [start, end, k] ints")
            segs.append((int(seg[0]), int(seg[1]), int(seg[2])))
        out.append(segs)
    return out


def model_from_dict(d: object, source: str = "<dict>") -> MotionModel:
    """A validated :class:`MotionModel` from :func:`model_to_dict`'s dict.

    Args:
        d: the dict (as read by ``torch.load``).
        source: the file it came from, for the messages.

    Returns:
        The model.

    Raises:
        ParseError: not a MotionModel dict, an unknown version, or a field that is
            missing, of the wrong type, shape or value (names ``source`` and the field).
    """
    if not isinstance(d, dict) or d.get("format") != _FORMAT:
        raise ParseError("not a torchballet MotionModel file (missing format key)", path=source)
    if d.get("version") != FORMAT_VERSION:
        raise ParseError(
            f"MotionModel format version {d.get('version')!r} is not supported "
            f"(this torchballet reads version {FORMAT_VERSION})",
            path=source,
        )
    r = _Reader(d, "", source)
    prims = []
    for i, p in enumerate(r.items("primitives")):
        if not isinstance(p, dict):
            raise r.fail(f"primitives[{i}]", f"must be a dict, got {type(p).__name__}")
        pr = _Reader(p, f"primitives[{i}].", source)
        try:
            prims.append(
                Primitive(
                    name=pr.text("name"),
                    kind=pr.text("kind"),  # type: ignore[arg-type]  # checked by Primitive
                    mean=pr.tensor("mean"),
                    A=pr.tensor("A"),
                    D=pr.tensor("D"),
                    B=pr.tensor("B"),
                    duration_mean=pr.number("duration_mean"),
                    duration_std=pr.number("duration_std"),
                    speed_std=pr.number("speed_std"),
                    duration_min=pr.integer("duration_min"),
                    duration_max=pr.integer("duration_max"),
                )
            )
        except ParseError:
            raise
        except TorchballetError as exc:
            raise ParseError(
                f"corrupt MotionModel file: primitives[{i}]: {exc}", path=source
            ) from exc
    centers = r.get("symbol_centers")
    if centers is not None:
        centers = r.tensor("symbol_centers")
        if not bool(torch.isfinite(centers).all()):
            raise r.fail("symbol_centers", "must be finite (found NaN or inf)")
    training = TrainingReport(
        segments=_segments(r),
        sentences=r.texts("sentences"),
        vocabulary=r.texts("vocabulary"),
        symbol_centers=centers,
        energies=_numbers(r, "energies"),
        behaviour_segments=_behaviours(d, source),
    )
    try:
        return MotionModel(
            primitives=prims,
            transitions=r.tensor("transitions"),
            initial=r.tensor("initial"),
            fps=r.number("fps"),
            training=training,
            noise_var=r.number("noise_var"),
            segment_penalty=r.number("segment_penalty"),
            free_mode=_free_mode(d, source),
        )
    except ParseError:
        raise
    except TorchballetError as exc:
        raise ParseError(f"corrupt MotionModel file: {exc}", path=source) from exc


def _free_mode(d: dict[str, Any], source: str) -> FreeModeStats | None:
    """The optional ``free_mode`` entry (files written before it existed have none)."""
    fm = d.get("free_mode")
    if fm is None:
        return None
    names = ("enter", "leave", "velocity_std", "position_std", "off_share")
    if not isinstance(fm, dict) or set(fm) != set(names):
        raise ParseError(f"free_mode must be a dict with keys {', '.join(names)}", path=source)
    values = {}
    for n in names:
        v = fm[n]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParseError(f"free_mode.{n} must be a number, got {type(v).__name__}", path=source)
        values[n] = float(v)
    return FreeModeStats(**values)


def _behaviours(d: dict[str, Any], source: str) -> list[list[tuple[int, int, str]]]:
    """The optional ``behaviour_segments`` entry (older files have none)."""
    raw = d.get("behaviour_segments") or []
    out = []
    for i, clip in enumerate(raw if isinstance(raw, list) else [None]):
        segs = []
        for seg in clip if isinstance(clip, list) else [None]:
            if not (
                isinstance(seg, (list, tuple))
                and len(seg) == 3
                and isinstance(seg[2], str)
                and all(isinstance(v, int) and not isinstance(v, bool) for v in seg[:2])
            ):
                raise ParseError(
                    f"behaviour_segments[{i}] has {seg!r}, not [start, end, label]", path=source
                )
            segs.append((int(seg[0]), int(seg[1]), str(seg[2])))
        out.append(segs)
    return out


def _numbers(r: _Reader, key: str) -> list[float]:
    out = r.items(key)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in out):
        raise r.fail(key, "must be a list of numbers")
    if not all(math.isfinite(v) for v in out):
        raise r.fail(key, "must be finite numbers (found NaN or inf)")
    return [float(v) for v in out]


def load_model(path: str | Path) -> MotionModel:
    """Read a file written by :meth:`MotionModel.save` (``weights_only=True``).

    Raises:
        ParseError: when the file is missing, corrupt or not a valid MotionModel.
    """
    p = Path(path)
    if not p.is_file():
        raise ParseError("no such MotionModel file", path=str(p))
    try:
        d = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types on corrupt input
        raise ParseError(
            f"cannot read MotionModel file ({type(exc).__name__}: {exc})", path=str(p)
        ) from exc
    return model_from_dict(d, source=str(p))
