import numpy as np
import pytest

from core.presets import load_preset
from core.textile.curves import load_centre_curves

DATA = __import__("pathlib").Path(__file__).parents[1] / "data"


@pytest.fixture(scope="session")
def cotton1():
    return load_preset("cotton1")


@pytest.fixture(scope="session")
def glove_few():
    """Three loops of glove.bcc evaluated for a 0.2 cm spacing (short ones, to keep tests quick)."""
    curves = load_centre_curves(DATA / "glove.bcc", 0.2)
    return curves.select(np.argsort(curves.counts)[:3])
