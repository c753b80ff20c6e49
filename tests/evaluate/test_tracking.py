from __future__ import annotations

from pathlib import Path

import pytest

from torchballet.errors import ConfigError
from torchballet.evaluate.tables import markdown_table, world_study_markdown
from torchballet.evaluate.tracking import (
    CMU_05_TRIALS,
    Motion,
    cached_model,
    cmu_motions,
    particle_sweep,
    world_study,
)

from .conftest import up_down_model

H, W = 64, 80


@pytest.fixture(scope="module")
def study(toy_motion: Motion) -> dict:
    return world_study(
        [toy_motion], worlds=["studio", "sketch"], views=["frontal"],
        presets=["mixture", "constant_velocity"], seeds=[0, 1], n_particles=16,
        height=H, width=W,
    )


def test_runs_cover_worlds_presets_and_seeds(study: dict) -> None:
    keys = [(r["world"], r["preset"], r["seed"]) for r in study["runs"]]
    assert keys == [(w, p, s) for w in ("studio", "sketch")
                    for p in ("mixture", "constant_velocity") for s in (0, 1)]
    for r in study["runs"]:
        assert r["mean_error_pct_arm"] >= 0 and 0 <= r["lost_frames_pct"] <= 100


def test_tables_pool_the_runs(study: dict) -> None:
    s = study["settings"]
    assert s["tuning_world"] == "studio" and s["held_out_worlds"] == ["sketch"]
    roles = {(t["world"], t["role"]) for t in study["table"]}
    assert roles == {("studio", "tuning"), ("sketch", "held-out")}
    for t in study["table"]:
        runs = [r for r in study["runs"] if r["world"] == t["world"] and r["preset"] == t["preset"]]
        assert t["runs"] == len(runs) == 2
        lo, hi = t["error_range_pct_arm"]
        assert lo <= t["mean_error_pct_arm"] + 0.01 and t["mean_error_pct_arm"] <= hi + 0.01
        if t["preset"] == "constant_velocity":
            assert t["ratio_to_baseline"] == 1.0
    assert {(b["source"], b["role"]) for b in study["by_role"]} == {
        ("synthetic", "tuning"), ("synthetic", "held-out")}
    assert len(study["videos"]) == 4
    # labels given: the mixture's segmentation is scored, constant velocity has none
    assert set(study["segmentation_frame_accuracy"]) == {"mixture"}


def test_confidence_entries(study: dict) -> None:
    sigs = {(c["preset"], c["signal"]) for c in study["confidence"]}
    assert ("mixture", "ess") in sigs and ("constant_velocity", "ess") in sigs
    for c in study["confidence"]:
        assert c["threshold_from"] in ("tuning world", "default")
        assert c["held_out_lost_frames"] + c["held_out_kept_frames"] == 2 * 12


def test_markdown(study: dict) -> None:
    text = world_study_markdown(study)
    assert "Tuning world: `studio`" in text and "| sketch | held-out | mixture |" in text
    assert markdown_table([{"a": None}], [("a", "A")]).endswith("|  |")


def test_same_seed_same_figures(toy_motion: Motion, study: dict) -> None:
    again = world_study([toy_motion], worlds=["studio"], views=["frontal"],
                        presets=["mixture", "constant_velocity"], seeds=[0], n_particles=16,
                        height=H, width=W)
    first = [r for r in study["runs"] if r["world"] == "studio" and r["seed"] == 0]
    assert [r["mean_error_px"] for r in again["runs"]] == [r["mean_error_px"] for r in first]


def test_bad_arguments(toy_motion: Motion) -> None:
    kw = dict(n_particles=8, height=H, width=W, seeds=[0])
    with pytest.raises(ConfigError, match="valid worlds"):
        world_study([toy_motion], worlds=["mars"], **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="valid presets"):
        world_study([toy_motion], worlds=["studio"], presets=["nope"], **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="valid views"):
        world_study([toy_motion], worlds=["studio"], views=["top"], **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="baseline"):
        world_study([toy_motion], worlds=["studio"], presets=["mixture"], **kw)  # type: ignore[arg-type]


def test_particle_sweep(toy_motion: Motion) -> None:
    rows = particle_sweep([toy_motion], [8, 16], height=H, width=W)
    assert [(r["particles"], r["preset"]) for r in rows] == [
        (8, "constant_velocity"), (8, "mixture"), (16, "constant_velocity"), (16, "mixture")]
    assert rows[0]["first_primitive_end"] == [6]  # arm 1 changes label at frame 6


def test_cached_model_learns_once(tmp_path: Path) -> None:
    calls = []

    def make():  # type: ignore[no-untyped-def]
        calls.append(1)
        return up_down_model()

    a = cached_model("toy", make, tmp_path)
    b = cached_model("toy", make, tmp_path)
    assert len(calls) == 1 and a.n_primitives == b.n_primitives == 2
    assert len(list(tmp_path.glob("toy-*.pt"))) == 1
    cached_model("toy", make, None)
    assert len(calls) == 2


def test_cmu_leave_one_out_and_explicit_train(cmu_dir: Path, tmp_path: Path) -> None:
    (m,) = cmu_motions(cmu_dir, ["05_08"], 10, train=["05_03"], cache=tmp_path)
    assert m.name == "cmu_05_08" and m.source == "cmu" and m.train == ("05_03",)
    assert m.angles.shape == (10, 2, 4)
    with pytest.raises(ConfigError, match="also a training trial"):
        cmu_motions(cmu_dir, ["05_03"], 10, train=["05_03"], cache=tmp_path)
    with pytest.raises(ConfigError, match="not found"):
        cmu_motions(cmu_dir, ["05_99"], 10, train=["05_03"], cache=tmp_path)
    assert "05_08" in CMU_05_TRIALS and len(CMU_05_TRIALS) == 7


def test_leave_one_trial_out_uses_the_other_trials(cmu_dir: Path, tmp_path: Path) -> None:
    # seed the cache under the keys leave-one-out must ask for, so nothing is learned here
    others = [t for t in CMU_05_TRIALS if t != "05_07"]
    for ids in (others, list(CMU_05_TRIALS)):
        cached_model(f"cmu-{'+'.join(ids)}-fps25", up_down_model, tmp_path)
    m05, m86 = cmu_motions(cmu_dir, ["05_07", "86_01"], 5, cache=tmp_path)
    assert m05.train == tuple(others) and "05_07" not in m05.train
    assert m86.train == CMU_05_TRIALS
    assert m05.model.n_primitives == 2  # the cached one
