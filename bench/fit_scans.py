"""Scans as they come: the fits of tests/fit/test_scans.py, and what the fitter sees of each damage.

Run: ``.venv/bin/python bench/fit_scans.py [--figure docs/fit-scans.png] [FILTER ...]``
(from the repository root). It fits every case of ``tests/fit/test_scans.py``
(a random yarn under the default damage and one kind of
:func:`core.fit.degrade.scan_damage`'s: a bent axis, lost material, short
samples) and prints the fitted e_X, m and K against the truth with the
misses, the seconds, and what the fit measured of the damage: the bend's
radius and bow, and the share of the fibers' length the scan kept.

With ``--figure`` it also draws, from the first bent and the first lost-material
case, what the fitter sees: the stacked cross-section of a bent yarn about its
straight axis and straightened along its centreline, and the fibers crossing
each cross-section, counted from the pieces and followed across their gaps
(:mod:`core.fit.coverage`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.fit.axis import fit_axis, to_axis_frame  # noqa: E402
from core.fit.centreline import fit_centreline, straighten  # noqa: E402
from core.generate import generate  # noqa: E402
from core.model import Sample  # noqa: E402
from tests.fit.acceptance import misses  # noqa: E402
from tests.fit.test_scans import CASES, fit_case  # noqa: E402


def _print_fit(case) -> None:
    name, truth, length, seed, damage, tracked, gaps = case
    t = time.perf_counter()
    result, ref = fit_case(truth, length, seed, damage, tracked)
    seconds = time.perf_counter() - t
    fit, rep = result.params, result.report
    missed = {c: m for c, m in misses(fit, ref).items() if c not in gaps}
    bend = rep["axis"][0]
    lost = rep["lost_material"]
    bent = f"bend R {bend['bend_radius']:.1f} cm, bow {bend['bow']:.4f}" if bend["bend_radius"] \
        else "straight"
    ex = fit.ellipse_x / truth.ellipse_x - 1
    print(f"{name:24s} {seconds:5.1f} s  K {fit.plies}/{truth.plies}  e_X {ex:+.3f}"
          f"  m {fit.fibers_per_ply}/{truth.fibers_per_ply}  {bent}  kept {lost['kept_share']:.2f}"
          f"  follow bias {lost['follow_bias']:.3f}"
          f"  {'; '.join(missed.values()) or 'passes'}", flush=True)


def _figure(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from core.fit import FitOptions, MeasuredSample
    from core.fit.pipeline import _STAGES
    from core.fit.state import FitState

    bent = next(c for c in CASES if c[0].startswith("bent"))
    _, truth, length, seed, damage, _, _ = bent
    fibers = damage.fibers(generate(truth, Sample(length=length), seed=seed), seed)
    axis = fit_axis(fibers)
    frame = to_axis_frame(fibers.select(axis.inliers), axis)
    line = fit_centreline(frame, axis.length)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2))
    for a, pts, title in ((ax[0], frame.points, "about the straight axis"),
                          (ax[1], straighten(frame, line).points, "straightened along the centreline")):
        sub = pts[:: max(1, len(pts) // 30000)]
        a.scatter(sub[:, 0], sub[:, 1], s=0.2, alpha=0.3, color="k")
        a.set_aspect("equal")
        a.set_title(f"bent yarn (R {damage.bend_radius:.0f} cm, {length:.0f} cm): {title}", fontsize=9)
        a.set_xlabel("x (cm)")
    lim = max(np.abs(ax[0].get_xlim()).max(), np.abs(ax[0].get_ylim()).max())
    for a in ax[:2]:
        a.set_xlim(-lim, lim)
        a.set_ylim(-lim, lim)
    lost = next(c for c in CASES if c[0].startswith("lost"))
    _, truth, length, seed, damage, _, _ = lost
    state = FitState(options=FitOptions(validate_fit=False),
                     measured=[MeasuredSample(damage.fibers(generate(truth, Sample(length=length), seed=seed),
                                                            seed))], report={})
    for _, stage in _STAGES[:-1]:
        stage(state, lambda f: None)
    from core.fit.classify import REGULAR
    from core.fit.coverage import _ends, followed_spans

    p = state.samples[0]
    regular = (p.classes.label == REGULAR) & ~p.whole_hairs
    cur = p.untied.curves.select(regular)
    half = 0.5 * p.axis.length
    z0, z1 = _ends(cur, *state.ellipse, state.fiber_wavenumber)[:2]
    lo, hi, _ = followed_spans(cur, p.ply[regular], *state.ellipse, state.fiber_wavenumber, (-half, half),
                               state.migration.r_min)
    planes = np.linspace(-half, half, 201)
    pieces = ((z0[None, :] <= planes[:, None]) & (z1[None, :] >= planes[:, None])).sum(axis=1)
    followed = ((lo[None, :] <= planes[:, None]) & (hi[None, :] >= planes[:, None])).sum(axis=1)
    ax[2].plot(planes, pieces / truth.plies, label="pieces crossing")
    ax[2].plot(planes, followed / truth.plies,
               label="fibers followed across gaps\n(m: their median over the middle half,"
                     "\nover the follow bias)")
    ax[2].axhline(truth.fibers_per_ply, color="k", ls="--", lw=0.8, label="true m")
    ax[2].set_xlabel("z (cm)")
    ax[2].set_ylabel("fibers per ply")
    ax[2].set_title(f"lost material ({length:.0f} cm): fibers per ply at each cross-section", fontsize=9)
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("filter", nargs="*", help="fit only the cases whose name contains one of these")
    parser.add_argument("--figure", type=Path, help="write the before/after figure here")
    args = parser.parse_args()
    for case in CASES:
        if not args.filter or any(f in case[0] for f in args.filter):
            _print_fit(case)
    if args.figure:
        _figure(args.figure)


if __name__ == "__main__":
    main()
