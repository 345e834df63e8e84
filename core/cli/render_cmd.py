"""``yarnfit render``: a Mitsuba 3 preview picture (PNG) of one yarn, or of several stacked."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from core.cli.textile_yarns import curve_yarns, textile_yarns, yarn_colors
from core.errors import ParameterError

__all__ = ["register", "run_render"]


def _common_options(args: argparse.Namespace) -> dict:
    names = ("seed", "width", "height", "spp", "color", "background", "model", "material")
    return {k: getattr(args, k) for k in names if getattr(args, k) is not None}


def _write(png: bytes, output: str) -> None:
    if output == "-":
        sys.stdout.buffer.write(png)
    else:
        with open(output, "wb") as fh:
            fh.write(png)


def run_render(args: argparse.Namespace) -> int:
    """``yarnfit render``: render the preview picture of one or more yarns, or a view of a textile.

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
    from core.render.material import material_for
    from core.render.preview import PreviewOptions, encode_png, render_image, stack_images
    from core.render.variant import choose_variant

    if args.output != "-" and not Path(args.output).resolve().parent.is_dir():
        raise ParameterError(f"-o {args.output}: the folder does not exist")
    if args.textile is not None:
        return _run_textile(args)
    for flag in ("camera", "look_at", "fov", "up", "scale", "yarn", "curve_yarns", "yarn_color"):
        if getattr(args, flag) is not None:
            raise ParameterError(f"--{flag.replace('_', '-')} is an option of textile renders "
                                 "(--textile CURVES)")
    options = _common_options(args)
    if args.length is not None:
        options["length"] = args.length
    opts = PreviewOptions.of(options)
    yarns = [load_params(spec)[0] for spec in args.params]
    variant = choose_variant((args.variant,)) if args.variant else choose_variant()
    start = time.perf_counter()
    images = [render_image(params, variant=variant, **{"material": material_for(spec), **options})
              for spec, params in zip(args.params, yarns)]
    png = encode_png(stack_images(images, background=opts.background) if len(images) > 1 else images[0])
    seconds = time.perf_counter() - start
    _write(png, args.output)
    if args.output != "-" and not args.quiet:
        print(f"{args.output}: {len(images)} x {opts.width}x{opts.height}, {opts.spp} spp, {opts.model}, "
              f"{variant}, {seconds:.1f} s", file=sys.stderr)
    return 0


def _run_textile(args: argparse.Namespace) -> int:
    """``yarnfit render --textile CURVES PARAMS``: the view of a textile, each yarn in its own look.

    The yarns are PARAMS and every ``--yarn NAME=PARAMS``, mapped to curves by ``--curve-yarns``
    as ``yarnfit textile`` maps them; each yarn's fiber class is read from its PARAMS' name and its
    colour is its ``--yarn-color``, else ``--color``, else the class's.
    """
    import numpy as np

    from core.render.material import material_for
    from core.render.preview import encode_png
    from core.render.textile import PartLook, TextileRenderOptions, render_textile
    from core.render.variant import choose_variant
    from core.textile import load_centre_curves, make_textile
    from core.textile.yarns import RunMap

    if len(args.params) != 1:
        raise ParameterError(f"--textile renders the yarns of one PARAMS and its --yarn's, got "
                             f"{len(args.params)} PARAMS")
    if args.length is not None:
        raise ParameterError("--length is an option of yarn previews; a textile shows its own yarns")
    params, sources, default_id = textile_yarns(args.params[0], args.yarn)
    colors = yarn_colors(args.yarn_color, params)
    options = {"material": material_for(args.params[0]), **_common_options(args)}
    options.update({k: v for k, v in (("origin", args.camera), ("target", args.look_at), ("fov", args.fov),
                                      ("up", args.up)) if v is not None})
    opts = TextileRenderOptions.of(options)
    variant = choose_variant((args.variant,)) if args.variant else choose_variant()
    start = time.perf_counter()
    curves = load_centre_curves(args.textile, args.spacing)
    runs = RunMap.of(curve_yarns(len(curves), default_id, args.curve_yarns, params)).runs()
    scale = args.scale if args.scale is not None else 1.0
    textiles = [make_textile(curves.select(np.arange(a, b)), params[y], spacing=args.spacing, seed=opts.seed,
                             scale=scale) for a, b, y in runs]
    looks = {y: PartLook(material=material_for(sources[y]), color=colors.get(y, args.color)) for y in params}
    view = render_textile(textiles, variant=variant, looks=[looks[y] for _, _, y in runs], **options)
    _write(encode_png(view.image), args.output)
    seconds = time.perf_counter() - start
    if args.output != "-" and not args.quiet:
        c = view.camera
        print(f"{args.output}: {opts.width}x{opts.height}, {opts.spp} spp, {opts.model} {opts.material}, "
              f"{variant}, {seconds:.1f} s; camera {','.join(f'{v:.4g}' for v in c.origin)} looking at "
              f"{','.join(f'{v:.4g}' for v in c.target)}, fov {c.fov:g}; {view.vertices_in_view} vertices "
              f"and {view.fibers_in_view} fiber pieces in view, from {view.yarns_in_view} yarns",
              file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` command to the parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``yarnfit``.
    """
    p = sub.add_parser(
        "render", help="render a yarn or a textile with Mitsuba 3",
        description="Generate a straight piece of the yarn PARAMS (centred, along the image's width) "
                    "and render it with Mitsuba 3 to an 8-bit sRGB PNG: fibers as curves with the hair "
                    "BSDF of Chiang et al. 2016 (or --model principled), a key light, a rim light and a "
                    "dim environment. With several PARAMS the pictures are stacked top to bottom, all at "
                    "the scale the length sets unless a yarn is too thick for the height (its view then "
                    "widens). With --textile CURVES, the yarn centre curves are populated with PARAMS "
                    "and the fibers in the camera's view rendered (default camera: a close-up of the "
                    "middle of the front, looking down -z). The variant is the first of llvm_ad_rgb, "
                    "scalar_rgb that renders correctly here (checked in a child process), unless "
                    "--variant or YARNFIT_MITSUBA_VARIANT names one.")
    p.add_argument("params", metavar="PARAMS", nargs="+",
                   help="a preset name (see 'yarnfit presets'), a JSON parameter file or an "
                        "authors' parameter file")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="PNG file to write, or - for stdout")
    p.add_argument("--length", type=float, metavar="L", help="length of the yarn shown, cm (default: 1)")
    p.add_argument("--seed", type=int, metavar="S", help="generator seed (default: 0)")
    p.add_argument("--width", type=int, metavar="W",
                   help="image width in pixels (default: 512)")
    p.add_argument("--height", type=int, metavar="H",
                   help="image height in pixels, per yarn (default: 256; textile: 384)")
    p.add_argument("--spp", type=int, metavar="N", help="samples per pixel (default: 32)")
    p.add_argument("--color", metavar="#RRGGBB", help="fiber colour, sRGB (default: the material's)")
    p.add_argument("--background", metavar="#RRGGBB", help="background colour, sRGB (default: #15171b)")
    p.add_argument("--model", metavar="M", help="fiber scattering model: fiber (default) or principled")
    p.add_argument("--material", metavar="NAME",
                   help="fiber material: cotton, rayon, silk or polyester (default: from the PARAMS name, "
                        "e.g. silk1 -> silk; else cotton)")
    p.add_argument("--textile", metavar="CURVES",
                   help="render a textile: yarn centre curves (BCC, OBJ, txt) populated with PARAMS")
    p.add_argument("--yarn", action="append", metavar="NAME=PARAMS",
                   help="textile: a yarn of it (a preset or parameter file), mapped to curves with "
                        "--curve-yarns; repeat for several (as yarnfit textile)")
    p.add_argument("--curve-yarns", metavar="MAP",
                   help='textile: which curves have which yarn, a JSON object curve index -> yarn name '
                        "or a file of one; the other curves have PARAMS")
    p.add_argument("--yarn-color", action="append", metavar="NAME=#RRGGBB",
                   help="textile: one yarn's fiber colour, sRGB (repeat; default: --color)")
    p.add_argument("--scale", type=float, metavar="X", help="textile: cross-section scale (default: 1)")
    p.add_argument("--spacing", type=float, default=0.01, metavar="D",
                   help="textile: fiber vertex spacing, cm (default: 0.01)")
    p.add_argument("--camera", metavar="X,Y,Z", help="textile: camera position, cm (with --look-at)")
    p.add_argument("--look-at", metavar="X,Y,Z", help="textile: the point the camera looks at, cm")
    p.add_argument("--up", metavar="X,Y,Z", help="textile: the camera's up direction (default: 0,1,0)")
    p.add_argument("--fov", type=float, metavar="DEG", help="textile: field of view across the width "
                                                            "(default: 30)")
    p.add_argument("--variant", metavar="V", help="Mitsuba variant, e.g. scalar_rgb or llvm_ad_rgb")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    p.set_defaults(run=run_render)
