"""Writing geometry from a command: format choice, progress bar, the summary line."""

from __future__ import annotations

import argparse
import sys

__all__ = ["write_geometry", "add_output_arguments", "default_yarn_id", "output_format", "FORMAT_CHOICES"]

#: The curve format names (:data:`core.formats.FORMATS`, spelled out here so that building the
#: parser does not load numpy; a test checks that the two agree).
FORMAT_CHOICES = ("txt", "bcc", "obj", "ply", "mitsuba")

BAR_MIN_POINTS = 1_000_000  # show a progress bar on a terminal from this many vertices
BAR_ALWAYS_POINTS = 50_000_000  # and from this many even when stderr is not a terminal


def add_output_arguments(p: argparse.ArgumentParser, default_format: str) -> None:
    """``-o/--output``, ``--format``, ``--yarn-id`` and ``-q/--quiet`` of a command that writes curves.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    default_format : str
        The format named in ``--format``'s help.
    """
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="output file ('.gz' compresses), or - for standard output")
    p.add_argument("--format", metavar="FMT",
                   help=f"txt, bcc, obj, ply, mitsuba, usd (OpenUSD BasisCurves, .usdc) or usda (the "
                        f"same as text) (default: from OUT's extension, else {default_format})")
    p.add_argument("--yarn-id", metavar="ID",
                   help="the yarn id USD files give every fiber (default: the preset's name or the "
                        "parameter file's stem)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary line")


def default_yarn_id(args: argparse.Namespace) -> str:
    """``--yarn-id``, else the name of PARAMS (a preset name, or a file's name without extension).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    str
        The yarn id.
    """
    from pathlib import Path

    return args.yarn_id or Path(args.params).name.split(".")[0]


def output_format(args: argparse.Namespace, default_format: str) -> str:
    """``--format``, else the format OUT's extension names, else ``default_format``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    default_format : str
        The command's default.

    Returns
    -------
    str
        The format.

    Raises
    ------
    ParameterError
        For an unknown ``--format``.
    """
    from core.errors import ParameterError
    from core.export import FORMATS, format_for_path

    if args.format is not None and args.format not in FORMATS:
        raise ParameterError(f"--format: unknown format {args.format!r} (known: {', '.join(FORMATS)})")
    return args.format or (None if args.output == "-" else format_for_path(args.output)) or default_format


def write_geometry(args: argparse.Namespace, file, desc: str, writer=None) -> int:
    """Write ``file`` where ``args.output`` says.

    A progress bar goes to stderr for large outputs (always from
    :data:`BAR_ALWAYS_POINTS` vertices, on a terminal from
    :data:`BAR_MIN_POINTS`) unless ``args.quiet``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``output``, ``quiet``).
    file : GeometryFile
        The file (:func:`core.export.export`).
    desc : str
        The progress bar's label.
    writer : callable(dest, progress), optional
        Writes the file; default ``file.write``.

    Returns
    -------
    int
        The bytes written.
    """
    n = file.n_points
    dest = sys.stdout.buffer if args.output == "-" else args.output
    writer = writer or file.write
    if args.quiet or not (n >= BAR_ALWAYS_POINTS or (n >= BAR_MIN_POINTS and sys.stderr.isatty())):
        return writer(dest, None)
    from tqdm import tqdm

    with tqdm(total=n, unit="vtx", unit_scale=True, file=sys.stderr, desc=desc, leave=False) as bar:
        return writer(dest, bar.update)
