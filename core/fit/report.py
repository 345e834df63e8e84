"""The fit report: per-stage diagnostics (JSON) and the validation of a fit.

:func:`stage_report` gathers what each stage saw: classification counts and
the (d_min, d_max) scatter of Fig. 8, the stacked cross-section of Fig. 7
(subsampled), the migration grid's error surface (Eq. 7), the likelihood of
the density fit (Eqs. 9-10) and the flyaway counts. :func:`validate`
regenerates a yarn from the fitted parameters (:func:`core.generate.generate`)
and compares it with the measurement by radial density profile, bounding
radius and flyaway statistics. :func:`sampling_warnings` says where the scan
is too short for what the fit reads off it. :func:`write_plots` draws these with
matplotlib, including one goodness-of-fit figure (and the intervals', when fitted).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.fit.classify import REGULAR
from core.fit.density import radial_pdf

__all__ = ["stage_report", "validate", "sampling_warnings", "write_plots", "radial_profile",
           "MIN_PLY_TURN", "MIN_HUMP_SHARE"]

_PROFILE_BINS = 40
#: The least share of a ply turn a sample spans without a warning: over less, the ply helix (Eq. 4)
#: bends through under half a turn, and K, its pitch and radius trade against the yarn's axis.
MIN_PLY_TURN = 0.5
#: The least share of the regular fibers' length in pieces spanning half a migration period (or half
#: the sample, where it is shorter) without a warning. A loop lifts its fiber over one migration
#: period (docs/model.md, step 4), and it is counted where a piece's fit shows the hump over its R_i:
#: on shorter pieces the loop reads as a larger R_i. On short CT traces (bench/fit_short_scans.py)
#: the share was 0.07-0.12 on four yarns whose loops came out 0.17-0.52 of the truth; it was 0.58 or
#: more on the external set and the family, and 0.30-1.0 on 0.45 cm samples whose loops came within
#: 30 % (docs/fit-robustness.md, "Short traces").
MIN_HUMP_SHARE = 0.25


def _sub(a: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    if len(a) <= n:
        return a
    return a[np.sort(np.random.default_rng(seed).choice(len(a), n, replace=False))]


def _r(v: float) -> float:
    return float(round(float(v), 6))


def stage_report(*, prepared, cloud, ellipse0, scale, twist_rms, migration, kept, density, flyaways,
                 hairs, loops, options) -> dict:
    """JSON-ready diagnostics of every stage (see the module notes).

    Parameters
    ----------
    prepared : list of SampleFit
        The samples as the stages left them (:mod:`core.fit.state`).
    cloud : ndarray, shape (n, 2)
        The stacked cross-section (Fig. 7).
    ellipse0 : tuple of float
        The provisional (e_X, e_Y), 2 sigma of ``cloud``.
    scale : float
        The density stage's scale of the radii.
    twist_rms : float
        RMS residual of the fiber twist fit, radians.
    migration : MigrationFit
        The grid fit of Eqs. 7-8.
    kept : ndarray of bool
        The vertices the migration fit kept.
    density : DensityFit
        The fit of Eqs. 9-10.
    flyaways : list of FlyawayFit
        What each sample's flyaways showed.
    hairs : int
        Hairs counted.
    loops : float
        Loops counted (a loop broken into pieces counts once between them).
    options : FitOptions
        The fit's settings (``report_points``).

    Returns
    -------
    dict
        One entry per stage: ``untie``, ``classify``, ``migration``, ``density``, ``flyaways``.
    """
    d_min = np.concatenate([p.classes.d_min for p in prepared]) / scale
    d_max = np.concatenate([p.classes.d_max for p in prepared]) / scale
    labels = np.concatenate([p.classes.label for p in prepared])
    fin = np.isfinite(d_min) & np.isfinite(d_max)
    idx = _sub(np.flatnonzero(fin), 2000)
    counts = {"regular": 0, "flyaway": 0, "alien": 0}
    for p in prepared:
        for k, v in p.classes.counts().items():
            counts[k] += v
    norm = cloud / np.asarray(ellipse0) / scale
    grid = np.linspace(0, 1, 101)
    return {
        "untie": {"stacked_points": int(len(cloud)), "ellipse_2sigma": [_r(ellipse0[0]), _r(ellipse0[1])],
                  "cross_section": [[_r(a), _r(b)] for a, b in _sub(norm, options.report_points)]},
        "classify": {"counts": counts,
                     "flyaway_threshold": [[_r(t / scale) for t in p.classes.flyaway_threshold]
                                           for p in prepared],
                     "alien_threshold": [[_r(t / scale) for t in p.classes.alien_threshold]
                                         for p in prepared],
                     "scatter": {"d_min": [_r(v) for v in d_min[idx]], "d_max": [_r(v) for v in d_max[idx]],
                                 "label": [int(v) for v in labels[idx]]}},
        "migration": {"twist_rms_rad": _r(twist_rms), "fibers": int(len(migration.radius)),
                      "vertices_dropped_as_loops": int((~kept).sum()),
                      "error": _r(migration.total_error),
                      "grid": {"r_min": [_r(v) for v in migration.grid_r_min],
                               "s": [_r(v) for v in migration.grid_s],
                               "error": [[_r(v) for v in row] for row in migration.grid_error]}},
        "density": {"log_likelihood": _r(density.log_likelihood), "fibers": density.samples,
                    "scale": _r(density.scale), "radius_error": _r(density.noise),
                    "distribution_spread_ks": _r(density.spread),
                    "radii": [_r(v) for v in np.sort(migration.radius / density.scale)],
                    "pdf": {"R": [_r(v) for v in grid],
                            "p": [_r(v) for v in radial_pdf(grid, density.epsilon, density.beta)]}},
        "flyaways": {"hairs": int(hairs), "loops": round(float(loops), 2),
                     "hair_tips_uncensored": int(sum(len(f.hair_tips) for f in flyaways))},
    }


def sampling_warnings(lengths: np.ndarray, ply_pitch: float, hump_share: float,
                      migration_period: float) -> list[str]:
    """What the scan is too short to show, as warnings for the report.

    Parameters
    ----------
    lengths : ndarray
        The samples' lengths (cm).
    ply_pitch : float
        The fitted ply pitch alpha_ply (cm, signed).
    hump_share : float
        The share of the regular fibers' length in pieces spanning half a migration period, or half
        the sample where it is shorter.
    migration_period : float
        The fitted migration period, |alpha| / s (cm).

    Returns
    -------
    list of str
        One sentence per shortfall (:data:`MIN_PLY_TURN`, :data:`MIN_HUMP_SHARE`); empty when none.
    """
    out = []
    turn = float(np.max(lengths)) / abs(ply_pitch) if ply_pitch else np.inf
    if turn < MIN_PLY_TURN:
        out.append(f"the sample spans {turn:.2f} of a ply turn (the fitted ply pitch is "
                   f"{abs(ply_pitch):.3g} cm): K, the ply pitch and the ply radius rest on less than half "
                   f"a turn and may be wrong")
    if hump_share < MIN_HUMP_SHARE:
        span = 0.5 * min(migration_period, float(np.max(lengths)))
        out.append(f"only {100 * hump_share:.0f} % of the regular fibers' length lies in pieces spanning "
                   f"{span:.3g} cm (half a migration period, or half the sample) or more: the loops on "
                   f"regular fibers, counted on the fibers the pieces were followed into, may be too "
                   f"few, and the ply ellipse too large")
    return out


def radial_profile(points: np.ndarray, r_max: float) -> np.ndarray:
    """Fraction of vertices per radial bin of the distance from the yarn axis, out to ``r_max``.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        Vertices, z along the yarn axis.
    r_max : float
        The outer edge of the last bin.

    Returns
    -------
    ndarray
        The share of the vertices in each of the equal bins.
    """
    r = np.hypot(points[:, 0], points[:, 1])
    h, _ = np.histogram(r, bins=_PROFILE_BINS, range=(0.0, r_max))
    return h / max(len(r), 1)


def _stats(points: np.ndarray) -> dict:
    r = np.hypot(points[:, 0], points[:, 1])
    return {"bounding_radius": _r(r.max()), "radius_p99": _r(np.quantile(r, 0.99)),
            "radius_p50": _r(np.median(r))}


def validate(params, prepared, total_length: float, options) -> dict:
    """Regenerate from ``params`` and compare with the measurement.

    Compared: the radial vertex-density profile about the yarn axis (its
    total-variation distance), bounding radius and radius quantiles.
    Fitting the regenerated yarn again is left to the tests (it would
    double the cost).

    Parameters
    ----------
    params : YarnParams
        The fitted parameters.
    prepared : list of SampleFit
        The measured samples in their axis frames.
    total_length : float
        The samples' summed length.
    options : FitOptions
        The fit's settings (``validation_seed``).

    Returns
    -------
    dict
        Measured and regenerated radius statistics and profiles, their
        total-variation distance and the bounding radii's ratio.
    """
    try:
        from core.generate import generate
    except ImportError:  # pragma: no cover - the generator ships with the core library
        return {"skipped": "the generator is not available"}
    from core.model import Sample

    measured = np.concatenate([p.fibers.points for p in prepared])
    length = max(p.axis.length for p in prepared)
    regen = generate(params, Sample(length=length), seed=options.validation_seed).points
    ms, gs = _stats(measured), _stats(regen)
    r_max = 1.2 * max(ms["bounding_radius"], gs["bounding_radius"])
    pm, pg = radial_profile(measured, r_max), radial_profile(regen, r_max)
    return {
        "measured": ms, "regenerated": gs,
        "profile_bins": [_r(v) for v in np.linspace(0, r_max, _PROFILE_BINS + 1)],
        "profile_measured": [_r(v) for v in pm], "profile_regenerated": [_r(v) for v in pg],
        "profile_tv_distance": _r(0.5 * np.abs(pm - pg).sum()),
        "bounding_radius_ratio": _r(gs["bounding_radius"] / max(ms["bounding_radius"], 1e-12)),
    }


def write_plots(report: dict, directory: str | Path) -> list[Path]:
    """PNG figures of the report: Fig. 7 and 8 analogues, the migration surface, the fit check and
    what the scan did (the measured damage with the regenerate-and-compare check).

    Parameters
    ----------
    report : dict
        A fit's report (:attr:`FitResult.report`).
    directory : str or Path
        Where the figures go; created if missing.

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        path = out / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    cs = np.asarray(report["untie"]["cross_section"])
    fig, ax = plt.subplots(figsize=(4, 4))
    ax.hexbin(cs[:, 0], cs[:, 1], gridsize=40, cmap="viridis")
    ax.set_aspect("equal")
    ax.set_title("stacked ply cross-section (X/e_X, Y/e_Y)")
    save(fig, "cross_section.png")

    sc = report["classify"]["scatter"]
    fig, ax = plt.subplots(figsize=(4, 4))
    lab = np.asarray(sc["label"])
    for v, name in ((REGULAR, "regular"), (1, "flyaway"), (2, "alien")):
        sel = lab == v
        ax.scatter(np.asarray(sc["d_min"])[sel], np.asarray(sc["d_max"])[sel], s=6, label=name)
    ax.set_xlabel("d_min")
    ax.set_ylabel("d_max")
    ax.legend()
    ax.set_title("fiber classification (Eq. 6)")
    save(fig, "classification.png")

    g = report["migration"]["grid"]
    fig, ax = plt.subplots(figsize=(5, 4))
    im = ax.pcolormesh(g["s"], g["r_min"], np.log(np.asarray(g["error"]) + 1e-12), shading="auto")
    fig.colorbar(im, ax=ax, label="log E_mig")
    ax.set_xlabel("s")
    ax.set_ylabel("R_min")
    ax.set_title("migration grid (Eq. 7)")
    save(fig, "migration_grid.png")

    val = report.get("validation", {})
    if "profile_measured" in val:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
        edges = np.asarray(val["profile_bins"])
        mid = 0.5 * (edges[1:] + edges[:-1])
        axes[0].plot(mid, val["profile_measured"], label="measured")
        axes[0].plot(mid, val["profile_regenerated"], label="regenerated")
        axes[0].set_xlabel("distance from axis")
        axes[0].set_title(f"radial profile (TV {val['profile_tv_distance']:.3f})")
        axes[0].legend()
        d = report["density"]
        axes[1].hist(d["radii"], bins=20, density=True, alpha=0.5, label="fitted R_i")
        axes[1].plot(d["pdf"]["R"], d["pdf"]["p"], label="Eq. 9 fit")
        axes[1].set_xlabel("R")
        axes[1].legend()
        axes[1].set_title(f"fiber radii (spread KS {d['distribution_spread_ks']:.3f})")
        save(fig, "goodness_of_fit.png")
    if report.get("intervals", {}).get("parameters"):
        from core.fit.intervals import plot_intervals

        save(plot_intervals(report["intervals"]), "intervals.png")
    if "damage" in report:
        save(_scan_figure(plt, report), "scan_damage.png")
    return written


def _scan_figure(plt, report: dict):
    """What the scan did (the measured damage) and the regenerate-and-compare check."""
    d = report["damage"]
    syn = report.get("synthesis")
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8), gridspec_kw={"width_ratios": [1.1, 1, 1]})
    lines = [f"pieces {d['pieces']}, mean {d['piece_length_mean']:.3f} cm ({d['piece_shape']}, "
             f"CV {d['piece_length_cv']:.2f})",
             f"vertex spacing {d['spacing'] * 1e4:.0f} um (CV {d['spacing_cv']:.2f}, "
             f"{100 * d['long_segment_share']:.0f} % over 1.5x)",
             f"jitter {d['jitter_xy'] * 1e4:.1f} um across, {d['jitter_z'] * 1e4:.1f} um along",
             f"gaps: median {d['gap_median'] * 1e4:.0f} um, 90 % {d['gap_p90'] * 1e4:.0f} um, "
             f"{100 * d['gapped_end_share']:.0f} % of inner ends",
             f"end cuts: {d['end_curves'][0]:.0f} / {d['end_curves'][1]:.0f} curves, "
             f"tilt {d['end_tilt_deg'][0]:.1f} / {d['end_tilt_deg'][1]:.1f} deg"]
    if syn:
        lines.append(f"regenerated: mismatch {syn['mismatch']:.3f} (threshold {syn['threshold']:.2f})")
        if "scatter" in syn:
            lines.append(f"Fig. 8 scatter: KS d_max {syn['scatter']['d_max_ks']:.3f}, "
                         f"d_min {syn['scatter']['d_min_ks']:.3f}")
    axes[0].axis("off")
    axes[0].text(0.0, 1.0, "\n".join(lines), va="top", fontsize=7.5, family="monospace")
    axes[0].set_title("what the scan did")
    lr = d.get("length_by_radius")
    if lr:
        e = np.asarray(lr["radius_edges"])
        axes[1].stairs(lr["share"], e, label="measured")
        if syn:
            g = np.asarray(syn["length_regenerated"])
            axes[1].stairs(g / max(g.sum(), 1e-12), e, label="regenerated, damaged")
            axes[1].axvline(syn["boundary"], color="k", lw=0.8, ls="--", label="flyaway threshold")
        axes[1].set_yscale("log")
        axes[1].set_xlabel("distance from ply centre / b")
        axes[1].set_title("share of fiber length")
        axes[1].legend(fontsize=7)
    if syn:
        lo = np.asarray(syn["radius_edges"])[:-1]
        axes[2].plot(lo, syn["ends_measured"], "o-", label="measured")
        axes[2].plot(lo, syn["ends_regenerated"], "s--", label="regenerated, damaged")
        axes[2].set_yscale("log")
        axes[2].set_xlabel("radius / b")
        axes[2].set_title("piece ends beyond radius, per cm per ply")
        axes[2].legend(fontsize=7)
    else:
        axes[2].axis("off")
    return fig
