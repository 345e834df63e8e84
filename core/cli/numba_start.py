"""Starting numpy and numba quickly for a command that runs cached kernels only.

``yarnfit generate`` runs the generator's numba kernels, which are compiled
once and cached (``cache=True``); most of a short run is starting the
libraries, not the work. :func:`cached_kernels` removes four costs of that
start, none of which changes a number the kernels compute:

* **OpenBLAS threads.** numpy and scipy each load an OpenBLAS, and each
  starts one thread per core, whose start and spin-waiting cost a tenth of a
  second of CPU time; the generator calls no BLAS routine. The two libraries
  are loaded with ``OPENBLAS_NUM_THREADS=1`` (unless it is set already), and
  the variable is put back as it was once they are loaded.
* **scipy.linalg.** Numba's CPU target, when it first compiles or loads a
  kernel, imports ``scipy.linalg.cython_blas`` only to learn whether a BLAS is
  there for ``np.dot``. That import runs ``scipy/linalg/__init__.py``, which
  loads the whole of scipy.linalg. :func:`preload_cython_blas` loads that one
  extension module by itself, so that numba finds it in ``sys.modules``.
  The package ``scipy.linalg`` is then not loaded: a later ``import
  scipy.linalg`` still works, but the package would lack its ``cython_blas``
  attribute, so only commands whose code never uses scipy.linalg use this.
* **yaml.** Numba's configuration imports yaml (its regular expressions take a
  twentieth of numba's import) only to read a ``.numba_config.yaml`` in the
  current directory; where there is none, numba is imported with yaml hidden.
* **Numba's compiler registries.** Before it loads a kernel from its cache,
  numba refreshes its CPU target: it imports and registers the typing and
  lowering of everything numba can compile (73 modules), which a kernel
  loaded as machine code never uses. Inside :func:`cached_kernels` a cached
  kernel is loaded after only what its machine code links against: numba's
  runtime (``rtsys``) and the hash secret (:mod:`numba.cpython.hashing`).
  A kernel that is not in the cache (a cold cache, an edited source) is
  compiled as always: numba's compiler refreshes the target itself.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["cached_kernels", "preload_cython_blas"]

_NAME = "scipy.linalg.cython_blas"
_BLAS_THREADS = "OPENBLAS_NUM_THREADS"
_NUMBA_CONFIG_FILE = ".numba_config.yaml"  # numba.core.config._config_fname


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


def _load_blas_single_threaded() -> None:
    """Import numpy and preload cython_blas with one OpenBLAS thread each, unless numpy is loaded."""
    if "numpy" in sys.modules or _BLAS_THREADS in os.environ:
        preload_cython_blas()
        return
    os.environ[_BLAS_THREADS] = "1"
    try:
        import numpy  # noqa: F401

        preload_cython_blas()
    finally:
        del os.environ[_BLAS_THREADS]


def _import_numba() -> None:
    """Import numba, with yaml hidden from it unless a numba config file here needs it."""
    if "numba" in sys.modules or "yaml" in sys.modules or os.path.exists(_NUMBA_CONFIG_FILE):
        import numba  # noqa: F401

        return
    sys.modules["yaml"] = None  # makes "import yaml" raise ImportError
    try:
        import numba  # noqa: F401
    finally:
        del sys.modules["yaml"]


def _load_without_refresh(original):
    """A ``Cache.load_overload`` that readies numba's runtime instead of refreshing the target;
    ``original`` (numba's own) loads the kernel where that fails (a kernel that needs more)."""
    import numba.cpython.hashing  # noqa: F401  (adds the hash secret's symbols)
    from numba.core.runtime import rtsys

    def load_overload(cache, sig, target_context):
        rtsys.initialize(target_context)
        try:
            return cache._load_overload(sig, target_context)
        except Exception:
            return original(cache, sig, target_context)

    return load_overload


@contextmanager
def cached_kernels() -> Iterator[None]:
    """Start numpy and numba for running cached kernels; inside, cached kernels load without numba's
    compiler registries (see the module docstring).

    Yields
    ------
    None
        Run the command's work inside.
    """
    _load_blas_single_threaded()
    _import_numba()
    from numba.core import caching

    if not hasattr(caching.Cache, "_load_overload"):  # another numba: load as it does
        yield
        return
    original = caching.Cache.load_overload
    caching.Cache.load_overload = _load_without_refresh(original)
    try:
        yield
    finally:
        caching.Cache.load_overload = original
