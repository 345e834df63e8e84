"""``yarnfit degrade``: make clean fibers look like a CT measurement (for tests and demos)."""

from __future__ import annotations

import argparse

from core.cli.output import FORMAT_CHOICES
from core.errors import FormatError, ParameterError


def _out_format(path: str, fmt: str | None) -> str:
    from core.formats import FORMATS, format_for_path

    found = fmt or format_for_path(path)
    if found is None:
        raise FormatError(f"{path}: cannot tell the output format from the extension; use --format "
                          f"({', '.join(FORMATS)})")
    return found


def _run(args: argparse.Namespace) -> int:
    import core.fit.degrade as dg
    from core.formats import read_curves, write_curves

    if args.ply_centers_out and not args.params:
        raise ParameterError("--ply-centers-out needs --params (the yarn's parameters: a preset name, "
                             "a JSON file or an authors' parameter file)")
    fibers = read_curves(args.fibers)
    if len(fibers) == 0:
        raise FormatError(f"{args.fibers}: no fibers to degrade")
    try:
        out = dg.degrade(fibers, args.seed, piece_length=args.piece_length, jitter=args.jitter,
                         resample=args.resample, spacing=args.spacing, dust=args.dust,
                         dust_radius=(args.dust_min, args.dust_max), drop=args.drop,
                         reverse=args.reverse, min_vertices=args.min_vertices,
                         shuffle=not args.keep_order)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    write_curves(args.output, out, _out_format(args.output, args.format))
    if args.ply_centers_out:
        from core.params_io import load_params

        params, _ = load_params(args.params)
        z = fibers.points[:, 2]
        try:
            centers = dg.tracked_ply_centers(params, (float(z.min()), float(z.max())), args.seed + 1,
                                             noise=args.center_noise, shorter_by=args.center_shorter_by)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        write_curves(args.ply_centers_out, centers, _out_format(args.ply_centers_out, None))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``degrade`` command to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser(
        "degrade", help="make clean fibers look like CT-derived measurements",
        description="Break the fibers in FIBERS (a yarn along z, any curve format) into pieces, "
                    "re-sample their vertices unevenly, add vertex noise, drop a few fibers, add "
                    "dust far from the yarn, shuffle and reverse curves, and write the result to OUT "
                    "(format from the extension: .txt .bcc .obj .ply .mitsuba.txt, optionally .gz). "
                    "With --ply-centers-out, also write tracked-looking ply-centre curves; these "
                    "need the yarn's parameters (--params: a preset name such as cotton1, a JSON "
                    "parameter file or an authors' parameter file). Lengths are in the fibers' "
                    "units (centimetres for all shipped data).")
    p.add_argument("fibers", metavar="FIBERS", help="clean fiber curves")
    p.add_argument("-o", "--output", metavar="OUT", required=True, help="degraded fibers")
    p.add_argument("--format", choices=FORMAT_CHOICES, help="output format (default: from OUT's extension)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--piece-length", type=float, default=0.3,
                   help="mean length of the pieces fibers break into (default: 0.3)")
    p.add_argument("--jitter", type=float, default=5e-4,
                   help="standard deviation of the vertex noise (default: 5e-4)")
    p.add_argument("--resample", type=float, default=0.5,
                   help="vertex spacing varies by this fraction around the mean (default: 0.5)")
    p.add_argument("--spacing", type=float, default=None,
                   help="mean vertex spacing (default: the input's median segment length)")
    p.add_argument("--dust", type=float, default=0.1, help="dust curves per fiber (default: 0.1)")
    p.add_argument("--dust-min", type=float, default=2.0,
                   help="dust lies at least this many yarn radii from the axis (default: 2)")
    p.add_argument("--dust-max", type=float, default=4.0,
                   help="and at most this many (default: 4)")
    p.add_argument("--drop", type=float, default=0.03, help="fraction of fibers lost (default: 0.03)")
    p.add_argument("--reverse", type=float, default=0.5,
                   help="fraction of curves reversed (default: 0.5)")
    p.add_argument("--min-vertices", type=int, default=3,
                   help="discard pieces with fewer vertices (default: 3)")
    p.add_argument("--keep-order", action="store_true", help="do not shuffle the curves")
    p.add_argument("--ply-centers-out", metavar="FILE", help="also write tracked ply-centre curves")
    p.add_argument("--params", metavar="PARAMS",
                   help="the yarn's parameters, needed for --ply-centers-out")
    p.add_argument("--center-noise", type=float, default=0.05,
                   help="ply-centre noise as a fraction of R_ply/2 (default: 0.05)")
    p.add_argument("--center-shorter-by", type=float, default=0.15,
                   help="ply-centre curves are this fraction shorter than the fibers (default: 0.15)")
    p.set_defaults(run=_run)
