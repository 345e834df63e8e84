"""A bent yarn's centreline and the yarn straightened along it; the axis of a sample shorter than wide."""

import numpy as np
import pytest

from core.curves import Curves
from core.errors import FitError
from core.fit.axis import fiber_direction, fit_axis, to_axis_frame
from core.fit.centreline import fit_centreline, straighten
from core.fit.degrade import bend, tilt


def helix_yarn(length: float, plies: int = 3, fibers: int = 40, seed: int = 0, centre: float = 0.03,
               pitch: float = 0.4) -> Curves:
    """Fibers of ``plies`` plies of ``fibers`` each, wound about the z axis (ply centres at
    ``centre`` cm, ply pitch ``pitch`` cm, fibers at random places within 0.025 cm of their ply
    centre)."""
    rng = np.random.default_rng(seed)
    z = np.arange(-0.5 * length, 0.5 * length, 0.005)
    out = []
    for ply in range(plies):
        for _ in range(fibers):
            r, a = 0.025 * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
            turn = 2 * np.pi * z / pitch + 2 * np.pi * ply / plies
            c = centre * np.exp(1j * turn) + r * np.exp(1j * (a - 2 * np.pi * z / 0.5))
            out.append(np.column_stack([c.real, c.imag, z]))
    return Curves.from_list(out)


def test_a_bent_yarn_is_found_bent_and_straightened_back():
    yarn = helix_yarn(2.0)
    bent = bend(yarn, 12.0, azimuth=0.7)
    axis = fit_axis(bent)
    frame = to_axis_frame(bent, axis)
    line = fit_centreline(frame, axis.length)
    assert line is not None
    # the arc's radius from a cubic through 48 slab centroids of 120 fibers: within 10 %
    assert line.radius == pytest.approx(12.0, rel=0.1)
    back = straighten(frame, line)
    # straightened, every fiber is back at its distance from the axis, to a few micrometres
    # (the centroids' scatter: 120 random fiber places), where about the chord it was off by up to
    # the arc's sagitta, 0.042 cm
    r_true = np.hypot(yarn.points[:, 0], yarn.points[:, 1])
    r_chord = np.hypot(frame.points[:, 0], frame.points[:, 1])
    r_back = np.hypot(back.points[:, 0], back.points[:, 1])
    assert np.abs(r_chord - r_true).max() > 0.02
    assert np.sqrt(np.mean((r_back - r_true) ** 2)) < 5e-4
    # and lengths along the axis are arc lengths: the sample keeps its 2 cm
    assert np.ptp(back.points[:, 2]) == pytest.approx(np.ptp(yarn.points[:, 2]), rel=2e-3)


def test_a_straight_yarn_has_no_centreline():
    yarn = tilt(helix_yarn(2.0, seed=1), 3.0, 1.0)
    axis = fit_axis(yarn)
    assert fit_centreline(to_axis_frame(yarn, axis), axis.length) is None


def test_a_sample_shorter_than_wide_takes_its_axis_from_the_fibers():
    # 0.12 cm of a yarn 0.11 cm across: the point cloud is not elongated, the fibers are
    yarn = tilt(helix_yarn(0.12, seed=2), 20.0, 0.4)
    pts = yarn.points - yarn.points.mean(axis=0)
    evals = np.linalg.eigvalsh(pts.T @ pts)
    assert evals[-1] < 4 * evals[-2]
    d = fiber_direction(yarn)
    unit_z = Curves(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([0, 2]))
    axis_dir = tilt(unit_z, 20.0, 0.4).points[1]
    assert abs(d @ axis_dir) > np.cos(np.radians(2.0))
    assert fit_axis(yarn).tilt == pytest.approx(np.radians(20.0), abs=np.radians(2.0))


def test_steeply_wound_plies_give_the_axis_from_the_fibers():
    """Five plies 0.06 cm off the axis turning every 0.3 cm (family yarn 93 is alike: its ply centres
    at 0.061 cm turn every 0.36 cm) run at about 50 degrees to it: along the axis the direction
    tensor is no longer twice either direction across it, but the two across are alike and the
    axis stands apart from them (before, such a 0.5 cm sample was refused)."""
    yarn = tilt(helix_yarn(0.3, plies=5, seed=4, centre=0.06, pitch=0.3), 10.0, 1.2)
    seg = yarn.segment_ids()
    d = (yarn.points[2:] - yarn.points[:-2])[seg[2:] == seg[:-2]]
    w = d / np.sqrt(np.linalg.norm(d, axis=1))[:, None]
    evals = np.linalg.eigvalsh(w.T @ w)
    assert evals[-1] < 2 * evals[-2]
    unit_z = Curves(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([0, 2]))
    axis_dir = tilt(unit_z, 10.0, 1.2).points[1]
    assert abs(fiber_direction(yarn) @ axis_dir) > np.cos(np.radians(3.0))


def test_fibers_in_no_common_direction_are_refused():
    rng = np.random.default_rng(3)
    walks = Curves.from_list([np.cumsum(rng.normal(0, 0.01, (30, 3)), axis=0) for _ in range(50)])
    with pytest.raises(FitError, match="no common direction"):
        fit_axis(walks)
