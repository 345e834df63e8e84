"""``yarnfit presets`` and ``yarnfit show``: list and inspect parameter sets."""

from __future__ import annotations

import argparse
import json


def _presets(args: argparse.Namespace) -> int:
    from core.presets import PRESET_NAMES, load_preset

    print(f"{'name':<11} {'K':>2} {'m':>4} {'R_ply':>8} {'alpha_ply':>10} {'alpha':>9} "
          f"{'rho_loop':>9} {'rho_hair':>9}")
    for name in PRESET_NAMES:
        p = load_preset(name)
        print(f"{name:<11} {p.plies:>2} {p.fibers_per_ply:>4} {p.ply_radius:>8.4f} "
              f"{p.ply_pitch:>10.4f} {p.fiber_pitch:>9.4f} {p.loop_density:>9.2f} "
              f"{p.hair_density:>9.2f}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from core.formats.authors_params import AuthorsFile, format_authors_params
    from core.params_io import load_params

    params, sample = load_params(args.params)
    if args.format == "authors":
        print(format_authors_params(AuthorsFile.for_params(params, sample)), end="")
    else:
        out = {"params": json.loads(params.to_json())}
        if sample is not None:
            out["sample"] = {"length": sample.length, "spacing": sample.spacing}
        print(json.dumps(out, indent=2))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``presets`` and ``show`` commands to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser("presets", help="list the paper's nine fitted yarns",
                       description="List the nine presets shipped with yarnfit (Table 2 of the "
                                   "paper) with their main parameters.")
    p.set_defaults(run=_presets)
    p = sub.add_parser("show", help="print a parameter set",
                       description="Print the parameter set PARAMS (a preset name, a JSON "
                                   "parameter file or an authors' parameter file) as JSON or in "
                                   "the authors' format.")
    p.add_argument("params", metavar="PARAMS")
    p.add_argument("--format", choices=("json", "authors"), default="json",
                   help="output format (default: json)")
    p.set_defaults(run=_show)
