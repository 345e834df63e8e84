"""Centre curves: arc length, uniform resampling, refusal of degenerate input."""

import numpy as np
import pytest

from core.curves import Curves
from core.errors import FormatError, ParameterError
from core.formats import encode_curves, read_curves
from core.textile.curves import (
    LENGTH_BOUND_MARGIN,
    centre_curves,
    length_lower_bounds,
    load_centre_curves,
    read_control_curves,
    resample,
)

from .conftest import DATA


def _circle(m=400, r=2.0):
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    return np.c_[r * np.cos(t), r * np.sin(t), 0 * t]


def test_lengths_of_open_and_closed_polylines():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    cc = centre_curves(Curves.from_list([square, square]), closed=[False, True])
    assert cc.lengths.tolist() == [3.0, 4.0]
    assert cc.cumulative.tolist() == [0, 1, 2, 3] * 2
    # a 400-gon inscribed in a circle of radius 2: 2 n r sin(pi / n)
    c = centre_curves(Curves.from_list([_circle()], closed=[True]))
    assert c.lengths[0] == pytest.approx(2 * 400 * 2 * np.sin(np.pi / 400), rel=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_resampling_is_uniform_in_arc_length(closed):
    pts = _circle(37) * np.array([1.0, 0.5, 1.0])   # an ellipse: uneven input spacing
    cc = centre_curves(Curves.from_list([pts], closed=[closed]))
    p, cum, length, _ = cc.curve(0)
    out = resample(p, cum, length, closed, 0.05)
    m = len(out) - 1
    assert length / m <= 0.05 < length / (m - 1)
    assert np.allclose(out[0], p[0]) and np.allclose(out[-1], p[0] if closed else p[-1])
    # every resampled point lies on the input polyline at arc length j L / M: its distance to
    # the previous one never exceeds the step, and equals it on straight stretches
    step = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert np.all(step <= length / m + 1e-12)
    assert np.median(step) == pytest.approx(length / m, rel=1e-9)


def test_glove_and_knittube_load_as_closed_polylines():
    glove = load_centre_curves(DATA / "glove.bcc", 0.05)
    knit = load_centre_curves(DATA / "knittubeinit.bcc", 0.05)
    assert len(glove) == 70 and len(knit) == 39
    assert glove.is_closed().all() and knit.is_closed().all()
    # the evaluated loops are longer than nothing and shorter than their control polygons allow:
    # Catmull-Rom passes through the control points, so its length is at least the polygon's
    control = centre_curves(read_curves(DATA / "glove.bcc"))
    lengths = centre_curves(glove).lengths
    assert np.all(lengths >= control.lengths * (1 - 1e-9))
    assert np.all(lengths <= control.lengths * 1.05)


def _bcc(curves: Curves, curve_type: str) -> bytes:
    from core.formats.bcc import BccEncoder

    enc = BccEncoder(curves.counts, curves.is_closed(), curve_type=curve_type)
    return enc.header() + enc.body(curves.points) + b"".join(enc.footer())


@pytest.mark.parametrize("curve_type", ["PL", "C0", "BS"])
def test_length_lower_bounds_never_exceed_the_evaluated_lengths(curve_type):
    rng = np.random.default_rng(4)
    wiggly = [np.cumsum(rng.normal(size=(n, 3)), axis=0) for n in (4, 5, 9, 30)]
    curves = Curves.from_list([*wiggly, *wiggly[1:]], closed=[False] * 4 + [True] * 3)
    data = _bcc(curves, curve_type)
    control, read_type = read_control_curves(data)
    bound = length_lower_bounds(control, read_type)
    assert read_type == curve_type and bound.shape == (7,) and np.all(bound > 0)
    for spacing in (10.0, 0.5, 0.05, 0.001):
        lengths = centre_curves(load_centre_curves(data, spacing)).lengths
        assert np.all(bound <= lengths), spacing
    if curve_type == "PL":  # exact for polylines, but for the margin
        assert bound == pytest.approx(centre_curves(control).lengths * (1 - LENGTH_BOUND_MARGIN), rel=1e-12)
    else:  # a spline is longer than its segment ends' polygon: the bound is below, and close
        assert np.all(bound >= 0.5 * lengths)


def test_length_lower_bounds_of_the_glove():
    control, curve_type = read_control_curves(DATA / "glove.bcc")
    bound = length_lower_bounds(control, curve_type)
    lengths = centre_curves(load_centre_curves(DATA / "glove.bcc", 0.01)).lengths
    assert np.all(bound <= lengths) and np.all(bound >= 0.95 * lengths)  # measured: 0.974 .. 0.986


@pytest.mark.parametrize("pts, closed, message", [
    ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], False, "zero length"),
    ([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]], False, "repeats point 1 at 2"),
    ([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]], False, "non-finite coordinate at vertex 2"),
    ([[0, 0, 0]], False, "1 point"),
    ([[0, 0, 0], [1, 0, 0]], True, "closed curves need 3"),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0]], True, "repeats its first point"),
])
def test_degenerate_curves_are_refused(pts, closed, message):
    good = [[0, 0, 0], [1, 0, 0], [1, 1, 0]]
    curves = Curves.from_list([good, pts])
    with pytest.raises(FormatError, match=f"curve 1 .*{message}|curve 1 {message}"):
        centre_curves(curves, closed=[False, closed])


def test_no_curves_is_refused():
    with pytest.raises(FormatError, match="no curves"):
        centre_curves(Curves(np.empty((0, 3)), np.zeros(1, np.int64)))


def test_a_bcc_with_a_repeated_control_point_is_refused_by_control_point():
    pts = _circle(12)
    pts = np.insert(pts, 5, pts[5], axis=0)
    data = encode_curves(Curves.from_list([pts], closed=[True]), "bcc", curve_type="C0")
    with pytest.raises(FormatError, match="curve 0 repeats point 5 at 6"):
        load_centre_curves(data, 0.01)
    with pytest.raises(ParameterError, match="spacing must be positive"):
        load_centre_curves(data, 0.0)
