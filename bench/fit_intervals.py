"""Calibration of the fit's 90 % intervals on the damage family, and their cost.

Run: ``.venv/bin/python bench/fit_intervals.py [--seeds 0-59] [--modes fibers,tracked]
[--calibrate 0-29 [--folds K]] [--cache FILE] [--cost]`` (from the repository root).

Each case is one yarn of the damage family (``tests/fit/random_yarns.py``: our
generator on Table-2 parameters, damaged by ``core.fit.degrade.damage_family``,
as ``tests/fit/test_family.py``), kept to samples of at most 1 cm so that the
run stays modest, fitted with ``FitOptions(intervals=True)`` two at a time.
Per parameter of ``core.fit.intervals.PARAMETERS`` it prints how often the
truth (the drawn loop density for rho_loop, as tests/fit/acceptance.py)
falls inside the interval: with the bootstrap alone (no systematic term) and
with the intervals as fitted. ``--calibrate SEEDS`` measures the systematic
error sigma_sys on those seeds (each case's need beyond its bootstrap
spread; of n cases the ceil(0.9 (n + 1))-th smallest, a split-conformal
bound) and prints the coverage on the other seeds with it: the table of
docs/fitting.md ("intervals"); ``--folds K`` adds the coverage on the calibration
seeds themselves, each of K groups (seed modulo K) checked against sigma_sys
measured on the other groups. The fits are kept in ``--cache`` (JSON), so a
second run only prints. ``--cost`` times cotton1 1 cm and bench/fit.py's
damaged 2 cm 4 x 110 scan with the intervals off and on, with the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.fit import FitOptions, MeasuredSample, fit_yarn  # noqa: E402
from core.fit.intervals import PARAMETERS, SYSTEMATIC, interval, parameter_values  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: quantities a straight hair does not show (the fit states R_hair_min = N(0, 0); only the tip,
#: hair_tip, is identifiable): reported, not calibrated
UNIDENTIFIABLE = ("hair_min_radius.mean", "hair_min_radius.std", "hair_span_radius.mean",
                  "hair_span_radius.std")
LEVEL = 0.9


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def _case(args: tuple[int, str]) -> dict | None:
    """Fit family yarn ``seed`` with intervals: per parameter the estimate, spread, scale, truth."""
    from core.generate import generate
    from core.model import Sample
    from tests.fit.acceptance import drawn_loop_density
    from tests.fit.random_yarns import family_yarn

    seed, mode = args
    y = family_yarn(seed)
    if y.length > 1.0:
        return None
    sample = Sample(length=y.length)
    fibers = y.damage.fibers(generate(y.truth, sample, seed=seed), seed)
    centres = y.damage.centres(y.truth, sample.z_range, seed) if mode == "tracked" else None
    t = time.perf_counter()
    try:
        res = fit_yarn(MeasuredSample(fibers, centres), FitOptions(validate_fit=False, intervals=True))
    except Exception as exc:  # a refused fit is a row of the table too
        return {"seed": seed, "mode": mode, "error": f"{type(exc).__name__}: {exc}"}
    truth = parameter_values(y.truth)
    truth["loop_density"] = drawn_loop_density(y.truth, y.length, seed)
    iv = res.intervals
    return {"seed": seed, "mode": mode, "length": y.length, "plies": y.truth.plies,
            "fit_plies": res.params.plies, "seconds": time.perf_counter() - t,
            "interval_seconds": iv["seconds"], "replicates": iv["replicates"],
            "parameters": {n: {**iv["parameters"][n], "truth": truth[n]} for n in PARAMETERS
                           if n in iv["parameters"]}}


def _inside(entry: dict, replicates: int, name: str, sigma: float | None) -> bool:
    # a negative estimate (a left-handed pitch) on the log scale gives its bounds high first
    lo, hi = sorted(interval(name, entry["estimate"], entry["bootstrap_sd"], entry["scale"], replicates,
                             LEVEL, sigma))
    return lo - 1e-12 <= entry["truth"] <= hi + 1e-12


def _needed_sigma(entry: dict, replicates: int) -> float:
    """The systematic error this case needs for its truth to fall inside (module notes)."""
    from scipy import stats

    est, truth, sd = entry["estimate"], entry["truth"], entry["bootstrap_sd"]
    if entry["scale"] == "log":
        if est * truth <= 0:  # the handedness missed: no width covers it
            return np.inf
        err = abs(np.log(est / truth))
    else:
        err = abs(est - truth)
    t = stats.t.ppf(0.5 + 0.5 * LEVEL, max(replicates - 1, 1))
    z = stats.norm.ppf(0.5 + 0.5 * LEVEL)
    return float(np.sqrt(max(err * err - (t * sd) ** 2, 0.0)) / z)


def _calibrate(rows: list[dict]) -> dict[str, float]:
    out = {}
    for name in PARAMETERS:
        if name in UNIDENTIFIABLE:
            out[name] = 0.0
            continue
        need = [_needed_sigma(r["parameters"][name], r["replicates"]) for r in rows
                if name in r["parameters"]]
        # split conformal: the ceil((n + 1) level)-th smallest need covers a new case of the same
        # family with a probability of at least the level
        need = np.sort(need)
        k = int(np.ceil((len(need) + 1) * LEVEL))
        out[name] = float(need[min(k, len(need)) - 1]) if len(need) else 0.0
    return out


def _coverage(rows: list[dict], name: str, sigma: float | None) -> tuple[int, int]:
    ok = [_inside(r["parameters"][name], r["replicates"], name, sigma) for r in rows
          if name in r["parameters"]]
    return int(sum(ok)), len(ok)


def _cross_coverage(rows: list[dict], folds: int) -> dict[str, tuple[int, int]]:
    """Per parameter, (covered, cases) when each of ``folds`` groups of the fits (by seed) is
    checked against sigma_sys measured on the other groups: every fit is held out once."""
    out = {name: (0, 0) for name in PARAMETERS}
    for f in range(folds):
        held = [r for r in rows if r["seed"] % folds == f]
        sigma = _calibrate([r for r in rows if r["seed"] % folds != f])
        for name in PARAMETERS:
            a, n = _coverage(held, name, sigma[name])
            out[name] = (out[name][0] + a, out[name][1] + n)
    return out


def _cost() -> None:
    from bench.fit import _fibers

    specs = [("cotton1 1 cm", ("file", "cotton1")), ("2 cm 4x110 damaged", ("random", 2.0, 4, 110, 3, True))]
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}, {os.cpu_count()} cores")
    for name, spec in specs:
        fibers = _fibers(spec)
        fit_yarn(MeasuredSample(fibers), FitOptions())  # compiled kernels loaded
        for on in (False, True, False, True):
            t = time.perf_counter()
            res = fit_yarn(MeasuredSample(fibers), FitOptions(intervals=on))
            wall = time.perf_counter() - t
            extra, cpu = res.timings.get("intervals", 0.0), sum(res.cpu_seconds.values())
            extra_cpu = res.cpu_seconds.get("intervals", 0.0)
            print(f"{name:20s} intervals {'on ' if on else 'off'} wall {wall:6.2f} s, CPU {cpu:6.2f} s"
                  + (f" (intervals {extra:.2f} s wall, {extra / (wall - extra):.2f} x the fit; "
                     f"{extra_cpu:.2f} CPU s, {extra_cpu / (cpu - extra_cpu):.2f} x)" if on else ""),
                  flush=True)
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-79",
                        help="family seeds, e.g. 0-29,40 (those of at most 1 cm run)")
    parser.add_argument("--modes", default="fibers", help="fibers, tracked or both (comma-separated)")
    parser.add_argument("--calibrate", default=None, help="seeds to measure the systematic error on")
    parser.add_argument("--folds", type=int, default=0,
                        help="with --calibrate: also the coverage on the calibration fits, each group of "
                             "seeds (by seed modulo FOLDS) held out of the calibration once")
    parser.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "yarnfit_fit_intervals.json"),
                        help="where the fits are kept between runs")
    parser.add_argument("--cost", action="store_true", help="time the intervals off and on instead")
    args = parser.parse_args()
    if args.cost:
        _cost()
        return
    cache = Path(args.cache)
    rows = json.loads(cache.read_text()) if cache.exists() else []
    done = {(r["seed"], r["mode"]) for r in rows}
    todo = [(s, m) for m in args.modes.split(",") for s in _seeds(args.seeds) if (s, m) not in done]
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average {load}; {len(todo)} fits to run", flush=True)
    with Pool(2) as pool:
        for row in pool.imap_unordered(_case, todo):
            if row is None:
                continue
            rows.append(row)
            cache.write_text(json.dumps(rows))
            print(f"  seed {row['seed']:3d} {row['mode']:8s} " + (row.get("error") or
                  f"{row['seconds']:6.1f} s, intervals {row['interval_seconds']:5.1f} s"), flush=True)
    wanted = {(s, m) for m in args.modes.split(",") for s in _seeds(args.seeds)}
    rows = [r for r in rows if (r["seed"], r["mode"]) in wanted]
    refused = [r for r in rows if "error" in r]
    rows = [r for r in rows if "error" not in r]
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"{len(rows)} fits ({len(refused)} refused: "
          + "; ".join(f"seed {r['seed']} {r['mode']}: {r['error']}" for r in refused) + ")")
    ratio = [r["interval_seconds"] / (r["seconds"] - r["interval_seconds"]) for r in rows]
    print(f"interval time / fit time: median {np.median(ratio):.2f}, largest {np.max(ratio):.2f}")
    k_ok = sum(r["fit_plies"] == r["plies"] for r in rows)
    print(f"K (no interval): exact on {k_ok} of {len(rows)}")
    sigma = None
    check = rows
    if args.calibrate:
        calib = set(_seeds(args.calibrate))
        train = [r for r in rows if r["seed"] in calib]
        check = [r for r in rows if r["seed"] not in calib]
        sigma = _calibrate(train)
        print(f"systematic error measured on {len(train)} fits, coverage on the other {len(check)}:")
        print("SYSTEMATIC = {" + ", ".join(f'"{n}": {v:.4g}' for n, v in sigma.items()) + "}")
    fitted = "calibrated" if sigma else "as fitted"
    cross = _cross_coverage(train, args.folds) if sigma and args.folds > 1 else None
    extra = f" {args.folds} folds of the {len(train)} |" if cross else ""
    print(f"| parameter | scale | bootstrap alone | {fitted} |{extra} sigma_sys |")
    print("|---|---|---|---|" + ("---|" if cross else "") + "---|")

    def share(a: int, n: int) -> str:
        return f"{a}/{n} ({100 * a / max(n, 1):.0f} %)"

    for name in PARAMETERS:
        a, n = _coverage(check, name, 0.0)
        b, _ = _coverage(check, name, None if sigma is None else sigma[name])
        s = SYSTEMATIC[name] if sigma is None else sigma[name]
        note = " (not identifiable)" if name in UNIDENTIFIABLE else ""
        folds = f" {share(*cross[name])} |" if cross else ""
        print(f"| {name}{note} | {PARAMETERS[name]} | {share(a, n)} | {share(b, n)} |{folds} {s:.3g} |")

if __name__ == "__main__":
    main()
