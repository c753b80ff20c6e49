"""Small models and motions for the evaluation tests (seconds, not minutes)."""

from __future__ import annotations

import pytest

from tests.toy_models import up_down_model
from torchballet.evaluate.tracking import Motion


@pytest.fixture(scope="session")
def toy_motion() -> Motion:
    """12 frames following the model's up primitive on both arms, with labels."""
    model = up_down_model()
    angles = model.primitives[0].mean[:12].unsqueeze(1).repeat(1, 2, 1).contiguous()
    labels = (["up"] * 12, ["up"] * 6 + ["down"] * 6)
    return Motion("toy", "synthetic", angles, model, ("up_down_model",), labels)
