"""yarnfit core: the procedural yarn model of Zhao, Luan and Bala (SIGGRAPH 2016).

A pure library (numpy, scipy, numba; no web or database code):

* :mod:`core.model` the parameter set (Table 1) and the sample to generate;
* :mod:`core.presets` the paper's nine fitted yarns;
* :mod:`core.curves` the container for fiber and yarn curves;
* :mod:`core.generate` fibers from parameters (Algorithms 1-2);
* :mod:`core.fit` parameters from measured fibers (Sections 4-5);
* :mod:`core.formats` file formats for parameters and curves.
"""

from core.errors import FitError, FormatError, ParameterError, YarnfitError

__all__ = ["YarnParams", "Normal", "Sample", "YarnfitError", "FormatError", "ParameterError",
           "FitError"]
__version__ = "0.1.0"

_MODEL_NAMES = ("YarnParams", "Normal", "Sample")


def __getattr__(name: str):
    """``core.YarnParams`` and friends, imported on first use (pydantic is slow to load)."""
    if name in _MODEL_NAMES:
        from core import model

        return getattr(model, name)
    raise AttributeError(f"module 'core' has no attribute {name!r}")
