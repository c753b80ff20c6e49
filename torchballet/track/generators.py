"""One random generator per video, so a video's result does not depend on its batch-mates.

A batch of ``B`` videos is tracked in one tensor pass, but each video draws its random
numbers from its own ``torch.Generator``, in the same order and amounts as when it is
tracked alone: a dense draw of shape :math:`(B, ...)` is the concatenation of each
video's :math:`(1, ...)` draw, and a draw for a data-dependent subset (the particles
whose primitive ended, the rows that need resampling) is made video by video for that
video's part of the subset. With one generator (or ``None``) every function here is
the plain ``torch`` call, so single-video numbers are those of a plain implementation.

``Generators`` is what the stochastic functions of :mod:`torchballet.track` take: one
``torch.Generator`` (shared by the whole batch), ``None`` (torch's default), or a
sequence of one generator per video.

Example:
    >>> gens = video_generators(seed=0, n_videos=2)
    >>> x = randn((2, 3), gens)
    >>> bool((x[0] == x[1]).all())  # same seed, same draw per video
    True
    >>> bool((randn((1, 3), torch.Generator().manual_seed(0)) == x[:1]).all())
    True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import torch

from torchballet.errors import ShapeError

__all__ = [
    "Generators",
    "video_generators",
    "is_per_video",
    "first_generator",
    "rand",
    "randn",
    "randint",
    "counts_by_video",
    "by_video",
]

#: One generator for the batch, ``None`` (torch's default), or one per video.
Generators = torch.Generator | None | Sequence[torch.Generator]

T = TypeVar("T")


def video_generators(seed: int, n_videos: int) -> list[torch.Generator]:
    """``n_videos`` generators, each seeded with ``seed`` (a video's draws as if alone)."""
    return [torch.Generator().manual_seed(int(seed)) for _ in range(n_videos)]


def is_per_video(generator: Generators) -> bool:
    """True for a sequence of per-video generators (more than one)."""
    return not (generator is None or isinstance(generator, torch.Generator)) and len(generator) > 1


def first_generator(generator: Generators) -> torch.Generator | None:
    """The generator itself, or the first of a sequence (``None`` for an empty one)."""
    if generator is None or isinstance(generator, torch.Generator):
        return generator
    return generator[0] if len(generator) else None


def _check_batch(shape: tuple[int, ...], generator: Sequence[torch.Generator]) -> None:
    if not shape or shape[0] != len(generator):
        raise ShapeError(
            f"a draw of shape {shape} for {len(generator)} per-video generators: the "
            f"leading dim must be B = {len(generator)}"
        )


def _dense(
    draw: Callable[[tuple[int, ...], torch.Generator | None], torch.Tensor],
    shape: Sequence[int],
    generator: Generators,
) -> torch.Tensor:
    if generator is None or isinstance(generator, torch.Generator):  # the common case
        return draw(tuple(shape), generator)
    shp = tuple(int(s) for s in shape)
    if not is_per_video(generator):
        return draw(shp, first_generator(generator))
    assert generator is not None and not isinstance(generator, torch.Generator)
    _check_batch(shp, generator)
    one = (1, *shp[1:])
    return torch.cat([draw(one, g) for g in generator])


def rand(
    shape: Sequence[int], generator: Generators, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Uniforms in ``[0, 1)`` of ``shape`` :math:`(B, ...)`, video ``b`` from generator ``b``."""
    return _dense(lambda s, g: torch.rand(s, generator=g, dtype=dtype), shape, generator)


def randn(
    shape: Sequence[int], generator: Generators, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Standard normals of ``shape`` :math:`(B, ...)`, video ``b`` from generator ``b``."""
    return _dense(lambda s, g: torch.randn(s, generator=g, dtype=dtype), shape, generator)


def randint(low: int, high: int, shape: Sequence[int], generator: Generators) -> torch.Tensor:
    """Integers in ``[low, high)`` of ``shape`` :math:`(B, ...)`, video ``b`` from its own."""
    return _dense(lambda s, g: torch.randint(low, high, s, generator=g), shape, generator)


def counts_by_video(mask: torch.Tensor) -> list[int]:
    """How many ``True`` entries each video has in ``mask`` :math:`(B, ...)`."""
    return [int(c) for c in mask.reshape(mask.shape[0], -1).sum(1).tolist()]


def by_video(
    fn: Callable[..., T],
    counts: Sequence[int] | None,
    generator: Generators,
    *tensors: torch.Tensor,
) -> T:
    """Call ``fn(*tensors, generator)`` on each video's rows with that video's generator.

    ``tensors`` hold the rows of a data-dependent subset grouped by video (as boolean
    indexing or sorted flat indices of a :math:`(B, ...)` tensor give them), ``counts``
    the rows of each video (:func:`counts_by_video`). The outputs (a tensor or a tuple
    of tensors) are concatenated back in the same order. With one generator ``fn`` is
    called once on all rows.

    Args:
        fn: ``fn(*row_tensors, generator) -> tensor | tuple of tensors``, each output
            with one row per input row.
        counts: rows per video; ignored (may be ``None``) with one generator.
        generator: :data:`Generators`.
        *tensors: the rows, each :math:`(N, ...)` with ``N = sum(counts)``.

    Returns:
        ``fn``'s outputs for all ``N`` rows.
    """
    if not is_per_video(generator):
        return fn(*tensors, first_generator(generator))
    assert generator is not None and not isinstance(generator, torch.Generator)
    if counts is None or len(counts) != len(generator):
        raise ShapeError(f"by_video needs one count per video ({len(generator)}), got {counts}")
    parts = [torch.split(t, list(counts)) for t in tensors]
    outs: list[Any] = [
        fn(*(p[b] for p in parts), g) for b, g in enumerate(generator) if counts[b] > 0
    ]
    if not outs:  # nothing selected anywhere: one call on the empty rows
        return fn(*tensors, generator[0])
    if isinstance(outs[0], tuple):
        return tuple(torch.cat(col) for col in zip(*outs))  # type: ignore[return-value]
    return torch.cat(outs)  # type: ignore[return-value]
