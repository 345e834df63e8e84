"""``yarnfit textile``: populate the yarn centre curves of a textile with fibers, streamed to a file."""

from __future__ import annotations

import argparse
import sys

from core.cli.output import add_output_arguments, output_format, write_geometry
from core.cli.textile_yarns import curve_yarns, textile_yarns
from core.errors import ParameterError

__all__ = ["register", "run_textile"]

def run_textile(args: argparse.Namespace) -> int:
    """``yarnfit textile``: write the fibers of every yarn curve of a textile.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status, 0.
    """
    from core.forkserver import default_jobs, start_server

    if (default_jobs() if args.jobs is None else args.jobs) > 1:
        start_server()   # the workers' interpreter starts while this one imports, reads and plans
    import numpy as np

    from core.export import export
    from core.formats.fiber_yarns import sidecar_path
    from core.textile import load_centre_curves, plan_textile, split_plan
    from core.textile.curves import check_for_yarn
    from core.textile.parallel import check_count, unit_vertices, write_units
    from core.textile.populate import yarn_radius
    from core.textile.yarns import plan_runs, split_runs

    jobs = default_jobs() if args.jobs is None else check_count(args.jobs, "--jobs")
    fmt = output_format(args, "bcc")
    params, _, default_id = textile_yarns(args.params, args.yarn, args.yarn_id)
    curves = load_centre_curves(args.curves, args.spacing, kinks=True)
    per_curve = curve_yarns(len(curves), default_id, args.curve_yarns, params)
    radius = np.array([args.scale * yarn_radius(params[y]) for y in per_curve])
    check_for_yarn(curves, curves.is_closed(), radius, args.curves, kinks=False)
    settings = {"spacing": args.spacing, "seed": args.seed, "scale": args.scale, "perturb": args.perturb}
    if len(set(per_curve)) == 1:
        plan = plan_textile(curves, params[default_id], **settings)
        file = export(plan, fmt, yarn_ids=default_id, **_format_options(fmt, args, [default_id]))
        split, length = split_plan, plan.centre.total_length
    else:
        plan = plan_runs(curves, per_curve, params, **settings)
        file = export(plan, fmt, **_format_options(fmt, args, plan.yarn_ids))
        split, length = split_runs, plan.total_length
    per_unit = (unit_vertices(file) if args.unit_vertices is None
                else check_count(args.unit_vertices, "--unit-vertices"))
    units = split(plan, per_unit)
    written = write_geometry(args, file, "textile",
                             lambda dest, progress: write_units(dest, file, units, jobs, progress))
    if args.output != "-" and fmt not in YARN_FORMATS:
        with open(sidecar_path(args.output), "wb") as fh:
            fh.write(file.fiber_yarns())
    if args.output != "-" and not args.quiet:
        print(f"{args.output}: {len(curves)} yarn curves ({length:.6g} cm of yarn), "
              f"{len(plan)} fibers, {plan.n_points} vertices, {written} bytes ({fmt})", file=sys.stderr)
    return 0


#: The formats that name every fiber's yarn themselves; the others get a yarns file beside them.
YARN_FORMATS = ("ply", "usd", "usda")


def _format_options(fmt: str, args: argparse.Namespace, yarn_ids) -> dict:
    """The writer options ``--fiber-radius`` and ``--up-axis`` give (refused for a format without them)."""
    options = {}
    if args.fiber_radius:
        if fmt not in ("usd", "usda", "mitsuba"):
            raise ParameterError(f"--fiber-radius is written by usd, usda and mitsuba files, not {fmt}")
        options["radius"] = _fiber_radius(args.fiber_radius, yarn_ids)
    if args.up_axis is not None:
        if fmt not in ("usd", "usda"):
            raise ParameterError(f"--up-axis is written by usd and usda files, not {fmt}")
        options["up_axis"] = args.up_axis
    return options


def _fiber_radius(given: list[str], yarn_ids) -> float | dict:
    """``--fiber-radius`` values (``R`` for every yarn, ``NAME=R`` for one) as the writer's ``radius``:
    one number, or one per yarn id."""
    from core.formats.mitsuba import DEFAULT_RADIUS

    every, per_yarn = None, {}
    for value in given:
        name, sep, number = value.rpartition("=")
        try:
            r = float(number)
        except ValueError:
            raise ParameterError(f"--fiber-radius takes R or NAME=R (cm), not {value!r}") from None
        if not 0 < r < float("inf"):
            raise ParameterError(f"--fiber-radius must be positive, got {number}")
        if not sep:
            every = r
        elif name not in yarn_ids:
            raise ParameterError(f"--fiber-radius {value}: no yarn {name!r} (yarns: {', '.join(yarn_ids)})")
        else:
            per_yarn[name] = r
    if not per_yarn:
        return every
    return {y: per_yarn.get(y, DEFAULT_RADIUS if every is None else every) for y in yarn_ids}


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``textile`` command to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser(
        "textile", help="populate the yarn curves of a textile with fibers",
        description="Populate every yarn centre curve of CURVES (a knitted or woven textile, e.g. a BCC "
                    "file of Catmull-Rom or B-spline yarn curves from textile software) with the fibers "
                    "of the procedural yarn PARAMS: each curve gets a straight yarn of its own length "
                    "and its own seed, bent onto the curve along its rotation-minimising frame. Fibers "
                    "of a closed curve start and end at its first point (the seam). The output is "
                    "streamed: any textile fits in bounded memory, and the same inputs always give the "
                    "same fibers.")
    p.add_argument("curves", metavar="CURVES",
                   help="yarn centre curves: BCC (PL, C0 or BS; spline curves are evaluated) or any "
                        "curve format yarnfit reads (as polylines); lengths in cm")
    p.add_argument("params", metavar="PARAMS",
                   help="the yarn of every curve --curve-yarns maps to no other: a preset name (see "
                        "'yarnfit presets'), a JSON parameter file, an authors' parameter file, or the "
                        "NAME of a --yarn")
    p.add_argument("--spacing", type=float, default=0.01, metavar="D",
                   help="vertex spacing along the fibers in cm (default: 0.01)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="base random seed; each curve's yarn gets its own seed from it (default: 0)")
    p.add_argument("--scale", type=float, default=1.0, metavar="X",
                   help="scale of the yarn cross-section (default: 1; twist pitches are kept)")
    p.add_argument("--perturb", action="store_true",
                   help="add the random radial perturbation of fibers and hairs")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="processes that populate the work units in parallel (default: all cores); the "
                        "output is the same whatever N")
    p.add_argument("--unit-vertices", type=int, metavar="V",
                   help="vertices per work unit (default: 8 million for BCC and PLY, 2 million for "
                        "text formats); bounds the memory of the units in flight")
    p.add_argument("--yarn", action="append", metavar="NAME=PARAMS",
                   help="a yarn of the textile: its name (the yarn id files give its fibers) and its "
                        "parameters (a preset or a parameter file); repeat for several yarns, map them "
                        "to curves with --curve-yarns; PARAMS may name one")
    p.add_argument("--curve-yarns", metavar="MAP",
                   help='which curves have which yarn: a JSON object curve index -> yarn name, e.g. '
                        '\'{"1": "silk", "3": "silk"}\', or a file of one (as the service\'s "yarns"); '
                        "the other curves have PARAMS")
    p.add_argument("--fiber-radius", action="append", metavar="R",
                   help="fiber radius in cm written by usd, usda (widths) and mitsuba files "
                        "(default: 7.5e-4); NAME=R for one yarn's (repeat)")
    p.add_argument("--up-axis", choices=("Y", "Z"),
                   help="the USD stage's up axis (default: Y)")
    add_output_arguments(p, default_format="bcc")
    p.set_defaults(run=run_textile)
