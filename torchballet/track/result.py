"""What the tracker returns: :class:`TrackResult`, its segments, and its files.

``TrackResult.save(folder)`` writes exactly the two data files that ``torchballet
track`` writes (``track.npz`` and ``track.json``, documented in the README's
"Output files"); ``TrackResult.load(folder)`` reads them back.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.errors import ParseError
from torchballet.track.filter import StepResult

__all__ = ["TrackResult", "segments_from_probs", "Segments"]

#: Per video, per arm, the runs ``(start, end, k)`` of the most probable primitive.
Segments = list[list[list[tuple[int, int, int]]]]



@dataclass
class TrackResult:
    """What the tracker returns for ``B`` sequences of ``T`` frames.

    Attributes:
        angles: posterior-mean joint angles, radians, :math:`(B, T, A, J)`.
        keypoints: shoulder, elbow and wrist pixels :math:`(B, T, A, 3, 2)`, or ``None``
            when the likelihood has no camera (its ``keypoints`` returns ``None``).
        primitive_probs: likelihood-weighted share of particles in each primitive,
            :math:`(B, T, A, K)` (the paper's Fig. 6); ``None`` for constant velocity.
        segments: per video, per arm, runs ``(start, end, k)`` (end exclusive) of the
            most probable primitive; empty lists for constant velocity.
        ess: effective sample size after weighting, :math:`(B, T)` (the smaller of the
            two arms' when they are weighted separately).
        log_evidence: ``log p(z_1..z_T)`` summed over non-degenerate frames, :math:`(B,)`.
        degenerate: frames where every particle (of an arm, when weighted separately)
            had likelihood 0, bool :math:`(B, T)`.
        free_probs: posterior probability of the dynamics' generic ("free") mode per
            frame and arm, :math:`(B, T, A)`; ``None`` when the dynamics has none.
        confidence: per frame and arm, in ``[0, 1]``, :math:`(B, T, A)`: the
            likelihood's reading of the posterior's spread (for the image likelihood,
            the weighted spread of elbow and wrist in the image relative to the arm's
            length); 0 on degenerate frames. Low values flag frames likely lost.
        history: with ``track(..., keep_history=True)``, every frame's filter step
            (:class:`~torchballet.track.filter.StepResult`: weighted particles, their
            log-weights and the resampling ancestors), for smoothing; else ``None``.
    """

    angles: torch.Tensor
    keypoints: torch.Tensor | None
    primitive_probs: torch.Tensor | None
    segments: Segments
    ess: torch.Tensor
    log_evidence: torch.Tensor
    degenerate: torch.Tensor
    free_probs: torch.Tensor | None = None
    confidence: torch.Tensor | None = None
    history: list[StepResult] | None = None

    def __repr__(self) -> str:
        b, t = self.angles.shape[:2]
        k = 0 if self.primitive_probs is None else int(self.primitive_probs.shape[-1])
        extra = "" if self.confidence is None else (
            f", mean confidence={float(self.confidence.mean()):.2f}"
        )
        return (
            f"TrackResult(B={b}, T={t}, K={k}, degenerate frames="
            f"{int(self.degenerate.sum())}{extra})"
        )

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.angles.shape[1])

    def save(
        self,
        folder: str | os.PathLike[str],
        *,
        primitive_names: list[str] | None = None,
        fps: float | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> list[Path]:
        """Write ``track.npz`` and ``track.json`` of video 0 into ``folder``.

        Each file is written under a temporary name and renamed when complete, so an
        interrupted save leaves no partial file. Existing files of those names are
        replaced (the CLI asks first; see ``--overwrite``).

        Args:
            folder: the output folder (created if missing).
            primitive_names: readable names of the model's primitives, for the segments.
            fps: frames per second of the video, stored in ``track.json``.
            metadata: more JSON-serialisable keys for ``track.json``.

        Returns:
            the two paths written.
        """
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {
            "angles": self.angles[0].numpy(),
            "ess": self.ess[0].numpy(),
            "degenerate": self.degenerate[0].numpy(),
        }
        for key in ("keypoints", "primitive_probs", "free_probs", "confidence"):
            value = getattr(self, key)
            if value is not None:
                arrays[key] = value[0].numpy()
        k = 0 if self.primitive_probs is None else int(self.primitive_probs.shape[-1])
        names = primitive_names or [f"primitive {i}" for i in range(k)]
        doc: dict[str, Any] = dict(metadata or {})
        doc.update(
            {
                "frames": self.n_frames,
                "fps": fps,
                "angles": self.angles[0].tolist(),
                "keypoints": None if self.keypoints is None else self.keypoints[0].tolist(),
                "confidence": None if self.confidence is None else self.confidence[0].tolist(),
                "primitives": names,
                "segments": [
                    [
                        {"start": s, "end": e, "primitive": p, "name": names[p]}
                        for s, e, p in arm
                    ]
                    for arm in self.segments[0]
                ],
                "log_evidence": float(self.log_evidence[0]),
                "degenerate_frames": self.degenerate[0].nonzero().flatten().tolist(),
            }
        )
        npz, js = out / "track.npz", out / "track.json"
        _atomic_write(npz, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]
        _atomic_write(js, lambda fh: fh.write(json.dumps(doc, indent=1).encode()))
        return [npz, js]

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> TrackResult:
        """Read a result written by :meth:`save` (or ``torchballet track``), as ``B = 1``.

        Raises:
            ParseError: a file is missing or unreadable, or a key is missing.
        """
        d = Path(folder)
        npz, js = d / "track.npz", d / "track.json"
        try:
            with np.load(npz) as z:
                arrays = {k: torch.from_numpy(z[k]).unsqueeze(0) for k in z.files}
            doc = json.loads(js.read_text())
        except (OSError, ValueError) as exc:
            raise ParseError(f"cannot read a track result: {exc}", path=str(d)) from None
        for key in ("angles", "ess", "degenerate"):
            if key not in arrays:
                raise ParseError(f"track.npz has no {key!r} array", path=str(npz))
        segs = [
            [(int(s["start"]), int(s["end"]), int(s["primitive"])) for s in arm]
            for arm in doc.get("segments", [[], []])
        ]
        return cls(
            angles=arrays["angles"],
            keypoints=arrays.get("keypoints"),
            primitive_probs=arrays.get("primitive_probs"),
            segments=[segs],
            ess=arrays["ess"],
            log_evidence=torch.tensor([float(doc.get("log_evidence", 0.0))], dtype=torch.float64),
            degenerate=arrays["degenerate"],
            free_probs=arrays.get("free_probs"),
            confidence=arrays.get("confidence"),
        )


def _atomic_write(path: Path, write: Any) -> None:
    """Write ``path`` through a temporary file in its folder, renamed when complete."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise



def segments_from_probs(primitive_probs: torch.Tensor) -> Segments:
    """Segments from primitive probabilities: the argmax per frame, equal runs merged.

    Args:
        primitive_probs: :math:`(B, T, A, K)`.

    Returns:
        per video, per arm, a list of ``(start, end, k)`` covering ``0..T``.

    Example:
        >>> p = torch.tensor([[1., 0.], [1., 0.], [0., 1.]]).view(1, 3, 1, 2)
        >>> segments_from_probs(p)
        [[[(0, 2, 0), (2, 3, 1)]]]
    """
    best = primitive_probs.argmax(-1)  # (B, T, A)
    out: Segments = []
    for b in range(best.shape[0]):
        arms = []
        for a in range(best.shape[2]):
            vals, counts = torch.unique_consecutive(best[b, :, a], return_counts=True)
            ends = torch.cumsum(counts, 0).tolist()
            starts = [0, *ends[:-1]]
            arms.append([(int(s), int(e), int(v)) for s, e, v in zip(starts, ends, vals.tolist())])
        out.append(arms)
    return out


