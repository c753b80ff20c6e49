import pytest

from torchballet.errors import ConfigError
from torchballet.likelihood.config import TEXTURE_MODELS, ImageLikelihoodConfig


def test_defaults_and_switches():
    c = ImageLikelihoodConfig()
    assert c.texture_model in TEXTURE_MODELS and c.uses_ratio and c.uses_kl
    assert c.needs_background
    assert c.uses_hands  # the hands' term is on by default (session 6)
    paper = ImageLikelihoodConfig(texture_model="kl", edge_contrast=False, hand_weight=0.0)
    assert not paper.needs_background and not paper.uses_ratio and not paper.uses_hands
    assert ImageLikelihoodConfig(texture_model="kl", edge_contrast=True,
                                 hand_weight=0.0).needs_background
    assert ImageLikelihoodConfig(texture_model="kl", edge_contrast=False).needs_background


def test_exception():
    with pytest.raises(ConfigError, match="texture_model"):
        ImageLikelihoodConfig(texture_model="nope")
    with pytest.raises(ConfigError, match="update_every"):
        ImageLikelihoodConfig(update_every=0)
    with pytest.raises(ConfigError, match="bg_rate"):
        ImageLikelihoodConfig(bg_rate=-0.1)
