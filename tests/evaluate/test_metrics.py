from __future__ import annotations

import doctest

import pytest
import torch

import torchballet.evaluate.metrics as metrics_module
from torchballet.body import ArmBody, Camera
from torchballet.errors import ShapeError, ValueRangeError
from torchballet.evaluate.metrics import (
    LOST_FRACTION,
    arm_length_cm,
    arm_length_px,
    confidence_roc,
    detection_rates,
    joint_errors_cm,
    keypoint_errors,
    lost_frames,
    lost_share,
    tracking_scores,
)


def test_doctests() -> None:
    res = doctest.testmod(metrics_module, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted > 0


def test_arm_length_is_the_full_arm_times_scale() -> None:
    body = ArmBody(upper_arm_length=0.3, forearm_length=0.2)
    cam = Camera(scale=150.0, center=(0.0, 0.0))
    assert arm_length_px(body, cam) == pytest.approx(75.0)
    assert arm_length_cm(body) == pytest.approx(50.0)


def test_keypoint_errors_ignore_the_shoulders() -> None:
    truth = torch.zeros(4, 2, 3, 2)
    pred = truth.clone()
    pred[:, :, 0] += 100.0  # shoulders are not scored
    pred[1, 0, 2] = torch.tensor([4.0, 0.0])  # one wrist off by 4 px in frame 1
    err = keypoint_errors(pred, truth)
    assert err.shape == (4,)
    assert err.tolist() == pytest.approx([0.0, 1.0, 0.0, 0.0])


def test_keypoint_errors_batched() -> None:
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(3, 5, 2, 3, 2, generator=g), torch.randn(3, 5, 2, 3, 2, generator=g)
    err = keypoint_errors(a, b)
    assert err.shape == (3, 5)
    assert torch.allclose(err[1], keypoint_errors(a[1], b[1]))


def test_keypoint_errors_bad_shapes() -> None:
    with pytest.raises(ShapeError):
        keypoint_errors(torch.zeros(4, 2, 3, 2), torch.zeros(5, 2, 3, 2))
    with pytest.raises(ShapeError):
        keypoint_errors(torch.zeros(4, 2, 2, 2), torch.zeros(4, 2, 2, 2))


def test_joint_errors_cm() -> None:
    body = ArmBody()
    a = torch.zeros(6, 2, 4)
    assert torch.allclose(joint_errors_cm(a, a, body), torch.zeros(6))
    b = a.clone()
    b[:, 0, 3] = 0.5  # bend the right elbow: only the right wrist moves
    err = joint_errors_cm(b, a, body)
    assert bool((err > 0).all()) and err.shape == (6,)
    with pytest.raises(ShapeError):
        joint_errors_cm(a, a[:3], body)


def test_lost_frame_rule_is_strictly_above_fifteen_percent() -> None:
    assert LOST_FRACTION == 0.15
    err = torch.tensor([0.0, 14.9, 15.0, 15.1, 80.0])
    assert lost_frames(err, 100.0).tolist() == [False, False, False, True, True]
    assert lost_share(err, 100.0) == pytest.approx(0.4)
    with pytest.raises(ValueRangeError):
        lost_frames(err, 0.0)


def test_tracking_scores() -> None:
    s = tracking_scores(torch.tensor([10.0, 30.0]), 100.0)
    assert s == pytest.approx(
        {"mean_error": 20.0, "mean_error_pct_arm": 20.0, "lost_frames_pct": 50.0, "frames": 2}
    )
    with pytest.raises(ValueRangeError):
        tracking_scores(torch.zeros(0), 1.0)


def test_detection_rates() -> None:
    conf = torch.tensor([0.1, 0.2, 0.3, 0.9, 0.8, 0.05])
    lost = torch.tensor([True, True, False, False, False, False])
    r = detection_rates(conf, lost, 0.25)
    assert r["detection_rate"] == 1.0 and r["false_alarm_rate"] == pytest.approx(0.25)
    assert (r["lost"], r["kept"]) == (2, 4)
    none_lost = detection_rates(conf, torch.zeros(6, dtype=torch.bool), 0.5)
    assert none_lost["detection_rate"] != none_lost["detection_rate"]  # NaN
    with pytest.raises(ShapeError):
        detection_rates(conf, lost[:3], 0.5)
    with pytest.raises(ValueRangeError):
        detection_rates(torch.tensor([float("nan")]), torch.tensor([True]), 0.5)


def test_roc_perfect_inverted_and_ties() -> None:
    lost = torch.tensor([True, True, False, False])
    assert confidence_roc(torch.tensor([0.1, 0.2, 0.8, 0.9]), lost).auc == pytest.approx(1.0)
    assert confidence_roc(torch.tensor([0.9, 0.8, 0.1, 0.2]), lost).auc == pytest.approx(0.0)
    tied = confidence_roc(torch.full((4,), 0.5), lost)
    assert tied.auc == pytest.approx(0.5) and tied.thresholds.numel() == 1
    roc = confidence_roc(torch.tensor([0.1, 0.2, 0.8, 0.9]), lost)
    # the curve ends by flagging every frame
    assert float(roc.detection_rate[-1]) == 1.0 and float(roc.false_alarm_rate[-1]) == 1.0
    assert bool((roc.detection_rate.diff() >= 0).all())


def test_roc_matches_detection_rates_at_each_threshold(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    conf = torch.rand(200, generator=g).round(decimals=1)  # many ties
    lost = torch.rand(200, generator=g) < 0.3
    roc = confidence_roc(conf, lost)
    for i in range(roc.thresholds.numel()):
        r = detection_rates(conf, lost, float(roc.thresholds[i]))
        assert r["detection_rate"] == pytest.approx(float(roc.detection_rate[i]))
        assert r["false_alarm_rate"] == pytest.approx(float(roc.false_alarm_rate[i]))


def test_roc_of_an_uninformative_confidence_is_near_chance(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    conf = torch.rand(4000, generator=g)
    lost = torch.rand(4000, generator=g) < 0.2
    assert abs(confidence_roc(conf, lost).auc - 0.5) < 0.05


def test_operating_point_respects_the_budget(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    lost = torch.rand(500, generator=g) < 0.2
    conf = torch.rand(500, generator=g) - 0.5 * lost.float()  # informative
    roc = confidence_roc(conf, lost)
    op = roc.at_false_alarm(0.1)
    assert op["false_alarm_rate"] <= 0.1
    r = detection_rates(conf, lost, op["threshold"])
    assert r["detection_rate"] == pytest.approx(op["detection_rate"])
    assert op["detection_rate"] > 0.3
