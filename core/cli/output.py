"""Writing streamed geometry from a command: format choice, progress bar, the summary line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from core.curves import CurveStream

__all__ = ["write_geometry", "add_output_arguments"]

#: The curve format names (:data:`core.formats.FORMATS`, spelled out here so that building the
#: parser does not load numpy; a test checks that the two agree).
FORMAT_CHOICES = ("txt", "bcc", "obj", "ply", "mitsuba")

BAR_MIN_POINTS = 1_000_000  # show a progress bar on a terminal from this many vertices
BAR_ALWAYS_POINTS = 50_000_000  # and from this many even when stderr is not a terminal


def add_output_arguments(p: argparse.ArgumentParser, default_format: str) -> None:
    """``-o/--output``, ``--format`` and ``-q/--quiet`` of a command that writes curves."""
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="output file ('.gz' compresses), or - for standard output")
    p.add_argument("--format", choices=FORMAT_CHOICES,
                   help=f"curve format (default: from OUT's extension, else {default_format})")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary line")


def _with_progress(stream: CurveStream, desc: str) -> CurveStream:
    from tqdm import tqdm

    from core.curves import CurveStream

    def chunks() -> Iterator[np.ndarray]:
        with tqdm(total=stream.n_points, unit="vtx", unit_scale=True, file=sys.stderr,
                  desc=desc, leave=False) as bar:
            for block in stream.chunks():
                yield block
                bar.update(len(block))

    return CurveStream(stream.counts, chunks, stream.closed)


def write_geometry(args: argparse.Namespace, stream: CurveStream, *, ply: np.ndarray,
                   kind: np.ndarray, default_format: str, desc: str) -> tuple[str, int]:
    """Write ``stream`` where ``args.output`` says, in ``args.format``; returns (format, bytes).

    A progress bar goes to stderr for large outputs (always from
    :data:`BAR_ALWAYS_POINTS` vertices, on a terminal from :data:`BAR_MIN_POINTS`)
    unless ``args.quiet``. PLY files also carry each curve's ply and kind.
    """
    from core import formats

    to_stdout = args.output == "-"
    fmt = args.format or (None if to_stdout else formats.format_for_path(args.output)) or default_format
    n = stream.n_points
    if not args.quiet and (n >= BAR_ALWAYS_POINTS or (n >= BAR_MIN_POINTS and sys.stderr.isatty())):
        stream = _with_progress(stream, desc)
    opts = {"ply": ply, "kind": kind} if fmt == "ply" else {}
    written = formats.write_stream(sys.stdout.buffer if to_stdout else args.output, stream, fmt, **opts)
    return fmt, written
