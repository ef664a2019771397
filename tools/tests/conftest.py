"""Fixtures shared by the Python tests."""

import pytest

from partdex_ref.config import get_config
from partdex_ref.model import PartDexTOG, load_weights
from partdex_ref.synth import synthesize


@pytest.fixture(scope="module")
def tiny():
    """The reference model at the `tiny` configuration, synthesised weights (seed 1), eval mode."""
    cfg = get_config("tiny")
    m = PartDexTOG(cfg)
    load_weights(m, synthesize(cfg, 1))
    return m.eval()
