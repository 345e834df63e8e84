"""Choice of the Mitsuba 3 variant to render with, probed safely in a child process.

The LLVM variants (``llvm_ad_rgb``) JIT-compile their kernels with the
machine's libLLVM. Dr.Jit loads an old libLLVM (14-16) without complaint and
then aborts the whole process on the first render, so a variant is only
trusted after a tiny render of it has succeeded in a subprocess. The result
is cached for the life of the process.
"""

from __future__ import annotations

import os
import subprocess
import sys

from core.errors import ParameterError

__all__ = ["choose_variant", "probe_variant", "available_variants", "ENV_VARIANT", "DEFAULT_VARIANTS",
           "RGB_VARIANTS"]

ENV_VARIANT = "YARNFIT_MITSUBA_VARIANT"
DEFAULT_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")
RGB_VARIANTS = ("scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb")  # the previews are RGB renders
PROBE_TIMEOUT = 120.0  # seconds; a first LLVM compile on a busy machine takes a few

# A 4x4 render of a constant environment of radiance 1: every pixel must come out 1.
_PROBE = """
import sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
scene = mi.load_dict({"type": "scene", "integrator": {"type": "path"},
    "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4},
               "sampler": {"type": "independent", "sample_count": 2}},
    "env": {"type": "constant"}})
img = mi.TensorXf(mi.render(scene))
values = [float(v) for v in img.array]
print("ok" if values and all(abs(v - 1.0) < 1e-3 for v in values) else "wrong image")
"""

_probed: dict[str, bool] = {}


def available_variants() -> list[str]:
    """The RGB variants the installed Mitsuba was compiled with (whether or not they run here).

    Returns
    -------
    list of str
        The variants' names.
    """
    import mitsuba as mi

    return [v for v in RGB_VARIANTS if v in mi.variants()]


def probe_variant(variant: str) -> bool:
    """Whether ``variant`` renders a correct tiny image in a child process (cached per process).

    Parameters
    ----------
    variant : str
        A Mitsuba variant.

    Returns
    -------
    bool
        True when it works here.
    """
    if variant not in _probed:
        try:
            done = subprocess.run([sys.executable, "-c", _PROBE, variant], capture_output=True, text=True,
                                  timeout=PROBE_TIMEOUT, env={**os.environ, "PYTHONWARNINGS": "ignore"})
            _probed[variant] = done.returncode == 0 and done.stdout.strip().endswith("ok")
        except (subprocess.TimeoutExpired, OSError):
            _probed[variant] = False
    return _probed[variant]


def choose_variant(preferred: tuple[str, ...] = DEFAULT_VARIANTS) -> str:
    """The first variant of ``preferred`` that is compiled in and renders correctly here.

    The environment variable ``YARNFIT_MITSUBA_VARIANT`` overrides ``preferred``
    with one variant; it is probed like the others, so a variant that would
    crash is refused with a message instead.

    Parameters
    ----------
    preferred : tuple of str
        The candidates, in order.

    Returns
    -------
    str
        The variant.

    Raises
    ------
    ParameterError
        When no candidate is a compiled RGB variant that renders here.
    """
    override = os.environ.get(ENV_VARIANT, "").strip()
    candidates = (override,) if override else tuple(preferred)
    origin = f" (from {ENV_VARIANT})" if override else ""
    built = available_variants()
    compiled = [v for v in candidates if v in built]
    for variant in compiled:
        if probe_variant(variant):
            return variant
    names = ", ".join(repr(v) for v in candidates) or "(none)"
    if not compiled:
        raise ParameterError(f"Mitsuba variant {names}{origin} is not one of the RGB variants compiled "
                             f"here ({', '.join(built)})")
    raise ParameterError(f"Mitsuba variant {', '.join(repr(v) for v in compiled)}{origin} failed a test "
                         "render on this machine")
