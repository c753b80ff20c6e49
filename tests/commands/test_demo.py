"""End-to-end: the demo pipeline on a tiny configuration (learn, render, track, reports)."""

import json

from tests.report.page_check import check_page
from torchballet.report.demo import DemoConfig, run_demo


def test_demo_end_to_end_tiny(tmp_path):
    out = tmp_path / "demo"
    cfg = DemoConfig(n_train=3, n_frames=12, n_particles=32, height=96, width=128)
    assert run_demo(out=out, seed=0, config=cfg) == 0
    rows = json.loads((out / "metrics.json").read_text())
    assert {(r["view"], r["dynamics"]) for r in rows} == {
        (v, d)
        for v in ("frontal", "45deg")
        for d in ("mixture", "constant_velocity", "mixture_no_distortion")
    }
    for r in rows:
        assert r["mean_error_px"] >= 0.0
    report = (out / "report.md").read_text()
    for name in ("poses.png", "vocabulary.png", "overlay_frontal.png", "errors.png"):
        assert (out / name).stat().st_size > 0
        assert name in report
    assert "report.html" in report
    # The HTML report: the frontal mixture run with its video, every file opens.
    page = check_page(out / "report.html", cfg.n_frames)
    assert len(page.videos) == 1 and "video" in page.tags
    for name in ("primitive_probs.png", "confidence.png", "segments.png", "primitives.png",
                 "errors.png"):
        assert name in page.files
    assert "true" in page.text  # the true segments are known and shown
    # A second run into the same (demo-made) folder is allowed.
    assert run_demo(out=out, seed=0, config=cfg) == 0
