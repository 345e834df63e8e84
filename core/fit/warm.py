"""Compile the fit's kernels into numba's cache (:mod:`core.fit.kernels`): ``run.sh setup`` imports it.

Importing this module fits a short generated and damaged sample, with and
without tracked ply centres and with intervals, so that every kernel the
stages launch is compiled once at install and every later fit, the first
included, loads them from the cache instead of compiling them (about a
minute of CPU).
"""

from __future__ import annotations

from core.fit.degrade import Damage
from core.fit.options import FitOptions, MeasuredSample
from core.fit.pipeline import fit_yarn
from core.generate import generate
from core.model import Sample
from core.presets import load_preset

__all__ = ["warm"]


def warm() -> None:
    """Fit half a centimetre of cotton1, damaged, from fibers alone and with its ply centres."""
    truth = load_preset("cotton1")
    sample = Sample(length=0.5)
    damage = Damage()
    fibers = damage.fibers(generate(truth, sample, seed=1), 1)
    fit_yarn(MeasuredSample(fibers), FitOptions(intervals=True, interval_replicates=2))
    fit_yarn(MeasuredSample(fibers, damage.centres(truth, sample.z_range, 1)), FitOptions(validate_fit=False))


warm()
