from __future__ import annotations

import doctest
from dataclasses import replace

import pytest
import torch

import torchballet.evaluate.presets as presets_module
from torchballet.body import ArmBody, Camera
from torchballet.errors import ConfigError
from torchballet.evaluate.presets import (
    PRESETS,
    TrackerPreset,
    build_tracker,
    get_preset,
    register,
)
from torchballet.likelihood import AngleLikelihood, ImageLikelihood
from torchballet.track import ConstantVelocityDynamics, MixtureConfig

from .conftest import up_down_model


def test_doctests() -> None:
    res = doctest.testmod(presets_module, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted > 0


def test_registry_holds_the_named_variants() -> None:
    for name in ("mixture", "mixture_paper", "mixture_no_distortion", "constant_velocity",
                 "mocap", "random_walk"):
        p = get_preset(name)
        assert p.name == name and p.description
    assert get_preset(PRESETS["mixture"]) is PRESETS["mixture"]


def test_unknown_preset_lists_the_valid_names() -> None:
    with pytest.raises(ConfigError, match="valid presets: .*constant_velocity.*mixture"):
        get_preset("mixtur")


def test_register_refuses_a_taken_name() -> None:
    with pytest.raises(ConfigError, match="exists"):
        register(TrackerPreset("mixture", "mixture"))


def test_paper_preset_has_no_jumps_and_mocap_is_for_mocap() -> None:
    paper = get_preset("mixture_paper").mixture
    assert paper is not None and paper.jump_fraction == 0 and paper.relocate_fraction == 0
    assert get_preset("mocap").mixture == MixtureConfig.for_mocap()


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_builds_and_tracks_mocap_or_refuses_clearly(name: str) -> None:
    model = up_down_model()
    preset = get_preset(name)
    if preset.likelihood:
        with pytest.raises(ConfigError, match="configures the image likelihood"):
            build_tracker(name, model, AngleLikelihood(0.1), 8)
        return
    tr = build_tracker(name, model, AngleLikelihood(0.1), 8, seed=3)
    assert tr.n_particles == 8 and tr.seed == 3
    res = tr.track(model.primitives[0].mean[:5].unsqueeze(1).repeat(1, 2, 1),
                   model.primitives[0].mean[0].repeat(2, 1))
    assert res.angles.shape == (1, 5, 2, 4)


def test_image_overrides_reach_the_likelihood() -> None:
    body = ArmBody()
    cam = Camera.fit_to_image(body, 48, 64)
    tr = build_tracker("mixture_no_distortion", up_down_model(), (body, cam), 8)
    assert isinstance(tr.likelihood, ImageLikelihood)
    assert tr.likelihood.config.distortion is False
    assert build_tracker("mixture", up_down_model(), (body, cam), 8).likelihood.config.distortion


def test_bad_override_and_bad_argument() -> None:
    bad = TrackerPreset("tmp_bad", "mixture", likelihood={"no_such_field": 1})
    body = ArmBody()
    cam = Camera.fit_to_image(body, 48, 64)
    with pytest.raises(ConfigError, match="tmp_bad"):
        build_tracker(bad, up_down_model(), (body, cam), 8)
    with pytest.raises(ConfigError, match="MeasurementModel or a \\(body, camera\\)"):
        build_tracker("mixture", up_down_model(), "not a likelihood", 8)  # type: ignore[arg-type]


def test_a_user_preset_with_a_dynamics_factory_and_tracker_options() -> None:
    calls = []

    def make(model):  # type: ignore[no-untyped-def]
        calls.append(model)
        return ConstantVelocityDynamics(n_joints=model.n_joints)

    preset = TrackerPreset("tmp_user", make, tracker_options={"resampling": "stratified"})
    model = up_down_model()
    tr = build_tracker(preset, model, AngleLikelihood(0.1), 8)
    assert calls == [model] and tr.resampling == "stratified"
    assert isinstance(tr.dynamics, ConstantVelocityDynamics)
    assert replace(preset, name="x").dynamics is make


def test_same_preset_same_seed_same_result() -> None:
    model = up_down_model()
    obs = model.primitives[0].mean[:6].unsqueeze(1).repeat(1, 2, 1)
    init = obs[0]
    a = build_tracker("mixture", model, AngleLikelihood(0.1), 16, seed=5).track(obs, init)
    b = build_tracker("mixture", model, AngleLikelihood(0.1), 16, seed=5).track(obs, init)
    assert torch.equal(a.angles, b.angles)
