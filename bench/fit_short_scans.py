"""Short scans with short traces, as a micro-CT field of view gives them: the fits and their misses.

Run: ``.venv/bin/python bench/fit_short_scans.py [--seeds 11-18] [--tracked] [--damage scan]``
(from the repository root). Each case is a random yarn (``tests/fit/random_yarns.py``, K 2-5) on a
micro-CT field of view as ``core.fit.degrade.short_scan_damage`` draws it: 0.15-0.5 cm, traced in
pieces of 0.04-0.1 cm (a few times shorter than the fibers of such a view), with gaps after every
break, pieces lost where fibers crowd, hops onto neighbouring fibers and voxel snapping;
``--tracked`` adds its ply centres (3 % too close to the axis, wandering by 5 %). With ``--damage
scan`` the yarn is 1-3 cm (1 + seed % 3) under every damage of ``core.fit.degrade.scan_damage`` at
once (a tracker's output: bent, a third of the material lost, swaps, voxels, pieces of 0.12-0.3
cm) instead; ``tests/fit/test_scans.py`` holds them one at a time. Per case it prints the
fitted / true K, m (with the kept share the fit estimated), hair density, loop density (against
the loops realised), hair tip and e_X, what the loop count rests on (the loops counted, on
flyaway curves and lifted on regular pieces or on the fibers they were followed into, the share
of the regular length they were counted on, and the share in pieces long enough to show a loop's
hump, ``core.fit.report.sampling_warnings``), the warnings, the seconds and every criterion of
``tests/fit/acceptance.py`` missed. No test holds these cases: the damage is harsher than
``tests/fit/test_scans.py``'s, and the misses are the fitter's known gaps on such scans
(docs/fit-robustness.md, "Short traces").
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.fit_intervals import _seeds  # noqa: E402
from core.fit import FitOptions, MeasuredSample, fit_yarn  # noqa: E402
from core.fit.degrade import scan_damage, short_scan_damage  # noqa: E402
from core.generate import generate  # noqa: E402
from core.model import Sample  # noqa: E402
from tests.fit.acceptance import Yardstick, misses  # noqa: E402
from tests.fit.random_yarns import random_params  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="11-18", help="seeds and ranges, e.g. 11-18 or 3,11-14")
    parser.add_argument("--tracked", action="store_true", help="fit with tracked ply centres too")
    parser.add_argument("--damage", choices=("short", "scan"), default="short",
                        help="short_scan_damage's views (default) or scan_damage's 1-3 cm scans")
    args = parser.parse_args()
    passed = total = 0
    for seed in _seeds(args.seeds):
        length, damage = short_scan_damage(seed) if args.damage == "short" else (1.0 + seed % 3,
                                                                                  scan_damage(seed))
        truth = random_params(seed, plies=2 + seed % 4)
        sample = Sample(length=length)
        fibers = damage.fibers(generate(truth, sample, seed=seed), seed)
        ref = Yardstick.generated(truth, length, seed)
        for tracked in (False, True) if args.tracked else (False,):
            centres = damage.centres(truth, sample.z_range, seed) if tracked else None
            t = time.perf_counter()
            result = fit_yarn(MeasuredSample(fibers, centres), FitOptions(validate_fit=False))
            seconds = time.perf_counter() - t
            p, rep = result.params, result.report
            missed = misses(p, ref)
            passed += not missed
            total += 1
            tip = truth.hair_min_radius.mean + truth.hair_span_radius.mean
            fly = rep["flyaways"]
            kept, warned = rep["lost_material"]["kept_share"], len(rep.get("warnings", []))
            loops = p.loop_density / max(ref.loops, 1e-9)
            print(f"seed {seed} {length:.2f} cm, traces {damage.piece_length:.3f} cm"
                  f"{' tracked' if tracked else ''}: K {p.plies}/{truth.plies}"
                  f"  m {p.fibers_per_ply}/{truth.fibers_per_ply} (kept {kept:.2f})"
                  f"  hair {p.hair_density / truth.hair_density:.2f}  loop {loops:.2f}"
                  f"  tip {p.hair_span_radius.mean / tip:.2f}  e_X {p.ellipse_x / truth.ellipse_x:.2f}"
                  f"  | loops counted {fly['loops']:.0f} on {fly['migrated_share']:.2f}"
                  f" of the regular length, humps show on {fly['hump_share']:.2f}, {warned} warnings"
                  f"  {seconds:.1f} s  | {'; '.join(missed.values()) or 'passes'}", flush=True)
    print(f"{passed} of {total} fits pass every criterion")


if __name__ == "__main__":
    main()
