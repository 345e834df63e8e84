"""Starting numba without importing all of scipy.linalg.

Numba's CPU target, when it first compiles or loads a cached kernel, imports
``scipy.linalg.cython_blas`` only to learn whether a BLAS is there for
``np.dot``. That import runs ``scipy/linalg/__init__.py``, which loads the
whole of scipy.linalg: a fifth of the start-up of ``yarnfit generate``.
:func:`preload_cython_blas` loads that one extension module by itself, so
that numba finds it in ``sys.modules``.

The package ``scipy.linalg`` is then not loaded. A later ``import
scipy.linalg`` still works, but the package would lack its ``cython_blas``
attribute; so only commands whose code never uses scipy.linalg (the
generator's kernels) call this.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path

__all__ = ["preload_cython_blas"]

_NAME = "scipy.linalg.cython_blas"


def preload_cython_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` without its package, unless scipy.linalg is loaded already.

    Returns
    -------
    bool
        Whether the module is in ``sys.modules`` afterwards (False when scipy
        is not installed or its layout differs: numba then imports it itself).
    """
    if _NAME in sys.modules or "scipy.linalg" in sys.modules:
        return _NAME in sys.modules
    scipy_spec = importlib.util.find_spec("scipy")
    if scipy_spec is None or not scipy_spec.submodule_search_locations:
        return False
    linalg = Path(next(iter(scipy_spec.submodule_search_locations))) / "linalg"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = linalg / f"cython_blas{suffix}"
        if path.is_file():
            spec = importlib.util.spec_from_file_location(_NAME, path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[_NAME] = module
            return True
    return False
