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


@pytest.fixture(autouse=True)
def _no_broker_cleanup_in_forked_workers():
    """Forked unit workers run none of the broker clients' after-fork handlers.

    Under ``pytest -n``, a test worker process may already have run in-process service
    tests whose Celery app and kombu pools registered after-fork handlers; in a child
    forked by :mod:`core.textile.parallel` those close the parent's broker channels and
    can block on a socket the parent was polling. A ``yarnfit textile`` process has no
    such handlers; this gives the tests its conditions.
    """
    import multiprocessing.util as mpu

    for key in list(mpu._afterfork_registry):
        if getattr(key[2], "__module__", "").startswith(("kombu", "celery")):
            mpu._afterfork_registry.pop(key, None)
    yield
