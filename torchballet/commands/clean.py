"""``torchballet clean IN.amc --asf S.asf --model M.pt --out OUT.amc``: fill and denoise arm mocap.

The arm angles of an AMC file (``rhumerus``/``lhumerus`` rx ry rz, ``rradius``/
``lradius`` rx: what the motion model covers) are filtered with the learned mixture
and the angle likelihood, then smoothed offline
(:func:`~torchballet.track.smoother.smooth`): frames marked missing are filled and the
others denoised. Missing values are ``nan`` tokens in those joints' lines, or whole
frames named with ``--missing 120-135,200``.

``--out OUT.amc`` writes the same file with only the covered arm values replaced;
every other line (other joints, header, comments) is copied byte for byte, so the
other joints keep their values exactly and the file reads back with
:func:`~torchballet.data.load_amc`. ``--out OUT.npz`` writes the cleaned angles
(radians, the package's arm convention), their posterior standard deviations, the
input with NaN where missing, the missing mask, the frame numbers and, when the file's
frame rate is the model's, the smoothed primitive probabilities. Outputs are written
to a temporary name and renamed into place; an existing one is replaced only with
``--overwrite``.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchballet.commands import _io
from torchballet.errors import ConfigError, ParseError, ValueRangeError

__all__ = [
    "register",
    "run",
    "clean_angles",
    "CleanResult",
    "read_amc_with_gaps",
    "write_amc",
    "parse_frame_ranges",
    "ArmSlots",
]

#: Tokens read as a missing value (case-insensitive).
MISSING_TOKENS = frozenset({"nan", "-nan", "+nan"})
#: Most particles accepted by ``--particles``.
MAX_PARTICLES = 100_000


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``clean`` subcommand to ``subparsers`` (sets ``func`` to :func:`run`)."""
    p = subparsers.add_parser(
        "clean",
        help="fill gaps in and denoise the arm angles of an AMC mocap file",
        description=(
            "Fill missing frames (nan values or --missing) and denoise the arm joints of "
            "an AMC file with the learned motion model and an offline smoother."
        ),
    )
    p.add_argument("input", metavar="IN.amc", help="the AMC motion file")
    p.add_argument("--asf", required=True, help="its ASF skeleton")
    p.add_argument("--model", required=True, help="model file written by `torchballet learn`")
    p.add_argument("--out", required=True, help="OUT.amc (the cleaned file) or OUT.npz (arrays)")
    p.add_argument(
        "--amc-fps", type=_io.positive_float, default=120.0, help="frame rate of IN.amc (120)"
    )
    p.add_argument(
        "--noise-deg",
        type=_io.positive_float,
        default=2.0,
        help="standard deviation of the noise on the arm angles, degrees (default 2)",
    )
    p.add_argument(
        "--missing",
        default=None,
        help="frames (numbers as in the file) missing entirely, e.g. 120-135,200",
    )
    p.add_argument(
        "--fill-only",
        action="store_true",
        help="keep the seen values as they are; only fill the missing ones",
    )
    p.add_argument(
        "--particles",
        type=_io.int_at_least(16, MAX_PARTICLES),
        default=256,
        help="particles of the filter (default 256)",
    )
    p.add_argument("--seed", type=_io.seed_int, default=0, help="seed of the filter (default 0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``torchballet clean`` with parsed arguments; returns the exit code.

    Every user mistake is one line on stderr and exit code 2.
    """
    return _io.run_command("clean", _run, args)


# --------------------------------------------------------------------------- reading


def parse_frame_ranges(text: str | None) -> list[tuple[int, int]]:
    """``"120-135,200"`` -> ``[(120, 135), (200, 200)]`` (inclusive frame numbers).

    Raises:
        ConfigError: for anything but comma-separated numbers and ``a-b`` ranges.

    Example:
        >>> parse_frame_ranges("3-5, 9")
        [(3, 5), (9, 9)]
    """
    if text is None or not text.strip():
        return []
    out = []
    for part in text.split(","):
        item = part.strip()
        lo, sep, hi = item.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise ConfigError(
                f"--missing: {item!r} is not a frame number or a range a-b (e.g. 120-135,200)"
            ) from None
        if a > b or a < 0:
            raise ConfigError(f"--missing: range {item!r} is empty or negative")
        out.append((a, b))
    return out


@dataclass(frozen=True)
class ArmSlots:
    """Where the covered arm values sit in an AMC file's text.

    Attributes:
        lines: the file's lines with their line endings (latin-1 decoded, lossless).
        slots: per frame, arm and joint angle ``(line index, token index)`` of the
            value, :math:`(T, A, J, 2)` long.
        radians: the file declares ``:RADIANS`` (values are written back in radians).
        frame_numbers: the numbers of the frames as written, :math:`(T,)`.
    """

    lines: list[str]
    slots: torch.Tensor
    radians: bool
    frame_numbers: torch.Tensor


def read_amc_with_gaps(
    amc_path: str | os.PathLike[str], skeleton: Any, missing_frames: Sequence[tuple[int, int]] = ()
) -> tuple[torch.Tensor, ArmSlots, Any]:
    """Read an AMC file whose arm values may be ``nan``, and where its arm values sit.

    The file is checked by :func:`~torchballet.data.parse_amc` (every frame, joint and
    value, errors naming this file and line) with the missing arm values read as 0;
    ``nan`` in any other joint is refused (only the arms can be filled).

    Args:
        amc_path: the AMC file.
        skeleton: its parsed :class:`~torchballet.body.skeleton.AsfSkeleton`.
        missing_frames: inclusive ranges of frame numbers missing entirely.

    Returns:
        ``(angles (T, A, J) radians with NaN where missing, ArmSlots, AmcMotion)``.

    Raises:
        ParseError: a malformed file, ``nan`` outside the arm values, or a
            ``--missing`` frame that is not in the file.
    """
    from torchballet.body.skeleton import ARM_JOINTS, ROT_DOFS, check_arm_joints
    from torchballet.data import load_amc

    check_arm_joints(skeleton)
    path = str(amc_path)
    with _io.reading(amc_path):
        raw = Path(amc_path).read_bytes()
    text = raw.decode("latin-1")
    lines = text.splitlines(keepends=True)
    # Per arm joint, the (arm, j) of each of its dofs that the model covers.
    covered: dict[str, dict[int, tuple[int, int]]] = {}
    for arm, (humerus, radius) in enumerate(ARM_JOINTS):
        hd = skeleton.dof(humerus)
        covered[humerus] = {1 + hd.index(d): (arm, j) for j, d in enumerate(ROT_DOFS)}
        covered[radius] = {1 + skeleton.dof(radius).index("rx"): (arm, 3)}
    sanitized = list(lines)
    nan_at: list[tuple[int, int, int]] = []  # (frame index, arm, j)
    slot_rows: list[tuple[int, int, int, int, int]] = []  # (frame, arm, j, line, token)
    frame = -1
    for i, line in enumerate(lines):
        toks = line.split()
        if not toks or toks[0].startswith("#") or toks[0].startswith(":"):
            continue
        if len(toks) == 1 and toks[0].isascii() and toks[0].isdigit():
            frame += 1
            continue
        joint = toks[0]
        bad = [k for k, tok in enumerate(toks) if k > 0 and tok.lower() in MISSING_TOKENS]
        if joint in covered:
            for k, (arm, j) in covered[joint].items():
                slot_rows.append((frame, arm, j, i, k))
            others = [k for k in bad if k not in covered[joint]]
            if others:
                raise ParseError(
                    f"joint {joint!r} has a missing value in a dof the motion model does not "
                    "cover; only the humerus rx ry rz and radius rx can be filled",
                    path,
                    i + 1,
                )
            for k in bad:
                nan_at.append((frame, *covered[joint][k]))
            if bad:
                toks = [("0" if k in bad else tok) for k, tok in enumerate(toks)]
                sanitized[i] = " ".join(toks) + "\n"
        elif bad:
            raise ParseError(
                f"joint {joint!r} has a missing value; only the arm joints "
                f"({', '.join(j for pair in ARM_JOINTS for j in pair)}) can be filled",
                path,
                i + 1,
            )
    motion_clip = _load_sanitized(path, sanitized, skeleton, load_amc) if nan_at else None
    if motion_clip is None:
        motion_clip = load_amc(skeleton, amc_path)
    angles = motion_clip.angles.clone()
    motion = motion_clip.skeleton.motion
    t_len = angles.shape[0]
    for f, arm, j in nan_at:
        angles[f, arm, j] = math.nan
    numbers = motion.frame_numbers
    for lo, hi in missing_frames:
        sel = (numbers >= lo) & (numbers <= hi)
        if not bool(sel.any()):
            raise ParseError(
                f"--missing {lo}-{hi}: no such frames (the file has frames "
                f"{int(numbers[0])}-{int(numbers[-1])})",
                path,
            )
        angles[sel] = math.nan
    slots = torch.zeros(t_len, 2, 4, 2, dtype=torch.long)
    for f, arm, j, line_i, tok in slot_rows:
        slots[f, arm, j] = torch.tensor([line_i, tok])
    radians = any(ln.strip().upper().startswith(":RADIANS") for ln in lines[:50])
    return angles, ArmSlots(lines, slots, radians, numbers.clone()), motion


def _load_sanitized(path: str, sanitized: list[str], skeleton: Any, load_amc: Any) -> Any:
    """``load_amc`` of the text with missing values as 0; errors name the real file."""
    fd, tmp = tempfile.mkstemp(suffix=".amc")
    try:
        with os.fdopen(fd, "w", encoding="latin-1", newline="") as fh:
            fh.write("".join(sanitized))
        try:
            return load_amc(skeleton, tmp)
        except ParseError as exc:
            msg = str(exc)
            prefix = f"{exc.path}:{exc.line}: " if exc.line is not None else f"{exc.path}: "
            raise ParseError(msg.removeprefix(prefix), path, exc.line) from None
    finally:
        os.unlink(tmp)


# --------------------------------------------------------------------------- cleaning


@dataclass
class CleanResult:
    """The cleaned arm angles of one clip.

    Attributes:
        angles: radians :math:`(T, A, J)` (left arm mirrored, the package convention).
        std: posterior standard deviations, radians :math:`(T, A, J)`.
        missing: the entries that were missing, bool :math:`(T, A, J)`.
        primitive_probs: smoothed primitive probabilities :math:`(T, A, K)`, or ``None``.
    """

    angles: torch.Tensor
    std: torch.Tensor
    missing: torch.Tensor
    primitive_probs: torch.Tensor | None


def clean_angles(
    observations: torch.Tensor,
    model: Any,
    fps: float,
    *,
    noise_std: float,
    n_particles: int = 256,
    seed: int = 0,
    fill_only: bool = False,
    progress: bool | None = None,
) -> CleanResult:
    """Fill the NaN entries of arm angles and denoise the others.

    The learned mixture (``MixtureConfig.for_mocap()``) filters the observations with
    :class:`~torchballet.likelihood.angles.AngleLikelihood` (``noise_std``), and
    :func:`~torchballet.track.smoother.smooth` smooths the stored run. The result is
    put on the observations' branch (whole turns) frame by frame.

    Args:
        observations: radians :math:`(T, A, J)`, NaN where missing.
        model: the :class:`~torchballet.learn.model.MotionModel`.
        fps: frame rate of the observations.
        noise_std: radians, the observation noise.
        n_particles: ``P``.
        seed: the filter's seed.
        fill_only: keep the seen entries unchanged.
        progress: the tracker's progress bar (``None``: on a terminal for long clips).

    Returns:
        the :class:`CleanResult` (primitive probabilities only when ``fps`` is the
        model's rate, within 1%: the mixture's durations are in the model's frames).

    Raises:
        ValueRangeError: when an arm joint angle is missing in every frame.
    """
    from torchballet.likelihood.angles import AngleLikelihood, wrap_angle
    from torchballet.track import MixtureConfig, MixtureDynamics, Tracker
    from torchballet.track.smoother import smooth

    obs = observations.to(torch.float32)
    missing = torch.isnan(obs)
    never = missing.all(0)
    if bool(never.any()):
        arm, j = (int(i) for i in torch.nonzero(never)[0])
        side = ("right", "left")[arm]
        raise ValueRangeError(
            f"the {side} arm's angle {j} (rx ry rz elbow) is missing in every frame; "
            "nothing to fill it from"
        )
    ref = _fill_linear(obs)  # every entry observed or interpolated
    dyn = MixtureDynamics(model, MixtureConfig.for_mocap())
    tracker = Tracker(
        model, AngleLikelihood(noise_std), n_particles=n_particles, dynamics=dyn, seed=seed
    )
    res = tracker.track(obs, ref[0], progress=progress, keep_history=True)
    sm = smooth(res, dyn, fps)
    angles = sm.angles[0]
    angles = ref + wrap_angle(angles - ref)  # the observations' branch
    if fill_only:
        angles = torch.where(missing, angles, obs)
    same_rate = abs(fps - float(model.fps)) <= 0.01 * float(model.fps)
    probs = sm.primitive_probs[0] if same_rate and sm.primitive_probs is not None else None
    return CleanResult(angles, sm.std[0], missing, probs)


def _fill_linear(obs: torch.Tensor) -> torch.Tensor:
    """Each entry linearly interpolated over time across its NaN (constant at the ends)."""
    t_len = obs.shape[0]
    y = obs.reshape(t_len, -1).double().numpy()
    t = np.arange(t_len, dtype=np.float64)
    out = np.empty_like(y)
    for c in range(y.shape[1]):
        seen = ~np.isnan(y[:, c])
        out[:, c] = np.interp(t, t[seen], y[seen, c])
    return torch.from_numpy(out).to(torch.float32).reshape(obs.shape)


# --------------------------------------------------------------------------- writing


def write_amc(path: str | os.PathLike[str], slots: ArmSlots, angles: torch.Tensor) -> None:
    """Write the AMC text with the covered arm values replaced by ``angles``.

    Args:
        path: the file to write (the caller makes it atomic).
        slots: from :func:`read_amc_with_gaps`.
        angles: radians :math:`(T, A, J)`, the package's convention (left arm mirrored).
    """
    vals = angles.double().clone()
    vals[:, 1, 1:3] = -vals[:, 1, 1:3]  # back to the file's left-arm signs
    if not slots.radians:
        vals = torch.rad2deg(vals)
    lines = list(slots.lines)
    edits: dict[int, dict[int, float]] = {}
    for (li, tok), v in zip(slots.slots.reshape(-1, 2).tolist(), vals.reshape(-1).tolist()):
        edits.setdefault(li, {})[tok] = v
    for li, tokens in edits.items():
        line = lines[li]
        body = line.rstrip("\r\n")
        ending = line[len(body) :]
        indent = body[: len(body) - len(body.lstrip())]
        toks = body.split()
        for k, v in tokens.items():
            toks[k] = f"{v:.6f}"
        lines[li] = indent + " ".join(toks) + ending
    with open(path, "w", encoding="latin-1", newline="") as fh:
        fh.write("".join(lines))


def _run(args: argparse.Namespace) -> int:
    from torchballet.data import parse_asf
    from torchballet.learn.model import MotionModel

    # 1. Every path and the output target before any work.
    amc_path = _io.input_file(args.input, "IN.amc")
    asf_path = _io.input_file(args.asf, "--asf")
    model_path = _io.input_file(args.model, "--model")
    out = Path(args.out)
    kind = out.suffix.lower()
    if kind not in (".amc", ".npz"):
        raise ConfigError(f"--out {args.out!r} must end in .amc or .npz")
    ranges = parse_frame_ranges(args.missing)
    plan = _io.OutputPlan("clean", overwrite=args.overwrite)
    target = plan.file(out, "--out")
    if target.exists() and target.resolve() == amc_path.resolve():
        raise ConfigError("--out is the input file; write the cleaned file elsewhere")
    # 2. Parse the inputs.
    skeleton = parse_asf(asf_path)
    obs, slots, _ = read_amc_with_gaps(amc_path, skeleton, ranges)
    with _io.reading(model_path):
        model = _io.load_quietly(lambda: MotionModel.load(model_path))
    if int(model.n_joints) != 4:
        raise ConfigError(f"{model_path}: the model has {model.n_joints} joints per arm, not 4")
    n_missing = int(torch.isnan(obs).any(-1).any(-1).sum())
    # 3. Clean and write under a temporary name.
    res = clean_angles(
        obs,
        model,
        args.amc_fps,
        noise_std=math.radians(args.noise_deg),
        n_particles=args.particles,
        seed=args.seed,
        fill_only=args.fill_only,
        progress=False if args.no_progress else None,
    )
    with plan.staged() as staged:
        tmp = staged[target]
        if kind == ".amc":
            write_amc(tmp, slots, res.angles)
        else:
            arrays: dict[str, np.ndarray] = {
                "angles": res.angles.numpy(),
                "std": res.std.numpy(),
                "observed": obs.numpy(),
                "missing": res.missing.numpy(),
                "frame_numbers": slots.frame_numbers.numpy(),
                "fps": np.asarray(args.amc_fps),
            }
            if res.primitive_probs is not None:
                arrays["primitive_probs"] = res.primitive_probs.numpy()
                arrays["primitive_names"] = np.asarray([p.name for p in model.primitives])
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    note = ""
    if kind == ".npz" and res.primitive_probs is None:
        note = (
            f" (no primitive probabilities: {args.amc_fps:g} fps is not the model's {model.fps:g})"
        )
    print(
        f"cleaned {obs.shape[0]} frames ({n_missing} with missing arm values); wrote {target}{note}"
    )
    return 0
