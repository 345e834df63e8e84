"""The recovered-vs-true table of the README: the nine reference yarns fitted from fibers alone.

Run: ``.venv/bin/python bench/fit_table.py`` (from the repository root). Prints
a Markdown table, fitted / true per parameter; KS is the Kolmogorov distance
of the radial distribution 2R p(R)/q (Eqs. 9-10) between fitted and true
(eps, beta); rho_loop is compared with the loop density the generator
realises on the sample (``tests.fit.acceptance.realised_loop_density``); loop
peak and hair tip are means (cm).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.fit import FitOptions, MeasuredSample, fit_yarn  # noqa: E402
from core.fit.density import kolmogorov_distance  # noqa: E402
from core.formats.fiber_txt import read_fiber_txt  # noqa: E402
from core.presets import PRESET_NAMES, load_preset, load_preset_file  # noqa: E402
from tests.fit.acceptance import realised_loop_density  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
COLUMNS = ("yarn", "K", "m", "R_ply", "α_ply", "α", "e_X", "e_Y", "ε", "β", "KS", "R_min", "s",
           "ρ_loop (realised)", "ρ_hair", "loop peak", "hair tip")


def _pair(a: float, b: float) -> str:
    return f"{a:.4g} / {b:.4g}"


def main() -> None:
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for name in PRESET_NAMES:
        truth = load_preset(name)
        fit = fit_yarn(MeasuredSample(read_fiber_txt(DATA / f"{name}_seed1.txt.gz")),
                       FitOptions(validate_fit=False)).params
        ks = kolmogorov_distance((fit.density_epsilon, fit.density_beta),
                                 (truth.density_epsilon, truth.density_beta))
        length = load_preset_file(name).sample.length
        cells = [name, _pair(fit.plies, truth.plies), _pair(fit.fibers_per_ply, truth.fibers_per_ply),
                 _pair(fit.ply_radius, truth.ply_radius), _pair(fit.ply_pitch, truth.ply_pitch),
                 _pair(fit.fiber_pitch, truth.fiber_pitch), _pair(fit.ellipse_x, truth.ellipse_x),
                 _pair(fit.ellipse_y, truth.ellipse_y), _pair(fit.density_epsilon, truth.density_epsilon),
                 _pair(fit.density_beta, truth.density_beta), f"{ks:.3f}",
                 _pair(fit.migration_min, truth.migration_min),
                 _pair(fit.migration_frequency, truth.migration_frequency),
                 _pair(fit.loop_density, realised_loop_density(truth, length)),
                 _pair(fit.hair_density, truth.hair_density),
                 _pair(fit.loop_max_radius.mean, truth.loop_max_radius.mean),
                 _pair(fit.hair_min_radius.mean + fit.hair_span_radius.mean,
                       truth.hair_min_radius.mean + truth.hair_span_radius.mean)]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
