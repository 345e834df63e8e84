"""Real Mitsuba renders of textiles with the fiber model, and the frustum culling that feeds them.

The textile is a small plain weave of cotton1: four warp and four weft yarns of
1.2 cm, crossing over and under (about 0.5 M fiber vertices). Renders are 48 x 36
pixels at 4 samples per pixel, a few seconds each.
"""

import colorsys
import io
import json

import matplotlib.image
import numpy as np
import pytest

from core.cli import main
from core.curves import Curves
from core.errors import ParameterError
from core.presets import load_preset
from core.render.camera import Camera
from core.render.cull import visible_fibers, visible_segments
from core.render.textile import TextileRenderOptions, render_curves, render_textile
from core.textile import make_textile

W, H, SPP = 48, 36, 4
BACKGROUND = "#15171b"
COTTON = load_preset("cotton1")
PITCH = 0.25      # cm between neighbouring yarns
SIDE = 1.2        # cm, each yarn's length


def weave(n: int = 4) -> Curves:
    """n warp yarns along x and n weft yarns along y, crossing over and under each other (cm)."""
    t = np.linspace(-SIDE / 2, SIDE / 2, 61)
    lines = []
    for i in range(n):
        c = (i - (n - 1) / 2) * PITCH
        lift = 0.03 * np.sin(np.pi * t / PITCH + np.pi * i)   # +-0.03 at the crossings
        lines.append(np.column_stack([t, np.full_like(t, c), lift]))
        lines.append(np.column_stack([np.full_like(t, c), t, -lift]))
    return Curves.from_list(lines)


@pytest.fixture(scope="module")
def textile():
    return make_textile(weave(), COTTON, spacing=0.01, seed=3)


def srgb8(image: np.ndarray) -> np.ndarray:
    """The 8-bit sRGB of a linear image, decoded from its PNG by matplotlib (not Mitsuba)."""
    from core.render import encode_png

    return np.rint(matplotlib.image.imread(io.BytesIO(encode_png(image)), format="png") * 255).astype(int)


def covered(rgb8: np.ndarray) -> np.ndarray:
    bg = np.array([int(BACKGROUND[i:i + 2], 16) for i in (1, 3, 5)])
    return np.abs(rgb8[..., :3] - bg).max(axis=-1) > 6


TOP = Camera(origin=(0.0, 0.0, 1.6), target=(0.0, 0.0, 0.0), fov=30)   # sees 0.86 cm across, inside the weave


def test_the_weave_fills_a_top_view_in_the_colour_asked_for(textile):
    red = "#b03020"
    view = render_textile([textile], width=W, height=H, spp=SPP, color=red, origin=TOP.origin,
                          target=TOP.target, fov=TOP.fov)
    assert np.isfinite(view.image).all()
    rgb8 = srgb8(view.image)
    # yarns of 0.05 cm (x2 with flyaways) every 0.25 cm both ways: well over a third of the pixels
    assert covered(rgb8).mean() > 0.35
    # the fibers' colour: the mean of the covered pixels has the hue asked for within 10 degrees (a
    # red, not an orange or a pink) and at least half its saturation (the white surface highlight of
    # the R lobe, and pixels the fibers cover only in part, dilute it)
    hue, sat, _ = colorsys.rgb_to_hsv(*(rgb8[covered(rgb8)].mean(axis=0) / 255))
    want_hue, want_sat, _ = colorsys.rgb_to_hsv(*(int(red[i:i + 2], 16) / 255 for i in (1, 3, 5)))
    assert abs((hue - want_hue + 0.5) % 1.0 - 0.5) * 360 < 10 and sat > 0.5 * want_sat
    assert 0 < view.vertices_in_view <= view.vertices_generated


def test_principled_stays_an_option(textile):
    kw = dict(width=W, height=H, spp=SPP, origin=TOP.origin, target=TOP.target)
    fiber = render_textile([textile], **kw).image
    principled = render_textile([textile], model="principled", **kw).image
    assert np.isfinite(principled).all() and covered(srgb8(principled)).mean() > 0.35
    assert np.abs(fiber - principled).mean() > 0.01   # a different material: a different picture


def test_each_yarn_of_a_textile_has_its_own_look():
    """Warp and weft as two parts, red and blue: both colours in the picture, each where its yarns are."""
    curves = weave()
    warp = make_textile(curves.select(np.arange(0, len(curves), 2)), COTTON, spacing=0.01, seed=3)
    weft = make_textile(curves.select(np.arange(1, len(curves), 2)), COTTON, spacing=0.01, seed=3)
    looks = [{"material": "cotton", "color": "#c02020"}, {"material": "cotton", "color": "#2040c0"}]
    kw = dict(width=W, height=H, spp=SPP, origin=TOP.origin, target=TOP.target, fov=TOP.fov)
    view = render_textile([warp, weft], looks=looks, **kw)
    assert np.isfinite(view.image).all()
    rgb8 = srgb8(view.image).astype(float)
    r, g, b = rgb8[..., 0], rgb8[..., 1], rgb8[..., 2]
    red = covered(rgb8.astype(int)) & (r > 1.5 * b) & (r > 1.5 * g)
    blue = covered(rgb8.astype(int)) & (b > 1.5 * r) & (b > g)
    # each yarn covers about half of what the weave covers: both colours on many pixels
    assert red.sum() > 0.08 * W * H and blue.sum() > 0.08 * W * H, (red.sum(), blue.sum())
    # and each where its yarns are: warp (red) along x at y = +-0.125 cm, weft (blue) along y at
    # x = +-0.125, +-0.375 cm; the view is 2 * 1.6 tan 15deg = 0.857 cm across W pixels
    cm = 2 * 1.6 * np.tan(np.radians(15)) / W
    rows, cols = np.indices((H, W))
    y, x = (H / 2 - 0.5 - rows) * cm, (cols - W / 2 + 0.5) * cm
    off_warp = np.abs(np.abs(y) - 0.125)                                # distance to the nearest warp axis
    off_weft = np.minimum(np.abs(np.abs(x) - 0.125), np.abs(np.abs(x) - 0.375))
    assert off_warp[red].mean() < 0.6 * off_warp[blue].mean()
    assert off_weft[blue].mean() < 0.6 * off_weft[red].mean()
    # not the first yarn's look for both; the same fibers in view
    one = render_textile([warp, weft], color="#c02020", **kw)
    assert np.abs(one.image - view.image).mean() > 0.01
    assert (view.vertices_in_view, view.fibers_in_view) == (one.vertices_in_view, one.fibers_in_view)


def test_looks_are_one_per_part(textile):
    with pytest.raises(ParameterError, match="one per part"):
        render_textile([textile], width=W, height=H, spp=1, looks=[{"material": "cotton"}] * 2)


CORNER = Camera(origin=(0.35, 0.3, 0.5), target=(0.3, 0.25, 0.0), up=(0.0, 1.0, 0.0), fov=20)


def test_a_region_is_the_render_of_its_fibers_alone(textile):
    """Culling first (curves, then fiber ranges) gives exactly the segments in view of all the fibers."""
    opts = TextileRenderOptions.of({"width": W, "height": H, "spp": SPP, "origin": CORNER.origin,
                                    "target": CORNER.target, "fov": CORNER.fov})
    culled = visible_fibers(textile, CORNER, W, H, opts.radius)
    # every fiber of the textile, generated in full, then the segment test alone
    everything = [textile.curve_points(c, 0, textile.yarn_plan(c).n_points) for c in range(len(textile))]
    plans = [textile.yarn_plan(c) for c in range(len(textile))]
    pts, offs = [], [np.zeros(1, np.int64)]
    total = 0
    for plan, points in zip(plans, everything):
        p, o = visible_segments(points, plan.offsets, CORNER, W, H, opts.radius)
        pts.append(p)
        offs.append(o[1:] + total)
        total += len(p)
    alone = Curves(np.concatenate(pts), np.concatenate(offs))
    n_all = sum(len(p) for p in everything)
    assert 0 < culled.vertices < n_all / 5          # a corner: a small part of the weave
    assert culled.vertices_generated < n_all / 2    # found without generating most of it
    np.testing.assert_array_equal(culled.curves.offsets, alone.offsets)
    np.testing.assert_array_equal(culled.curves.points, alone.points)
    # and so the pictures are the same (same geometry, variant and sampler seed) up to float rounding:
    # Mitsuba's render threads add overlapping pixel blocks to the film in whichever order they finish
    a = render_textile([textile], variant="scalar_rgb", **opts.model_dump(exclude={"length"})).image
    b = render_curves(alone, CORNER, opts, variant="scalar_rgb")
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
    assert covered(srgb8(a)).mean() > 0.05


def test_a_view_away_from_the_textile_generates_nothing(textile):
    away = Camera(origin=(5.0, 5.0, 1.0), target=(5.0, 5.0, 0.0))
    culled = visible_fibers(textile, away, W, H, 7.5e-4)
    assert (culled.vertices, culled.yarns_in_view, culled.vertices_generated) == (0, 0, 0)
    image = render_textile([textile], width=W, height=H, spp=1, origin=away.origin, target=away.target).image
    assert not covered(srgb8(image)).any()


def test_the_default_camera_is_a_close_up_of_the_front(textile):
    view = render_textile([textile], width=W, height=H, spp=SPP)
    c = view.camera
    assert c.target[2] == pytest.approx(0.03, abs=0.005)      # a vertex at the top of the weave
    assert c.origin[:2] == c.target[:2] and c.origin[2] > c.target[2]
    assert covered(srgb8(view.image)).mean() > 0.3


@pytest.mark.parametrize("options, message", [
    ({"origin": (0, 0, 1)}, "give both"),
    ({"origin": "1,2", "target": (0, 0, 0)}, "three"),
    ({"origin": (0, 0, 1), "target": (0, 0, 1)}, "must differ"),
    ({"origin": (0, 0, 1), "target": (0, 0, 0), "up": (0, 0, 1)}, "parallel"),
    ({"fov": 200}, "fov"),
    ({"material": "wool"}, "material"),
    ({"model": "velvet"}, "model"),
    ({"length": 1.0}, "length"),
])
def test_bad_camera_or_material_is_a_parameter_error(textile, options, message):
    with pytest.raises(ParameterError, match=message):
        render_textile([textile], width=W, height=H, spp=1, **options)


def test_cli_renders_a_textile(tmp_path, capsys):
    from core.formats import write_curves

    curves = tmp_path / "weave.obj"
    write_curves(str(curves), weave(), "obj")
    out = tmp_path / "weave.png"
    assert main(["render", "--textile", str(curves), "cotton1", "-o", str(out), "--width", str(W),
                 "--height", str(H), "--spp", str(SPP), "--color", "#2040c0", "--camera", "0,0,1.6",
                 "--look-at", "0,0,0"]) == 0
    rgb8 = np.rint(matplotlib.image.imread(out, format="png") * 255).astype(int)
    assert rgb8.shape[:2] == (H, W) and covered(rgb8).mean() > 0.35
    blue = rgb8[covered(rgb8)].mean(axis=0)
    assert blue[2] > 1.5 * blue[0]
    err = capsys.readouterr().err
    assert "vertices" in err and "in view" in err and "fiber cotton" in err


def test_cli_renders_each_yarn_of_a_textile_in_its_colour(tmp_path):
    # the weave's odd curves (the weft) silk in red, the others cotton1 in blue: both colours are in
    # view, each on about the half of the fibers in view its curves make (measured 0.38 and 0.39; the
    # rest highlights and shadow at 4 samples a pixel)
    from core.formats import write_curves

    curves = tmp_path / "weave.obj"
    write_curves(str(curves), weave(), "obj")
    odd = {str(i): "silk" for i in range(1, len(weave()), 2)}
    out = tmp_path / "weave.png"
    assert main(["render", "--textile", str(curves), "cotton1", "--yarn", "silk=silk1", "--curve-yarns",
                 json.dumps(odd), "--color", "#2040c0", "--yarn-color", "silk=#c02020", "-o", str(out),
                 "--width", str(W), "--height", str(H), "--spp", str(SPP), "--camera", "0,0,1.6",
                 "--look-at", "0,0,0", "-q"]) == 0
    rgb8 = np.rint(matplotlib.image.imread(out, format="png") * 255).astype(int)
    fibers = rgb8[covered(rgb8)]
    red = np.mean(fibers[:, 0] > 1.5 * fibers[:, 2])
    blue = np.mean(fibers[:, 2] > 1.5 * fibers[:, 0])
    assert red > 0.2 and blue > 0.2 and 0.5 < red / blue < 2.0


@pytest.mark.parametrize("argv, message", [
    (["cotton1", "--camera", "0,0,1"], "--camera is an option of textile renders"),
    (["--textile", "CURVES", "cotton1", "silk1"], "one PARAMS and its --yarn's, got 2"),
    (["--textile", "CURVES", "cotton1", "--yarn", "silk"], "NAME=PARAMS"),
    (["--textile", "CURVES", "cotton1", "--yarn-color", "silk=#ff0000"], "no yarn 'silk'"),
    (["--textile", "CURVES", "cotton1", "--curve-yarns", '{"0": "silk"}'], "no yarn 'silk'"),
    (["cotton1", "--yarn", "silk=silk1"], "--yarn is an option of textile renders"),
    (["--textile", "CURVES", "cotton1", "--camera", "0,0,1"], "give both"),
    (["--textile", "CURVES", "cotton1", "--length", "1"], "--length"),
])
def test_cli_textile_errors_are_one_line(tmp_path, capsys, argv, message):
    from core.formats import write_curves

    curves = tmp_path / "weave.obj"
    write_curves(str(curves), weave(2), "obj")
    argv = [str(curves) if a == "CURVES" else a for a in argv]
    assert main(["render", *argv, "-o", str(tmp_path / "x.png"), "--width", "16", "--height", "16",
                 "--spp", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("yarnfit render: error: ") and message in err and err.count("\n") == 1


def test_a_view_of_too_many_vertices_is_refused_while_culling(textile):
    with pytest.raises(ParameterError, match="more than 1000 fiber vertices"):
        visible_fibers(textile, TOP, W, H, 7.5e-4, max_vertices=1000)
