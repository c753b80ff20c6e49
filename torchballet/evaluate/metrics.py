"""Tracking metrics: keypoint error, the lost-frame rule, confidence detection.

One definition of each, used by every study, script and report:

* the **arm length** is the full arm, ``upper_arm_length + forearm_length`` of the
  body, in pixels (times the camera's scale) for video and in centimetres for 3-D
  mocap (:func:`arm_length_px`, :func:`arm_length_cm`);
* the **keypoint error** of a frame is the mean distance of the elbows and wrists
  of both arms (the shoulders are fixed on the torso and carry no information);
* a frame is **lost** when its error exceeds :data:`LOST_FRACTION` (15%) of the arm
  length (:func:`lost_frames`);
* a **confidence** flags a frame when it is below a threshold; its detection rate is
  the share of lost frames flagged and its false-alarm rate the share of kept
  (not lost) frames flagged (:func:`detection_rates`, :func:`confidence_roc`).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from torchballet._checks import check_shape
from torchballet.body.camera import Camera
from torchballet.body.kinematics import ArmBody, forward_kinematics
from torchballet.errors import ShapeError, ValueRangeError

__all__ = [
    "LOST_FRACTION",
    "arm_length_px",
    "arm_length_cm",
    "keypoint_errors",
    "joint_errors_cm",
    "lost_frames",
    "lost_share",
    "tracking_scores",
    "detection_rates",
    "ConfidenceROC",
    "confidence_roc",
]

#: A frame is lost when its keypoint error exceeds this share of the arm length.
LOST_FRACTION = 0.15


def arm_length_px(body: ArmBody, camera: Camera) -> float:
    """The full arm, shoulder to wrist, in pixels: the unit of ``% of arm length``.

    Args:
        body: the body model (metres).
        camera: the camera (pixels per metre in ``camera.scale``).

    Returns:
        ``(upper_arm_length + forearm_length) * camera.scale``.

    Example:
        >>> arm_length_px(ArmBody(), Camera(scale=100.0, center=(0.0, 0.0)))
        56.0...
    """
    return (body.upper_arm_length + body.forearm_length) * camera.scale


def arm_length_cm(body: ArmBody) -> float:
    """The full arm, shoulder to wrist, in centimetres (3-D mocap errors).

    Args:
        body: the body model, e.g. the subject's skeleton from ``body_from_asf``.

    Returns:
        ``100 * (upper_arm_length + forearm_length)``.
    """
    return 100.0 * (body.upper_arm_length + body.forearm_length)


def keypoint_errors(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """Mean 2-D distance of the elbows and wrists per frame.

    Args:
        pred: keypoints (shoulder, elbow, wrist) with shape :math:`(..., T, A=2, 3, 2)`.
        truth: the true keypoints, same shape.

    Returns:
        the per-frame mean pixel error of the 4 elbow and wrist points, :math:`(..., T)`.

    Raises:
        ShapeError: when the shapes differ or are not ``(..., A=2, 3, 2)``.

    Example:
        >>> truth = torch.zeros(5, 2, 3, 2)
        >>> keypoint_errors(truth + torch.tensor([3.0, 4.0]), truth)
        tensor([5., 5., 5., 5., 5.])
    """
    check_shape(pred, ("...", 2, 3, 2), "pred")
    check_shape(truth, ("...", 2, 3, 2), "truth")
    if pred.shape != truth.shape:
        raise ShapeError(
            f"pred and truth keypoints must have the same shape, got {tuple(pred.shape)} "
            f"and {tuple(truth.shape)}"
        )
    d = (pred[..., 1:, :] - truth[..., 1:, :]).norm(dim=-1)  # (..., T, A, 2)
    return d.mean(dim=(-2, -1))


def joint_errors_cm(est: torch.Tensor, truth: torch.Tensor, body: ArmBody) -> torch.Tensor:
    """Mean 3-D distance of the elbows and wrists per frame, in centimetres.

    Forward kinematics with the subject's skeleton makes the error free of the
    angle convention (Euler branches, wrapping).

    Args:
        est: estimated joint angles, radians, :math:`(..., T, A=2, J=4)`.
        truth: true joint angles, same shape.
        body: the skeleton (metres).

    Returns:
        per-frame mean elbow/wrist distance in cm, :math:`(..., T)`.

    Raises:
        ShapeError: when the shapes differ or are not ``(..., A=2, J=4)``.
    """
    check_shape(est, ("...", 2, 4), "est")
    check_shape(truth, ("...", 2, 4), "truth")
    if est.shape != truth.shape:
        raise ShapeError(
            f"est and truth angles must have the same shape, got {tuple(est.shape)} and "
            f"{tuple(truth.shape)}"
        )
    fk_e = forward_kinematics(est, body)[..., 1:, :]
    fk_t = forward_kinematics(truth, body)[..., 1:, :]
    return 100.0 * (fk_e - fk_t).norm(dim=-1).mean(dim=(-2, -1))


def _check_arm(arm_length: float) -> None:
    if not arm_length > 0:
        raise ValueRangeError(f"arm_length must be > 0, got {arm_length}")


def lost_frames(errors: torch.Tensor, arm_length: float) -> torch.Tensor:
    """THE lost-frame rule: error above :data:`LOST_FRACTION` of the arm length.

    Args:
        errors: per-frame errors :math:`(..., T)` in the unit of ``arm_length``
            (pixels with :func:`arm_length_px`, cm with :func:`arm_length_cm`).
        arm_length: the full arm in the same unit.

    Returns:
        bool :math:`(..., T)`, ``True`` where the frame is lost.

    Example:
        >>> lost_frames(torch.tensor([1.0, 9.0, 15.0, 16.0]), 100.0)
        tensor([False, False, False,  True])
    """
    _check_arm(arm_length)
    return errors > LOST_FRACTION * arm_length


def lost_share(errors: torch.Tensor, arm_length: float) -> float:
    """Share in ``[0, 1]`` of the frames lost by :func:`lost_frames`."""
    return float(lost_frames(errors, arm_length).float().mean())


def tracking_scores(errors: torch.Tensor, arm_length: float) -> dict[str, float]:
    """The standard summary of per-frame errors, as a plain dict.

    Args:
        errors: per-frame errors :math:`(T,)` (or any shape, pooled) in the unit of
            ``arm_length``.
        arm_length: the full arm in the same unit.

    Returns:
        ``mean_error`` (the unit of ``errors``), ``mean_error_pct_arm``,
        ``lost_frames_pct`` (0-100) and ``frames``.

    Example:
        >>> tracking_scores(torch.tensor([5.0, 25.0]), 100.0)["lost_frames_pct"]
        50.0
    """
    _check_arm(arm_length)
    if errors.numel() == 0:
        raise ValueRangeError("no frames to score (errors is empty)")
    mean = float(errors.float().mean())
    return {
        "mean_error": mean,
        "mean_error_pct_arm": 100.0 * mean / arm_length,
        "lost_frames_pct": 100.0 * lost_share(errors, arm_length),
        "frames": int(errors.numel()),
    }


def _check_pair(confidence: torch.Tensor, lost: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    if confidence.shape != lost.shape:
        raise ShapeError(
            f"confidence and lost must have the same shape, got {tuple(confidence.shape)} "
            f"and {tuple(lost.shape)}"
        )
    c = confidence.detach().flatten().double()
    if bool(torch.isnan(c).any()):
        raise ValueRangeError("confidence has NaN values")
    return c, lost.detach().flatten().bool()


def detection_rates(
    confidence: torch.Tensor, lost: torch.Tensor, threshold: float
) -> dict[str, float]:
    """How well ``confidence < threshold`` flags the lost frames.

    Args:
        confidence: per-frame confidence, higher = more trustworthy, any shape.
        lost: bool, same shape (from :func:`lost_frames`).
        threshold: a frame is flagged when its confidence is below it.

    Returns:
        ``detection_rate`` (flagged share of lost frames; NaN without lost frames),
        ``false_alarm_rate`` (flagged share of kept frames; NaN without kept frames),
        ``lost`` and ``kept`` frame counts.

    Example:
        >>> c = torch.tensor([0.1, 0.9, 0.2, 0.8])
        >>> detection_rates(c, torch.tensor([True, False, False, False]), 0.5)
        {'detection_rate': 1.0, 'false_alarm_rate': 0.333..., 'lost': 1, 'kept': 3}
    """
    c, y = _check_pair(confidence, lost)
    flagged = c < threshold
    n_lost, n_kept = int(y.sum()), int((~y).sum())
    return {
        "detection_rate": float((flagged & y).sum()) / n_lost if n_lost else float("nan"),
        "false_alarm_rate": float((flagged & ~y).sum()) / n_kept if n_kept else float("nan"),
        "lost": n_lost,
        "kept": n_kept,
    }


class ConfidenceROC(NamedTuple):
    """The ROC of a confidence as a detector of lost frames.

    Attributes:
        thresholds: increasing thresholds :math:`(N,)`; at ``thresholds[i]`` a frame is
            flagged when its confidence is below it (the last one flags every frame).
        detection_rate: flagged share of lost frames at each threshold, :math:`(N,)`.
        false_alarm_rate: flagged share of kept frames at each threshold, :math:`(N,)`.
        auc: area under the curve of detection against false alarm (0.5 = chance,
            1 = perfect); NaN when there are no lost or no kept frames.
    """

    thresholds: torch.Tensor
    detection_rate: torch.Tensor
    false_alarm_rate: torch.Tensor
    auc: float

    def at_false_alarm(self, max_false_alarm: float) -> dict[str, float]:
        """The best detection with at most ``max_false_alarm`` false alarms.

        Returns:
            ``threshold``, ``detection_rate``, ``false_alarm_rate`` of that operating
            point (the all-kept point, threshold ``-inf``, when none qualifies).
        """
        ok = self.false_alarm_rate <= max_false_alarm
        if not bool(ok.any()):
            return {"threshold": float("-inf"), "detection_rate": 0.0, "false_alarm_rate": 0.0}
        det = torch.where(ok, self.detection_rate, torch.full_like(self.detection_rate, -1.0))
        i = int(det.argmax())
        return {
            "threshold": float(self.thresholds[i]),
            "detection_rate": float(self.detection_rate[i]),
            "false_alarm_rate": float(self.false_alarm_rate[i]),
        }


def confidence_roc(confidence: torch.Tensor, lost: torch.Tensor) -> ConfidenceROC:
    """The ROC of ``confidence < threshold`` as a detector of lost frames.

    Vectorised: the frames are sorted once by confidence and the counts taken by a
    cumulative sum; tied confidences enter together.

    Args:
        confidence: per-frame confidence, higher = more trustworthy, any shape.
        lost: bool, same shape (from :func:`lost_frames`).

    Returns:
        the :class:`ConfidenceROC`, one threshold just above each distinct confidence.

    Example:
        >>> roc = confidence_roc(torch.tensor([0.1, 0.2, 0.8, 0.9]),
        ...                      torch.tensor([True, True, False, False]))
        >>> roc.auc
        1.0
    """
    c, y = _check_pair(confidence, lost)
    if c.numel() == 0:
        raise ValueRangeError("no frames to score (confidence is empty)")
    order = torch.argsort(c)
    c, y = c[order], y[order].double()
    # the last index of each run of equal confidences: flag everything up to it
    last = torch.ones_like(c, dtype=torch.bool)
    last[:-1] = c[1:] != c[:-1]
    n_lost, n_kept = float(y.sum()), float((1 - y).sum())
    tp = torch.cumsum(y, 0)[last]
    fp = torch.cumsum(1 - y, 0)[last]
    nan = torch.full_like(tp, float("nan"))
    det = tp / n_lost if n_lost else nan
    fa = fp / n_kept if n_kept else nan
    # thresholds just above each distinct value: next distinct value, or +inf
    vals = c[last]
    thr = torch.cat([vals[1:], vals.new_full((1,), float("inf"))])
    if n_lost and n_kept:
        x = torch.cat([fa.new_zeros(1), fa])
        h = torch.cat([det.new_zeros(1), det])
        auc = float(torch.trapezoid(h, x))
    else:
        auc = float("nan")
    return ConfidenceROC(thr.float(), det.float(), fa.float(), auc)
