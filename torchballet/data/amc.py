"""Reading Acclaim AMC motion files and CMU ASF/AMC pairs as motion clips.

An AMC file holds per-frame values of the degrees of freedom of an ASF skeleton
(:mod:`torchballet.data.asf`), in degrees for the CMU database.  :func:`load_amc`
reads a pair into a :class:`~torchballet.data.MotionClip` whose ``angles`` follow the
arm convention of :mod:`torchballet.body.kinematics`.  Values are checked where
they have a physical meaning: finite, rotations within ``+-1e4`` degrees,
translations within ``+-1e6`` ASF units, frame numbers counting up by one.  Errors
name the file and the line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import torch

from torchballet.body.skeleton import (
    ARM_JOINTS,
    ROT_DOFS,
    AsfSkeleton,
    check_arm_joints,
    skeleton_fk,
)
from torchballet.data._text import PathLike, parse_floats, read_lines
from torchballet.data.asf import parse_asf
from torchballet.data.clip import MotionClip
from torchballet.errors import ConfigError, ParseError

__all__ = ["AmcMotion", "MocapSkeleton", "parse_amc", "load_amc", "cmu_trial_files"]

#: The largest plausible rotation (degrees) and translation (ASF units) in an AMC file.
MAX_DEGREES = 1e4
MAX_TRANSLATION = 1e6
#: The largest frame number accepted (int64 and far beyond any capture).
_MAX_FRAME = 10**12


@dataclass(frozen=True)
class AmcMotion:
    """Per-frame values of every joint of an AMC file.

    Attributes:
        values: joint name (``"root"`` and bones with dofs) to its raw values with
            shape :math:`(T, n_{dof})`, float64, in the joint's dof order; rotations
            in degrees, translations in ASF units.
        frame_numbers: the frame numbers written in the file, shape :math:`(T,)`.
        path: the file it came from, for messages.
    """

    values: Mapping[str, torch.Tensor]
    frame_numbers: torch.Tensor
    path: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.frame_numbers.shape[0])


@dataclass(frozen=True)
class MocapSkeleton:
    """The full skeleton of an ASF/AMC clip (stored in :attr:`MotionClip.skeleton`).

    Attributes:
        asf: the parsed skeleton.
        motion: the raw per-frame degrees of every joint.
    """

    asf: AsfSkeleton
    motion: AmcMotion

    def fk(
        self, frames: int | slice | torch.Tensor | None = None
    ) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
        """Full-skeleton forward kinematics of some frames (see :func:`skeleton_fk`).

        Args:
            frames: an index, slice or index tensor into the ``T`` frames; all when ``None``.

        Returns:
            bone name (and ``"root"``) to ``(position, rotation)`` with shapes
            :math:`(..., 3)` and :math:`(..., 3, 3)`, ``...`` the selected frames.
        """
        sel = slice(None) if frames is None else frames
        return skeleton_fk(self.asf, {j: v[sel] for j, v in self.motion.values.items()})


def parse_amc(path: PathLike, skeleton: AsfSkeleton) -> AmcMotion:
    """Read an AMC motion file for ``skeleton``.

    Every frame must list every joint that has dofs (``root`` included), each once,
    with one value per dof; frame numbers must count up by one.

    Args:
        path: the ``.amc`` file.
        skeleton: its skeleton, from :func:`parse_asf`.

    Returns:
        the raw values of every joint (rotations in degrees).

    Raises:
        ParseError: with file and line for a missing or empty file, an unknown joint,
            a wrong number of values, a non-numeric, non-finite or implausible value
            (rotations beyond ``+-1e4`` degrees, translations beyond ``+-1e6`` units),
            frame numbers out of order or too large, a joint missing from a frame
            (also a truncated last frame), or a joint given twice in one frame.
    """
    p, lines = read_lines(path)
    n_dof = {j: len(skeleton.dof(j)) for j in skeleton.joints}
    required = [j for j, k in n_dof.items() if k > 0]
    rows: dict[str, list[tuple[float, ...]]] = {j: [] for j in required}
    frames: list[int] = []
    frame_line = 0
    current: set[str] = set()
    scale = 1.0  # radians files are converted to degrees
    # Per joint and dof the largest plausible raw value; set when the first frame
    # begins (the unit header cannot change after it).
    limits: dict[str, tuple[float, ...]] = {}
    lowest: dict[str, float] = {}

    def close_frame(at: int) -> None:
        lacking = [j for j in required if j not in current]
        if lacking:
            last = "truncated last frame: " if at == len(lines) else ""
            raise ParseError(
                f"{last}frame {frames[-1]} (begun at line {frame_line}) lacks joints {lacking[:6]}",
                p,
                at,
            )

    for n, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith(":"):
            if frames:
                raise ParseError(f"header keyword {s!r} after the first frame", p, n)
            kw = s.split()[0].upper()
            if kw == ":RADIANS":
                scale = 180.0 / math.pi
            elif kw == ":DEGREES":
                scale = 1.0
            continue
        toks = s.split()
        if len(toks) == 1 and toks[0].isascii() and toks[0].isdigit():
            num = int(toks[0])
            if num > _MAX_FRAME:
                raise ParseError(f"frame number {num} is too large (at most {_MAX_FRAME})", p, n)
            if not frames:
                for j in required:
                    joint_lim = tuple(
                        MAX_DEGREES / scale if d.startswith("r") else MAX_TRANSLATION
                        for d in skeleton.dof(j)
                    )
                    limits[j], lowest[j] = joint_lim, min(joint_lim)
            if frames:
                close_frame(n)
                if num != frames[-1] + 1:
                    raise ParseError(
                        f"frame numbers out of order: frame {num} after frame {frames[-1]}", p, n
                    )
            frames.append(num)
            frame_line = n
            current = set()
            continue
        joint = toks[0]
        if joint not in n_dof:
            if len(toks) == 1:
                raise ParseError(f"expected a frame number or a joint line, got {s!r}", p, n)
            known = ", ".join(list(skeleton.joints)[:8])
            raise ParseError(f"unknown joint {joint!r} (skeleton has {known}, ...)", p, n)
        if not frames:
            raise ParseError(f"joint line {s!r} before the first frame number", p, n)
        if joint in current:
            raise ParseError(f"joint {joint!r} given twice in frame {frames[-1]}", p, n)
        k = n_dof[joint]
        if k == 0:
            if len(toks) != 1:
                raise ParseError(f"joint {joint!r} has no dofs but the line has values", p, n)
            current.add(joint)
            continue
        try:  # fast path; the checked one below names the bad token
            vals = tuple(map(float, toks[1:]))
            ok = len(vals) == k and math.isfinite(sum(vals))
            ok = ok and max(map(abs, vals)) <= lowest[joint]  # NaN fails the line above
        except ValueError:
            ok = False
        if not ok:
            dof = skeleton.dof(joint)
            what = f"joint {joint!r} ({' '.join(dof)})"
            vals = parse_floats(toks[1:], k, p, n, what)
            for d, val, lim in zip(dof, vals, limits[joint]):
                if abs(val) > lim:
                    unit = "degrees" if d.startswith("r") else "ASF units"
                    shown = val * scale if d.startswith("r") else val
                    raise ParseError(
                        f"{what}: {d} = {shown:g} {unit} is not plausible "
                        f"(|value| > {MAX_DEGREES if d.startswith('r') else MAX_TRANSLATION:g})",
                        p,
                        n,
                    )
        rows[joint].append(vals)
        current.add(joint)
    if not frames:
        raise ParseError("no frames in AMC file (empty or header only)", p, len(lines) or None)
    close_frame(len(lines))

    values: dict[str, torch.Tensor] = {}
    for j in required:
        v = torch.tensor(rows[j], dtype=torch.float64).reshape(len(frames), n_dof[j])
        if scale != 1.0:
            rot = torch.tensor([d.startswith("r") for d in skeleton.dof(j)])
            v[:, rot] *= scale
        values[j] = v
    return AmcMotion(values=values, frame_numbers=torch.tensor(frames, dtype=torch.int64), path=p)


def _arm_angles(skeleton: AsfSkeleton, motion: AmcMotion) -> torch.Tensor:
    """Per frame the arm angles ``(T, A=2, J=4)`` in radians, left arm mirrored."""
    arms = []
    for humerus, radius in ARM_JOINTS:
        hd, rd = skeleton.dof(humerus), skeleton.dof(radius)
        h = motion.values[humerus][:, [hd.index(d) for d in ROT_DOFS]]
        e = motion.values[radius][:, [rd.index("rx")]]
        arms.append(torch.cat([h, e], dim=-1))
    ang = torch.deg2rad(torch.stack(arms, dim=1))
    ang[:, 1, 1:3] = -ang[:, 1, 1:3]  # left arm mirrored: (rx, -ry, -rz, elbow)
    return ang


def load_amc(
    asf_path: PathLike | AsfSkeleton,
    amc_path: PathLike,
    fps: float = 120.0,
    name: str | None = None,
) -> MotionClip:
    """Load a CMU ASF/AMC pair as a two-arm motion clip.

    Args:
        asf_path: the skeleton ``.asf`` file, or an already parsed skeleton.
        amc_path: the motion ``.amc`` file.
        fps: the frame rate (AMC files do not store it; CMU captures at 120).
        name: the clip name; the AMC file's stem when ``None``.

    Returns:
        a clip with float32 ``angles`` of shape :math:`(T, A=2, J=4)` in radians: arm 0
        right, arm 1 left (stored mirrored, ``(rx, -ry, -rz, elbow)``), per arm the
        humerus ``rx ry rz`` and the radius ``rx``; ``skeleton`` is a
        :class:`MocapSkeleton` with the full skeleton and the raw degrees.

    Raises:
        ParseError: for a malformed file or a skeleton without both arms.
        ConfigError: for a non-positive ``fps``.

    Example:
        >>> clip = load_amc("05.asf", "05_02.amc")  # doctest: +SKIP
        >>> clip.angles.shape  # doctest: +SKIP
        torch.Size([1123, 2, 4])
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"fps must be a positive finite number, got {fps}")
    sk = asf_path if isinstance(asf_path, AsfSkeleton) else parse_asf(asf_path)
    check_arm_joints(sk)
    motion = parse_amc(amc_path, sk)
    angles = _arm_angles(sk, motion).to(torch.float32)
    return MotionClip(
        angles=angles,
        fps=float(fps),
        name=name if name is not None else Path(amc_path).stem,
        skeleton=MocapSkeleton(asf=sk, motion=motion),
    )


def cmu_trial_files(folder: PathLike, trial: str) -> tuple[Path, Path]:
    """The skeleton and motion files of the CMU trial ``trial`` (``"SS_TT"``) in ``folder``.

    The CMU database names a subject's skeleton ``SS.asf`` and its trials ``SS_TT.amc``.

    Args:
        folder: the folder holding the files.
        trial: the trial, e.g. ``"05_02"``.

    Returns:
        ``(asf, amc)`` paths (not checked for existence).

    Example:
        >>> [p.name for p in cmu_trial_files("cmu", "05_02")]
        ['05.asf', '05_02.amc']
    """
    d = Path(folder)
    return d / f"{trial.split('_')[0]}.asf", d / f"{trial}.amc"
