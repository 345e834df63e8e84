"""90 % intervals of every fitted parameter: a bootstrap of the cheap stages, widened by the fit's bias.

A fit's error has two parts. The **sampling** part, which fibers the scan
happens to hold, a bootstrap sees. Each replicate reuses the fit's own
:class:`~core.fit.state.FitState` (axis, ply helix, untying, classification
and the migration grid are not redone) and resamples with replacement:

* the regular curves that entered Eqs. 7-10, each with its fitted R_i, its
  share of the sample and its bound flag: the fiber twist (Eq. 2) and the
  radial density with its scale (Eqs. 9-10, at the fit's most probable
  radius error) are refitted, so alpha, epsilon, beta, e_X and e_Y vary;
* every sample's curves (as the ``plies`` stage joined them, with their
  class): the ``flyaways`` stage is rerun, so m, rho_hair, rho_loop and the
  flyaway shapes vary;
* the loops lifted on regular fibers, a count: Poisson about the fit's.

R_ply, alpha_ply (the orbit fit of Eq. 5, the fit's most expensive stage),
R_min and s (Eqs. 7-8 on a grid, which a resampled set of fibers does not
move off its point) get no bootstrap spread.

The **systematic** part, what the damage a scan does (breaks, jitter, lost
tips, loops on most fibers) moves an estimator by, no resampling of the same
scan can see, and on the damage family (``tests/fit/random_yarns.py``) it
dominates (docs/fitting-results.md). So each interval also carries a
per-parameter systematic error ``SYSTEMATIC``, measured on family yarns
(``bench/fit_intervals.py --calibrate``) and checked on other seeds. The half
width is

    h = sqrt((t_{B-1} sd)^2 + (z sigma_sys)^2)

with sd the B replicates' standard deviation, t_{B-1} the Student quantile
of the level, z the normal one; on a log scale for the quantities of one
sign (the interval is estimate x exp(+-h); a negative pitch, a left-handed
twist, keeps its sign), on the parameter's own scale for R_min, epsilon,
beta, the mean z span of a hair and any estimate at zero or whose
replicates change sign (a relative sigma_sys then times the estimate).
K and R_max (fixed at 1, docs/model.md) carry no interval.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import numpy as np
from scipy import stats

from core.curves import Curves
from core.errors import FitError
from core.fit.classify import Classes
from core.fit.density import fit_density
from core.fit.migration import fit_twist
from core.fit.untie import UntiedPlies
from core.model import YarnParams

__all__ = ["PARAMETERS", "SYSTEMATIC", "parameter_values", "bootstrap", "interval", "fit_intervals",
           "plot_intervals"]

#: Every interval's parameter, its scale ("log": positive, the interval is multiplicative;
#: "linear": additive), and for the fields of a normal, ``field.mean`` / ``field.std``.
#: ``hair_tip`` is R_hair_min + R_hair_span (means), the one radius a straight hair shows.
PARAMETERS: dict[str, str] = {
    "fibers_per_ply": "log", "ply_radius": "log", "ply_pitch": "log", "ellipse_x": "log",
    "ellipse_y": "log", "density_epsilon": "linear", "density_beta": "linear", "fiber_pitch": "log",
    "migration_min": "linear", "migration_frequency": "log", "loop_density": "log",
    "hair_density": "log", "loop_max_radius.mean": "log", "loop_max_radius.std": "log",
    "hair_min_radius.mean": "linear", "hair_min_radius.std": "log", "hair_span_radius.mean": "log",
    "hair_span_radius.std": "log", "hair_tip": "log", "hair_span_z.mean": "linear",
    "hair_span_z.std": "log", "hair_span_theta.mean": "log", "hair_span_theta.std": "log",
}

#: The systematic error sigma_sys per parameter (log scale: relative; linear: the parameter's
#: units), measured by ``bench/fit_intervals.py --calibrate 0-129`` on the damage family's yarns
#: of at most 1 cm among seeds 0-129 (76 fits from fibers alone): each case's need beyond its
#: bootstrap spread, the 70th smallest of the 76 (split conformal, docs/fitting.md "intervals").
#: 0 for the quantities a straight hair does not show (R_hair_min, R_hair_span one by one).
SYSTEMATIC: dict[str, float] = {
    "fibers_per_ply": 0.03222, "ply_radius": 0.004952, "ply_pitch": 0.002733, "ellipse_x": 0.02171,
    "ellipse_y": 0.02758, "density_epsilon": 0.1191, "density_beta": 0.2206, "fiber_pitch": 0.003288,
    "migration_min": 0.009925, "migration_frequency": 0.05621, "loop_density": 0.1729,
    "hair_density": 0.2179, "loop_max_radius.mean": 0.0284, "loop_max_radius.std": 0.2892,
    "hair_min_radius.mean": 0.0, "hair_min_radius.std": 0.0, "hair_span_radius.mean": 0.0,
    "hair_span_radius.std": 0.0, "hair_tip": 0.08357, "hair_span_z.mean": 0.006798,
    "hair_span_z.std": 0.8754, "hair_span_theta.mean": 0.6155, "hair_span_theta.std": 1.516,
}

_BOUNDS = {"density_epsilon": (0.0, 0.5), "density_beta": (0.0, 100.0), "migration_min": (0.0, 1.0)}
#: The parameters on the log scale whose sign means something (a pitch's handedness, the side a hair
#: winds to); every other one is a magnitude, whose interval, on the linear scale, stops at 0.
_SIGNED = {"fiber_pitch", "ply_pitch", "hair_span_theta.mean"}


def _bounds(name: str) -> tuple[float, float]:
    """The range a parameter's interval is clipped to."""
    if name in _BOUNDS:
        return _BOUNDS[name]
    return (0.0, np.inf) if PARAMETERS.get(name) == "log" and name not in _SIGNED else (-np.inf, np.inf)


def _r(v: float) -> float:
    return float(round(float(v), 8))


def parameter_values(params: YarnParams) -> dict[str, float]:
    """The values of :data:`PARAMETERS` in a parameter set.

    Parameters
    ----------
    params : YarnParams
        Fitted or true parameters (Table 1).

    Returns
    -------
    dict of str to float
        One value per name of :data:`PARAMETERS`; the fields of a normal as ``field.mean``
        and ``field.std``, and ``hair_tip`` = R_hair_min + R_hair_span (means).
    """
    out = {}
    for name in PARAMETERS:
        if name == "hair_tip":
            out[name] = params.hair_min_radius.mean + params.hair_span_radius.mean
        elif "." in name:
            field, part = name.split(".")
            out[name] = float(getattr(getattr(params, field), part))
        else:
            out[name] = float(getattr(params, name))
    return out


def _take(curves: Curves, pick: np.ndarray) -> np.ndarray:
    """The vertex indices of the curves ``pick``, in that order (as :meth:`Curves.select`)."""
    counts = curves.counts[pick]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    return np.repeat(curves.offsets[pick] - offsets[:-1], counts) + np.arange(offsets[-1])


def _resampled_sample(p, pick: np.ndarray):
    """Sample ``p`` (a SampleFit through ``migration``) holding only its curves ``pick``."""
    q = copy.copy(p)
    curves = p.untied.curves
    q.ply = np.asarray(p.ply)[pick]
    q.untied = UntiedPlies(curves.select(pick), q.ply, p.untied.length)
    q.radius = p.radius[_take(curves, pick)]
    c = p.classes
    q.classes = Classes(c.label[pick], c.d_min[pick], c.d_max[pick], c.alien_threshold, c.flyaway_threshold)
    q.whole_hairs = p.whole_hairs[pick]
    return q


def _replicate(state, flyaway_stage: Callable, rng: np.random.Generator) -> dict[str, float]:
    """One bootstrap replicate's parameter values (module notes)."""
    rep = copy.copy(state)
    rep.report = {}
    # the regular fibers of Eqs. 7-10: the twist, the radial density and its scale
    reg = state.regular
    pick = rng.integers(0, len(reg), len(reg))
    take = _take(reg, pick)
    k_fib, _, _ = fit_twist(reg.select(pick), state.regular_xy[0][take], state.regular_xy[1][take])
    rep.fiber_wavenumber = k_fib
    rep.density = fit_density(state.migration.radius[pick], weights=state.coverage[pick],
                              bounds=state.humps.hidden[pick], noises=(state.density.noise,))
    ex0, ey0 = state.ellipse0
    rep.ellipse = (ex0 * rep.density.scale, ey0 * rep.density.scale)
    rep.balanced = float(np.sqrt(rep.ellipse[0] * rep.ellipse[1]))
    # every sample's curves: the flyaways and m
    picks = [rng.integers(0, len(p.untied.curves), len(p.untied.curves)) for p in state.samples]
    rep.samples = [_resampled_sample(p, i) for p, i in zip(state.samples, picks)]
    flyaway_stage(rep, lambda fraction: None)
    values = parameter_values(rep.params)
    # the loops lifted on regular fibers, a count: Poisson about the fit's
    lifted = state.regular_loop_count
    if lifted > 0:
        seen = max(rep.loop_share, 0.5) * state.migrated_share
        values["loop_density"] += (rng.poisson(lifted) - lifted) / (seen * state.total_length * state.plies)
    return values


def bootstrap(state, flyaway_stage: Callable, replicates: int,
              seed: int) -> tuple[list[dict[str, float]], int]:
    """Bootstrap replicates of the cheap stages on a fitted state (module notes).

    Parameters
    ----------
    state : FitState
        A state through the ``flyaways`` stage (:mod:`core.fit.state`); it is not changed.
    flyaway_stage : callable
        The ``flyaways`` stage function of :mod:`core.fit.pipeline`.
    replicates : int
        How many replicates.
    seed : int
        The seed of the resampling: the same seed gives the same replicates.

    Returns
    -------
    values : list of dict
        Each replicate's :func:`parameter_values`.
    failed : int
        Replicates on which a stage refused its resampled curves.
    """
    values, failed = [], 0
    for b in range(replicates):
        try:
            values.append(_replicate(state, flyaway_stage, np.random.default_rng([seed, b])))
        except FitError:
            failed += 1
    return values, failed


def interval(name: str, estimate: float, spread: float, scale: str, replicates: int,
             level: float = 0.9, sigma: float | None = None) -> tuple[float, float]:
    """The bounds of one parameter's interval from its estimate and its bootstrap spread.

    Parameters
    ----------
    name : str
        A name of :data:`PARAMETERS`.
    estimate : float
        The fitted value.
    spread : float
        The replicates' standard deviation on ``scale`` (of the logarithm for ``log``).
    scale : str
        ``log`` (estimate x exp(+-h)) or ``linear`` (estimate +- h).
    replicates : int
        How many replicates the spread comes from (the Student quantile's B - 1).
    level : float
        The coverage, 0.9 for 90 %.
    sigma : float, optional
        The systematic error; by default ``SYSTEMATIC[name]``.

    Returns
    -------
    tuple of float
        (low, high), with h = sqrt((t sd)^2 + (z sigma)^2) (module notes), clipped to the
        parameter's range.
    """
    sigma = SYSTEMATIC.get(name, 0.0) if sigma is None else sigma
    z = stats.norm.ppf(0.5 + 0.5 * level)
    t = stats.t.ppf(0.5 + 0.5 * level, max(replicates - 1, 1))
    h = float(np.hypot(t * spread, z * sigma))
    if scale == "log":
        return estimate * np.exp(-h), estimate * np.exp(h)
    lo, hi = _bounds(name)
    return max(estimate - h, lo), min(estimate + h, hi)


def _entry(name: str, estimate: float, draws: np.ndarray, level: float) -> dict:
    """One parameter's JSON entry: on the log scale of its magnitude where it and all its replicates
    have one sign (a signed pitch: the handedness kept, the magnitude multiplicative), else on the
    linear scale, where a relative systematic error becomes one in the parameter's units."""
    draws = draws[np.isfinite(draws)]
    sign = np.sign(estimate)
    scale = PARAMETERS[name] if sign != 0 and np.all(np.sign(draws) == sign) else "linear"
    values = np.log(sign * draws) if scale == "log" else draws
    spread = float(np.std(values, ddof=1)) if len(values) >= 2 else 0.0
    sigma = SYSTEMATIC.get(name, 0.0)
    if PARAMETERS[name] == "log" and scale == "linear":
        sigma *= abs(estimate)
    low, high = sorted(interval(name, estimate, spread, scale, len(draws), level, sigma))
    return {"estimate": _r(estimate), "low": _r(low), "high": _r(high), "scale": scale,
            "bootstrap_sd": _r(spread)}


def fit_intervals(state, flyaway_stage: Callable, replicates: int = 6, seed: int = 0,
                  level: float = 0.9) -> dict:
    """Every fitted parameter's interval at ``level`` (module notes), as the fit report's entry.

    Parameters
    ----------
    state : FitState
        A state through the ``flyaways`` stage.
    flyaway_stage : callable
        The ``flyaways`` stage function of :mod:`core.fit.pipeline`.
    replicates : int
        Bootstrap replicates (at least 2).
    seed : int
        The resampling's seed.
    level : float
        The intervals' coverage, 0.9 for 90 %.
    thin : int
        A replicate's curves keep every ``thin``-th vertex.

    Returns
    -------
    dict
        ``level``, ``replicates`` (those that ran), ``failed``, ``seed``, ``seconds``,
        ``method`` and ``parameters``: per name of :data:`PARAMETERS` (plus ``plies`` and
        ``migration_max``, fixed) ``estimate``, ``low``, ``high``, ``scale`` and ``bootstrap_sd``.
    """
    if replicates < 2:
        raise FitError(f"intervals need at least 2 bootstrap replicates, got {replicates}")
    start = time.perf_counter()
    values, failed = bootstrap(state, flyaway_stage, replicates, seed)
    point = parameter_values(state.params)
    fixed = {"plies": float(state.params.plies), "migration_max": state.params.migration_max}
    out = {name: {"estimate": v, "low": v, "high": v, "scale": "fixed", "bootstrap_sd": 0.0}
           for name, v in fixed.items()}
    if len(values) >= 2:
        for name in PARAMETERS:
            out[name] = _entry(name, point[name], np.array([v[name] for v in values]), level)
    return {"level": level, "replicates": len(values), "failed": failed, "seed": seed,
            "seconds": round(time.perf_counter() - start, 3),
            "method": "bootstrap of the cheap stages over curves, widened by the systematic error "
                      "measured on the damage family (core.fit.intervals)",
            "parameters": out}


def plot_intervals(intervals: dict):
    """A matplotlib figure of the intervals: each parameter's bounds relative to its estimate.

    Parameters
    ----------
    intervals : dict
        The report's ``intervals`` entry (:func:`fit_intervals`).

    Returns
    -------
    matplotlib.figure.Figure
        One row per parameter with an interval: low / estimate and high / estimate (the
        bounds minus the estimate for an estimate at zero), clipped to +-1, the bootstrap's
        part darker, and the estimate and bounds as numbers.
    """
    import matplotlib.pyplot as plt

    rows = [(n, e) for n, e in intervals["parameters"].items() if e["scale"] != "fixed"]
    fig, ax = plt.subplots(figsize=(6, 0.25 * len(rows) + 1.2))
    z = stats.t.ppf(0.5 + 0.5 * intervals["level"], max(intervals["replicates"] - 1, 1))
    for i, (_, e) in enumerate(rows):
        est = e["estimate"]
        if e["scale"] == "log":
            lo, hi = e["low"] / est - 1.0, e["high"] / est - 1.0
            boot = np.expm1([-z * e["bootstrap_sd"], z * e["bootstrap_sd"]])
        else:
            scale = abs(est) if est != 0 else 1.0
            lo, hi = (e["low"] - est) / scale, (e["high"] - est) / scale
            boot = np.array([-z, z]) * e["bootstrap_sd"] / scale
        ax.plot(np.clip([lo, hi], -1, 1), [i, i], color="tab:blue", lw=4, alpha=0.4)
        ax.plot(np.clip(boot, -1, 1), [i, i], color="tab:blue", lw=4)
        ax.text(1.05, i, f"{est:.4g} [{e['low']:.4g}, {e['high']:.4g}]", va="center", fontsize=6)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(-1, 1)
    ax.set_yticks(range(len(rows)), [n for n, _ in rows], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("bound / estimate - 1 (linear scale: (bound - estimate) / |estimate|)")
    ax.set_title(f"{100 * intervals['level']:.0f} % intervals ({intervals['replicates']} replicates; "
                 "dark: bootstrap alone)", fontsize=9)
    return fig
