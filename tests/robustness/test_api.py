"""Bad arguments to the public API: a typed error (TorchballetError) or a correct result."""

from __future__ import annotations

import math
from typing import Any

import pytest
import torch

from tests.robustness.conftest import (
    OWNER_BODY,
    OWNER_CLIP,
    OWNER_LEARN,
    OWNER_TRACK,
    H,
    W,
    tiny_model,
)
from torchballet.errors import TorchballetError

xfail_track = pytest.mark.xfail(strict=True, reason=f"owner: {OWNER_TRACK}")
xfail_learn = pytest.mark.xfail(strict=True, reason=f"owner: {OWNER_LEARN}")
xfail_body = pytest.mark.xfail(strict=True, reason=f"owner: {OWNER_BODY}")
xfail_data = pytest.mark.xfail(strict=True, reason=f"owner: {OWNER_CLIP}")


def _angle_tracker(**kw: Any) -> Any:
    from torchballet.likelihood.angles import AngleLikelihood
    from torchballet.track import Tracker

    kw.setdefault("n_particles", 16)
    return Tracker(tiny_model(), AngleLikelihood(0.1), **kw)


def _image_tracker(**kw: Any) -> Any:
    from torchballet.body import ArmBody, Camera
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.track import Tracker

    body = ArmBody()
    kw.setdefault("n_particles", 8)
    return Tracker(tiny_model(), ImageLikelihood(body, Camera.fit_to_image(body, H, W)), **kw)


def _ids(cases: list[Any]) -> list[str]:
    """The first value of each case (plain tuple or ``pytest.param``) as its id."""
    return [str(c.values[0] if hasattr(c, "marks") else c[0]) for c in cases]


OBS = torch.zeros(4, 2, 4)
INIT = torch.zeros(2, 4)


def _frames(n: int = 4, seed: int = 0) -> torch.Tensor:
    return torch.rand(n, 3, H, W, generator=torch.Generator().manual_seed(seed))


# ------------------------------------------------------------------ Tracker options

BAD_TRACKER_OPTIONS: list[tuple[str, Any]] = [
    ("n_particles", 0),
    ("n_particles", -3),
    ("n_particles", 2.5),
    ("n_particles", "8"),
    ("n_particles", None),
    ("n_particles", True),
    ("dynamics", "bogus"),
    ("resampling", "bogus"),
    ("ess_threshold", float("nan")),
    ("ess_threshold", -0.1),
    ("ess_threshold", 1.5),
    ("seed", 2**70),
    ("seed", 1.5),
    ("seed", "0"),
]


@pytest.mark.parametrize(("name", "value"), BAD_TRACKER_OPTIONS)
def test_tracker_bad_option(name: str, value: Any) -> None:
    with pytest.raises(TorchballetError, match=name.split("_")[0]):
        _angle_tracker(**{name: value}).track(OBS, INIT)


# ------------------------------------------------------------------ Tracker inputs

BAD_OBSERVATIONS: list[tuple[str, Any]] = [
    ("dict", {"frames": OBS}),
    ("none", None),
    ("int", 5),
    ("empty", torch.zeros(0, 2, 4)),
    ("one_dim", torch.zeros(8)),
    ("wrong_arms", torch.zeros(4, 3, 4)),
    ("missing_path", "no-such-video.mp4"),
    ("string_list", ["a", "b"]),
]


@pytest.mark.parametrize(("name", "obs"), BAD_OBSERVATIONS, ids=_ids(BAD_OBSERVATIONS))
def test_tracker_bad_observations(name: str, obs: Any) -> None:
    with pytest.raises(TorchballetError):
        _angle_tracker().track(obs, INIT)


BAD_INITS: list[tuple[str, Any]] = [
    ("nan", torch.full((2, 4), float("nan"))),
    ("inf", torch.tensor([[math.inf, 0, 0, 0], [0, 0, 0, 0]])),
    ("huge", torch.full((2, 4), 1e19)),
    ("shape_3x4", torch.zeros(3, 4)),
    ("shape_2x5", torch.zeros(2, 5)),
    ("strings", [["a"] * 4] * 2),
    ("batch_mismatch", torch.zeros(3, 2, 4)),
    ("scalar", 0.0),
]


@pytest.mark.parametrize(("name", "init"), BAD_INITS, ids=_ids(BAD_INITS))
def test_tracker_bad_init(name: str, init: Any) -> None:
    with pytest.raises(TorchballetError):
        _angle_tracker().track(OBS, init)


def test_image_tracker_nan_frame_named() -> None:
    frames = _frames(5)
    frames[3, 1, 7, 9] = float("nan")
    with pytest.raises(TorchballetError, match="frame 3"):
        _image_tracker().track(frames, INIT)


@pytest.mark.parametrize(
    "frames",
    [
        pytest.param(lambda: _frames() * 255.0, id="float_0_255"),
        pytest.param(lambda: (_frames() * 255).to(torch.int32), id="int32"),
        pytest.param(lambda: (_frames() * 255).to(torch.int64), id="int64"),
        pytest.param(lambda: _frames() - 0.5, id="negative"),
    ],
)
def test_image_tracker_refuses_frames_outside_unit_range(frames: Any) -> None:
    with pytest.raises(TorchballetError):
        _image_tracker().track(frames(), INIT)


def test_image_tracker_uint8_same_as_float() -> None:
    u8 = (_frames() * 255).round().to(torch.uint8)
    a = _image_tracker(seed=3).track(u8, INIT).angles
    b = _image_tracker(seed=3).track(u8.float() / 255.0, INIT).angles
    torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_image_tracker_frame_size_change_midstream() -> None:
    frames = [*_frames(3), torch.rand(3, H + 2, W)]
    with pytest.raises(TorchballetError):
        _image_tracker().track(frames, INIT)


def test_image_tracker_camera_for_another_size() -> None:
    from torchballet.body import ArmBody, Camera
    from torchballet.likelihood.image import ImageLikelihood
    from torchballet.track import Tracker

    body = ArmBody()
    lik = ImageLikelihood(body, Camera.fit_to_image(body, 240, 320))
    with pytest.raises(TorchballetError):
        Tracker(tiny_model(), lik, n_particles=8).track(_frames(), INIT)


def test_video_result_independent_of_batch_mates() -> None:
    a, b = _frames(4, seed=1), _frames(4, seed=2)
    alone = _image_tracker(seed=0).track(a, INIT).angles[0]
    batch = _image_tracker(seed=0).track(torch.stack([a, b]), INIT).angles[0]
    torch.testing.assert_close(alone, batch, rtol=0, atol=0)


def test_likelihood_with_wrong_output_shape() -> None:
    from torchballet.track import MeasurementModel, Tracker

    class PerVideo(MeasurementModel):
        observation_ndim = 2

        def prepare(self, observations: Any) -> Any:
            return observations

        def log_likelihood_arms(self, angles: torch.Tensor, prepared: Any) -> torch.Tensor:
            return torch.zeros(angles.shape[0])  # (B,) instead of (B, P, A)

    with pytest.raises(TorchballetError, match="shape"):
        Tracker(tiny_model(), PerVideo(), n_particles=8).track(OBS, INIT)


def test_all_minus_inf_likelihood_never_nan() -> None:
    from torchballet.track import MeasurementModel, Tracker

    class Dead(MeasurementModel):
        observation_ndim = 2

        def prepare(self, observations: Any) -> Any:
            return observations

        def log_likelihood_arms(self, angles: torch.Tensor, prepared: Any) -> torch.Tensor:
            return torch.full(angles.shape[:3], -math.inf)

    res = Tracker(tiny_model(), Dead(), n_particles=8).track(OBS, INIT)
    assert torch.isfinite(res.angles).all() and bool(res.degenerate.all())


# ------------------------------------------------------------------ MotionModel.sample


@pytest.mark.parametrize(
    "n",
    [
        0,
        -1,
        2.5,
        True,
        "3",
        None,
    ],
)
def test_sample_bad_length(n: Any) -> None:
    with pytest.raises(TorchballetError):
        tiny_model().sample(n)


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_sample_lengths(n: int) -> None:
    x = tiny_model().sample(n, generator=torch.Generator().manual_seed(0))
    assert x.shape == (n, 4) and torch.isfinite(x).all()


# ------------------------------------------------------------------ MotionClip


@pytest.mark.parametrize(
    "fps",
    [
        0.0,
        -1.0,
        float("nan"),
        math.inf,
        "25",
        True,
    ],
)
def test_clip_bad_fps(fps: Any) -> None:
    from torchballet.data import MotionClip

    with pytest.raises(TorchballetError):
        MotionClip(torch.zeros(5, 2, 4), fps=fps)


@pytest.mark.parametrize("fps", [0.0, -5.0, float("nan"), math.inf])
def test_clip_bad_resample(fps: float) -> None:
    from torchballet.data import MotionClip

    with pytest.raises(TorchballetError):
        MotionClip(torch.zeros(5, 2, 4), fps=25.0).resample(fps)


def test_clip_infinite_fps_resample() -> None:
    from torchballet.data import MotionClip

    with pytest.raises(TorchballetError):
        MotionClip(torch.zeros(5, 2, 4), fps=math.inf).resample(25.0)


@pytest.mark.parametrize("shape", [(5, 2, 3), (5, 4), (2, 4), (5, 3, 4)])
def test_clip_bad_shape(shape: tuple[int, ...]) -> None:
    from torchballet.data import MotionClip

    with pytest.raises(TorchballetError):
        MotionClip(torch.zeros(shape), fps=25.0)


def test_clip_nan_resample_names_frame() -> None:
    from torchballet.data import MotionClip

    a = torch.zeros(6, 2, 4)
    a[4, 1, 2] = float("nan")
    with pytest.raises(TorchballetError, match="frame 4"):
        MotionClip(a, fps=25.0).resample(10.0)


@pytest.mark.parametrize(
    ("src", "dst", "frames"), [(100.0, 25.0, 25), (25.0, 50.0, 197), (30.0, 30.0, 99)]
)
def test_clip_resample_length(src: float, dst: float, frames: int) -> None:
    from torchballet.data import MotionClip

    n = int(99 * src / 30.0) if src != 25.0 else 99
    clip = MotionClip(torch.linspace(0, 1, n).view(n, 1, 1).expand(n, 2, 4).contiguous(), fps=src)
    out = clip.resample(dst)
    assert out.fps == dst and torch.isfinite(out.angles).all()
    assert abs(out.n_frames - (n - 1) / src * dst - 1) <= 1


# ------------------------------------------------------------------ fit


def _walk(n: int = 80, scale: float = 1.0) -> torch.Tensor:
    t = torch.linspace(0, 6 * math.pi, n).unsqueeze(1)
    return scale * torch.cat([torch.sin(t), torch.cos(t), torch.sin(2 * t), torch.cos(3 * t)], 1)


BAD_FIT: list[tuple[str, Any, dict[str, Any]]] = [
    ("empty", [], {}),
    ("nan", [torch.full((40, 4), float("nan"))], {}),
    ("too_short", [torch.zeros(2, 4)], {}),
    ("one_dim", [torch.zeros(40)], {}),
    ("strings", ["abc"], {}),
    ("fps_zero", [_walk()], {"fps": 0.0}),
    ("fps_nan", [_walk()], {"fps": float("nan")}),
    ("unknown_option", [_walk()], {"n_clustres": 4}),
    ("bad_clusters", [_walk()], {"n_clusters": 0}),
    ("huge_values", [_walk(scale=1e30)], {}),
    ("fps_inf", [_walk()], {"fps": math.inf}),
]


@pytest.mark.parametrize(("name", "data", "options"), BAD_FIT, ids=_ids(BAD_FIT))
def test_fit_bad_input(name: str, data: Any, options: dict[str, Any]) -> None:
    from torchballet.learn import fit

    options.setdefault("fps", 25.0)
    with pytest.raises(TorchballetError):
        fit(data, n_clusters=options.pop("n_clusters", 8), n_symbols=4, **options)


# ------------------------------------------------------------------ synthetic data, camera

BAD_SYNTH: list[tuple[str, dict[str, Any]]] = [
    ("n_zero", {"n_sequences": 0}),
    ("n_negative", {"n_sequences": -1}),
    ("n_float", {"n_sequences": 1.5}),
    ("n_bool", {"n_sequences": True}),
    ("fps_zero", {"fps": 0.0}),
    ("fps_inf", {"fps": math.inf}),
    ("seed_str", {"seed": "x"}),
    ("seed_float", {"seed": 1.5}),
    ("noise_negative", {"noise_std": -0.1}),
    ("noise_nan", {"noise_std": float("nan")}),
    ("moves_zero", {"n_moves": 0}),
]


@pytest.mark.parametrize(("name", "kw"), BAD_SYNTH, ids=[n for n, _ in BAD_SYNTH])
def test_synthetic_ballet_bad_args(name: str, kw: dict[str, Any]) -> None:
    from torchballet.data.synthetic import synthetic_ballet

    kw = {"n_sequences": 1, **kw}
    with pytest.raises(TorchballetError):
        synthetic_ballet(**kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"height": 0, "width": 64},
        {"height": -5, "width": 64},
        {"height": 48, "width": 0},
        {"height": 48, "width": 64, "yaw": math.inf},
        {"height": 48, "width": 64, "yaw": float("nan")},
    ],
    ids=["height_0", "height_negative", "width_0", "yaw_inf", "yaw_nan"],
)
def test_camera_bad_args(kw: dict[str, Any]) -> None:
    from torchballet.body import ArmBody, Camera

    with pytest.raises(TorchballetError):
        Camera.fit_to_image(ArmBody(), **kw)


@pytest.mark.parametrize("shape", [(2, 3), (4,), (5, 2, 5)])
def test_keypoints_bad_shape(shape: tuple[int, ...]) -> None:
    from torchballet.body import ArmBody, Camera, keypoints_2d

    body = ArmBody()
    with pytest.raises(TorchballetError):
        keypoints_2d(torch.zeros(shape), body, Camera.fit_to_image(body, H, W))
