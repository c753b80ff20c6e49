"""Shape, finiteness and name checks used at the public boundary."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TypeVar

import torch

from torchballet.errors import ConfigError, ShapeError, ValueRangeError

__all__ = [
    "check_shape",
    "check_finite",
    "check_sequences",
    "check_angle_frames",
    "as_float_tensor",
    "lookup",
]

V = TypeVar("V")


def check_shape(x: torch.Tensor, shape: Sequence[int | str | None], name: str) -> None:
    """Check the trailing dimensions of ``x`` against ``shape``.

    Args:
        x: the tensor to check.
        shape: expected trailing shape; ``None`` or a letter matches any size,
            an int must match exactly. A leading ``"..."`` allows any number of
            leading dimensions; without it the number of dims must match.
        name: the argument name, used in the message.

    Raises:
        ShapeError: when the shape does not match.
    """
    if not isinstance(x, torch.Tensor):
        raise ShapeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    spec = list(shape)
    any_leading = bool(spec) and spec[0] == "..."
    if any_leading:
        spec = spec[1:]
    pretty = "(" + ", ".join(str(s) for s in shape) + ")"
    if (any_leading and x.dim() < len(spec)) or (not any_leading and x.dim() != len(spec)):
        raise ShapeError(f"{name} must have shape {pretty}, got {tuple(x.shape)}")
    tail = x.shape[x.dim() - len(spec) :]
    for got, want in zip(tail, spec):
        if isinstance(want, int) and got != want:
            raise ShapeError(f"{name} must have shape {pretty}, got {tuple(x.shape)}")


def check_finite(x: torch.Tensor, name: str, frame_dim: int | None = None) -> None:
    """Raise :class:`ValueRangeError` if ``x`` has NaN or infinite entries.

    Args:
        x: the tensor to check.
        name: the argument name, used in the message.
        frame_dim: if given, the dimension that indexes frames; the message then
            names the first bad frame.
    """
    if not (x.is_floating_point() or x.is_complex()):
        return  # integer and bool tensors are always finite
    # Fast path: a sum is one pass without a mask, and NaN and inf propagate into it.
    # A finite tensor whose sum overflows falls through to the full check.
    if bool(torch.isfinite(x.detach().sum())):
        return
    bad = ~torch.isfinite(x)
    if bool(bad.any()):
        idx = torch.nonzero(bad)[0].tolist()
        where = f"at index {tuple(idx)}"
        if frame_dim is not None:
            where = f"at frame {idx[frame_dim]} (index {tuple(idx)})"
        raise ValueRangeError(f"{name} has a NaN or infinite value {where}")


def as_float_tensor(x: object, name: str, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Convert array-likes to a floating tensor, keeping float64 tensors as they are."""
    if isinstance(x, torch.Tensor):
        return x if x.is_floating_point() else x.to(dtype)
    try:
        return torch.as_tensor(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be array-like of numbers: {exc}") from exc


def check_sequences(
    sequences: object, min_frames: int, *, dtype: torch.dtype | None = None
) -> list[torch.Tensor]:
    """Check a list of joint-angle sequences :math:`(T, J)` (the learning input).

    Args:
        sequences: a list (or any iterable) of array-likes of shape :math:`(T, J)`,
            all with the same ``J``; one 2-D tensor counts as one sequence.
        min_frames: the fewest frames a sequence may have.
        dtype: convert each sequence to this type; ``None`` keeps floating types
            (others become float32).

    Returns:
        The sequences as tensors.

    Raises:
        ShapeError: not a collection of sequences, a sequence not 2-D, or
            different ``J``.
        ConfigError: no sequences.
        ValueRangeError: a sequence shorter than ``min_frames``, or with a NaN,
            infinite or absurd (over :data:`MAX_RADIANS`) value (names the sequence
            and the frame).
    """
    if isinstance(sequences, torch.Tensor) and sequences.dim() == 2:
        sequences = [sequences]
    if isinstance(sequences, (str, bytes)) or not isinstance(sequences, Iterable):
        raise ShapeError(
            f"sequences must be a list of (T, J) arrays, got {type(sequences).__name__}"
        )
    items = list(sequences)
    if not items:
        raise ConfigError("no sequences given: need at least one (T, J) sequence")
    out: list[torch.Tensor] = []
    j0: int | None = None
    for i, s in enumerate(items):
        name = f"sequences[{i}]"
        x = as_float_tensor(s, name)
        if dtype is not None:
            x = x.to(dtype)
        if x.dim() != 2:
            raise ShapeError(f"{name} must have shape (T, J), got {tuple(x.shape)}")
        if j0 is None:
            j0 = int(x.shape[1])
        elif int(x.shape[1]) != j0:
            raise ShapeError(
                f"all sequences need the same J: sequences[0] has J={j0}, "
                f"{name} has J={int(x.shape[1])}"
            )
        if x.shape[0] < min_frames:
            raise ValueRangeError(
                f"{name} has {int(x.shape[0])} frames; at least {min_frames} are needed"
            )
        check_finite(x, name, frame_dim=0)
        big = x.abs().amax(dim=-1) > MAX_RADIANS if x.numel() else torch.zeros(0, dtype=torch.bool)
        if bool(big.any()):
            t = int(big.nonzero()[0, 0])
            raise ValueRangeError(
                f"{name} frame {t} has a joint angle of {float(x[t].abs().max()):.3g} rad; "
                f"angles must be radians (at most {MAX_RADIANS:g} in magnitude)"
            )
        out.append(x)
    return out


#: Joint angles beyond this many radians are not a pose (a unit or parsing mistake).
MAX_RADIANS = 100.0


def check_angle_frames(angles: object, name: str = "angles") -> torch.Tensor:
    """Check a pose sequence of both arms, :math:`(T, A=2, J=4)` with ``T >= 1``, finite.

    Args:
        angles: array-like of shape :math:`(T, 2, 4)` in radians.
        name: what the message calls it.

    Returns:
        ``angles`` as a floating tensor (float64 kept, others float32).

    Raises:
        ShapeError: not ``(T, 2, 4)``, or no frame.
        ValueRangeError: a NaN or infinite value (names the frame).

    Example:
        >>> check_angle_frames([[[0.0] * 4] * 2]).shape
        torch.Size([1, 2, 4])
    """
    a = as_float_tensor(angles, name)
    check_shape(a, ("T", 2, 4), name)
    if a.shape[0] == 0:
        raise ShapeError(f"{name} must have at least one frame, got shape {tuple(a.shape)}")
    check_finite(a, name, frame_dim=0)
    return a


def lookup(
    registry: Mapping[str, V],
    name: object,
    what: str,
    plural: str,
    entry_type: type[V] | None = None,
) -> V:
    """The entry ``name`` of a registry of named configurations.

    Args:
        registry: names to entries, in the order the message lists them.
        name: the name asked for (an instance of ``entry_type`` passes through).
        what: what an entry is called in the message (``"tracker preset"``).
        plural: the plural in the message (``"presets"``).
        entry_type: the entries' type, for passing a ready-made entry through.

    Raises:
        ConfigError: (a ``ValueError``) for an unknown name, listing the valid ones.

    Example:
        >>> lookup({"a": 1, "b": 2}, "b", "letter", "letters")
        2
    """
    if entry_type is not None and isinstance(name, entry_type):
        return name
    try:
        return registry[name]  # type: ignore[index]
    except (KeyError, TypeError):
        raise ConfigError(
            f"unknown {what} {name!r}; valid {plural}: {', '.join(registry)}"
        ) from None
