"""``yarnfit render``: a Mitsuba 3 preview picture (PNG) of one yarn, or of several stacked."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from core.errors import ParameterError

__all__ = ["register", "run_render"]


def run_render(args: argparse.Namespace) -> int:
    """``yarnfit render``: render the preview picture of one or more yarns.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status, 0.
    """
    from core.params_io import load_params
    from core.render.preview import PreviewOptions, encode_png, render_image, stack_images
    from core.render.variant import choose_variant

    options = {k: v for k, v in (("length", args.length), ("seed", args.seed), ("width", args.width),
                                 ("height", args.height), ("spp", args.spp), ("color", args.color),
                                 ("background", args.background)) if v is not None}
    opts = PreviewOptions.of(options)
    yarns = [load_params(spec)[0] for spec in args.params]
    if args.output != "-" and not Path(args.output).resolve().parent.is_dir():
        raise ParameterError(f"-o {args.output}: the folder does not exist")
    variant = choose_variant((args.variant,)) if args.variant else choose_variant()
    start = time.perf_counter()
    images = [render_image(params, variant=variant, **options) for params in yarns]
    png = encode_png(stack_images(images, background=opts.background) if len(images) > 1 else images[0])
    seconds = time.perf_counter() - start
    if args.output == "-":
        sys.stdout.buffer.write(png)
    else:
        with open(args.output, "wb") as fh:
            fh.write(png)
        if not args.quiet:
            print(f"{args.output}: {len(images)} x {opts.width}x{opts.height}, {opts.spp} spp, {variant}, "
                  f"{seconds:.1f} s", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` command to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser(
        "render", help="render a preview picture of a yarn with Mitsuba 3",
        description="Generate a straight piece of the yarn PARAMS (centred, along the image's width) "
                    "and render it with Mitsuba 3 to an 8-bit sRGB PNG: fibers as curves with a "
                    "principled fiber material, a key light, a rim light and a dim environment. With "
                    "several PARAMS the pictures are stacked top to bottom, all at the scale the "
                    "length sets unless a yarn is too thick for the height (its view then widens). "
                    "The variant "
                    "is the first of llvm_ad_rgb, scalar_rgb that renders correctly here (checked in "
                    "a child process), unless --variant or YARNFIT_MITSUBA_VARIANT names one.")
    p.add_argument("params", metavar="PARAMS", nargs="+",
                   help="a preset name (see 'yarnfit presets'), a JSON parameter file or an "
                        "authors' parameter file")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="PNG file to write, or - for stdout")
    p.add_argument("--length", type=float, metavar="L", help="length of the yarn shown, cm (default: 1)")
    p.add_argument("--seed", type=int, metavar="S", help="generator seed (default: 0)")
    p.add_argument("--width", type=int, metavar="W", help="image width in pixels (default: 512)")
    p.add_argument("--height", type=int, metavar="H",
                   help="image height in pixels, per yarn (default: 256)")
    p.add_argument("--spp", type=int, metavar="N", help="samples per pixel (default: 32)")
    p.add_argument("--color", metavar="#RRGGBB", help="fiber colour, sRGB (default: #e8dcc8)")
    p.add_argument("--background", metavar="#RRGGBB", help="background colour, sRGB (default: #15171b)")
    p.add_argument("--variant", metavar="V", help="Mitsuba variant, e.g. scalar_rgb or llvm_ad_rgb")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    p.set_defaults(run=run_render)
