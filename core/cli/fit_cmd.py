"""``yarnfit fit``: fit the procedural yarn model to measured fiber curves (Secs. 4-5)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from core.errors import FitError, FormatError

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``fit`` command to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser("fit", help="fit model parameters to measured fibers",
                       description="Fit every parameter of the procedural yarn model to measured "
                                   "fiber curves (any curve format yarnfit reads). Several FIBERS "
                                   "files are samples of one yarn and are pooled.")
    p.add_argument("fibers", metavar="FIBERS", nargs="+", help="fiber curve file(s)")
    p.add_argument("--ply-centers", metavar="FILE", nargs="+", default=None,
                   help="tracked ply-centre curves, one file per FIBERS file (optional)")
    p.add_argument("--plies", type=int, default=None, metavar="K",
                   help="number of plies (estimated from the fibers when omitted)")
    p.add_argument("-o", "--output", required=True, metavar="PARAMS", help="fitted parameter file")
    p.add_argument("--params-format", choices=("json", "authors"), default="json",
                   help="format of PARAMS (default: json)")
    p.add_argument("--report", metavar="REPORT.json", default=None, help="write the fit report")
    p.add_argument("--plots", metavar="DIR", default=None, help="write PNG plots of the report")
    p.add_argument("--intervals", action="store_true",
                   help="a 90 %% interval for every parameter, in the report (about twice the fit's time)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary line")
    p.set_defaults(run=_run)


def _read(path: str):
    from core.formats import read_curves

    if not Path(path).is_file():
        raise FormatError(f"{path}: no such file")
    return read_curves(path)


def _progress_bar(enabled: bool, intervals: bool):
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    from core.fit import STAGES

    stages = STAGES + (("intervals",) if intervals else ())
    bar = tqdm(total=len(stages), file=sys.stderr, unit="stage", leave=False,
               bar_format="{desc:<10} {bar} {n:.2f}/{total} stages [{elapsed}]")
    done = {s: 0.0 for s in stages}

    def update(stage: str, fraction: float) -> None:
        done[stage] = max(done.get(stage, 0.0), fraction)
        bar.set_description_str(stage)
        bar.n = sum(done.values())
        bar.refresh()

    return update, bar.close


def _run(args: argparse.Namespace) -> int:
    from core.fit import FitOptions, MeasuredSample, fit_yarn
    from core.formats.authors_params import AuthorsFile, format_authors_params
    from core.model import Sample

    if args.ply_centers is not None and len(args.ply_centers) != len(args.fibers):
        raise FitError(f"{len(args.ply_centers)} --ply-centers files were given for "
                       f"{len(args.fibers)} FIBERS files; give one per sample")
    if args.plies is not None and not 2 <= args.plies <= 16:
        raise FitError(f"--plies must be between 2 and 16, got {args.plies}")
    samples = []
    for i, path in enumerate(args.fibers):
        centers = _read(args.ply_centers[i]) if args.ply_centers else None
        samples.append(MeasuredSample(_read(path), centers))
    progress, close = _progress_bar(not (args.no_progress or args.quiet), args.intervals)
    try:
        result = fit_yarn(samples, FitOptions(plies=args.plies, intervals=args.intervals), progress)
    finally:
        close()
    out = Path(args.output)
    if args.params_format == "json":
        out.write_text(result.params.to_json() + "\n")
    else:
        length = max(a["length"] for a in result.report["axis"])
        out.write_text(format_authors_params(AuthorsFile.for_params(result.params, Sample(length=length))))
    if args.report:
        Path(args.report).write_text(json.dumps({"params": result.params.model_dump(),
                                                 "timings": result.timings, **result.report}) + "\n")
    if args.plots:
        from core.fit.report import write_plots

        write_plots(result.report, args.plots)
    if args.quiet:
        return 0
    total = sum(result.timings.values())
    spread = result.report["density"]["distribution_spread_ks"]
    print(f"fitted {result.params.plies} plies x {result.params.fibers_per_ply} fibers in {total:.1f} s "
          f"-> {out} (radial distribution open to KS {spread:.2f})", file=sys.stderr)
    for warning in result.report.get("warnings", []):
        print(f"yarnfit fit: warning: {warning}", file=sys.stderr)
    return 0
