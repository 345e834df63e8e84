"""The CT-like degradation tool and the tracked ply centres (core.fit.degrade, yarnfit degrade)."""

import numpy as np
import pytest

from core.cli import main
from core.curves import Curves
from core.errors import ParameterError
from core.fit.degrade import (
    Damage,
    bend,
    damage_family,
    degrade,
    scan_damage,
    short_scan_damage,
    tilt,
    tracked_ply_centers,
)
from core.formats import read_curves
from core.presets import load_preset
from tests.conftest import reference_path

N_FIBERS = 60
LENGTH = 10.0
SPACING = 0.01
RADIUS = 0.05


def straight_fibers() -> Curves:
    """Straight fibers along +z at distinct (x, y) inside a disc of radius RADIUS."""
    rng = np.random.default_rng(11)
    r = RADIUS * np.sqrt(rng.random(N_FIBERS))
    phi = rng.uniform(0, 2 * np.pi, N_FIBERS)
    z = np.arange(-LENGTH / 2, LENGTH / 2 + SPACING / 2, SPACING)
    return Curves.from_list([np.column_stack([np.full_like(z, a), np.full_like(z, b), z])
                             for a, b in zip(r * np.cos(phi), r * np.sin(phi))])


def radius(points: np.ndarray) -> np.ndarray:
    return np.hypot(points[:, 0], points[:, 1])


def is_dust(curves: Curves, bound: float) -> np.ndarray:
    return np.array([radius(c).min() > 1.5 * bound for c in curves])


def arc_length(c: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())


@pytest.fixture(scope="module")
def fibers():
    return straight_fibers()


def test_same_seed_same_output_other_seed_differs(fibers):
    a, b, c = degrade(fibers, 5), degrade(fibers, 5), degrade(fibers, 6)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.offsets, b.offsets)
    assert a.n_points != c.n_points or not np.array_equal(a.points, c.points)


def test_pieces_average_the_requested_length(fibers):
    out = degrade(fibers, 1, piece_length=0.5, dust=0, drop=0)
    lengths = np.array([arc_length(c) for c in out])
    # breaks are a Poisson process: pieces are exponential with mean 0.5, less the vertex lost at a
    # break and the pieces cut short by fiber ends (1/20 of them here); about 1200 pieces give the
    # mean to +-3 % (1 sigma), so 12 % is a safe band
    assert len(out) > 10 * N_FIBERS
    assert lengths.max() < LENGTH / 2
    assert abs(lengths.mean() - 0.5) < 0.12 * 0.5


def test_degraded_fibers_still_cover_the_yarn(fibers):
    out = degrade(fibers, 2)
    yarn = out.points[radius(out.points) < 1.5 * RADIUS]
    # every 0.1-long slab along z still holds points of most fibers (3 % dropped, a few breaks)
    slabs = np.clip(np.floor((yarn[:, 2] + LENGTH / 2) / 0.1).astype(int), 0, int(LENGTH / 0.1) - 1)
    per_slab = np.bincount(slabs, minlength=int(LENGTH / 0.1))
    assert per_slab.min() > 0.8 * N_FIBERS * 0.1 / SPACING
    # and the cross-section keeps its radius: noise is 5e-4 against a radius of 0.05
    assert np.quantile(radius(yarn), 0.99) < RADIUS + 5 * 5e-4


def test_dust_is_far_from_the_axis_and_as_frequent_as_asked(fibers):
    out = degrade(fibers, 3, dust=1.0)
    dust = is_dust(out, RADIUS)
    # Poisson(60): 3 sigma is about 23
    assert abs(dust.sum() - N_FIBERS) < 25
    for c in out.select(dust):
        assert radius(c).min() > 2 * RADIUS - 0.2 and radius(c).max() < 4 * RADIUS + 0.2
    assert degrade(fibers, 3, dust=0).n_points > 0
    assert not is_dust(degrade(fibers, 3, dust=0), RADIUS).any()


def test_dropped_fibers_are_gone(fibers):
    out = degrade(fibers, 4, drop=0.5, dust=0, jitter=0)
    start_xy = {tuple(np.round(c[0, :2], 9)) for c in fibers}
    seen = {tuple(np.round(c[0, :2], 9)) for c in out}
    assert seen <= start_xy
    # Binomial(60, 0.5): 3 sigma is 12 fibers
    assert abs(len(seen) - N_FIBERS / 2) <= 12


def test_some_curves_are_reversed_and_order_is_shuffled(fibers):
    out = degrade(fibers, 5, dust=0, reverse=0.3)
    down = np.array([c[-1, 2] < c[0, 2] for c in out])
    assert abs(down.mean() - 0.3) < 0.06           # ~1200 pieces: sigma of the fraction is 0.013
    z0 = np.array([min(c[0, 2], c[-1, 2]) for c in out])
    assert not np.all(np.diff(z0) >= 0)
    kept = degrade(fibers, 5, dust=0, reverse=0.0, shuffle=False)
    assert all(c[-1, 2] > c[0, 2] for c in kept)


def test_vertices_are_jittered_and_unevenly_spaced(fibers):
    out = degrade(fibers, 6, dust=0, jitter=1e-3, resample=0.5, piece_length=np.inf, reverse=0)
    steps = np.concatenate([np.diff(c[:, 2]) for c in out])
    # spacings uniform on [0.005, 0.015] plus noise of 1e-3 on both ends
    assert abs(steps.mean() - SPACING) < 0.02 * SPACING
    assert steps.std() > 0.2 * SPACING
    # noise: each piece's x about its own straight line has std 1e-3
    dev = np.concatenate([c[:, 0] - np.median(c[:, 0]) for c in out])
    assert abs(dev.std() - 1e-3) < 1e-4


def test_resampled_curves_keep_their_ends(fibers):
    """Resampling at uneven spacings keeps each curve's two ends (a hair keeps its tip): without
    breaks, drops or jitter, every output curve starts and ends where its input curve did, and
    no spacing falls under half the least drawn one (0.0025 here)."""
    out = degrade(fibers, 8, dust=0, jitter=0.0, resample=0.5, piece_length=np.inf, drop=0.0,
                  reverse=0.0, shuffle=False)
    assert len(out) == len(fibers)
    for a, b in zip(out, fibers):
        assert np.allclose(a[0], b[0]) and np.allclose(a[-1], b[-1])
    steps = np.concatenate([np.diff(c[:, 2]) for c in out])
    assert steps.min() >= 0.5 * 0.5 * SPACING - 1e-12


def test_generated_yarn_degrades(tmp_path):
    fibers = read_curves(reference_path("cotton1"))
    out = degrade(fibers, 7)
    assert len(out) > len(fibers)
    bound = radius(fibers.points).max()
    assert radius(out.points[~np.repeat(is_dust(out, bound), out.counts)]).max() < bound + 0.005


def test_tracked_ply_centres_follow_the_ply_helices():
    params = load_preset("cotton1")
    z_range = (-0.5, 0.5)
    centers = tracked_ply_centers(params, z_range, seed=1, noise=0.0, shorter_by=0.2)
    assert len(centers) == params.plies
    rho = params.ply_radius / 2
    for i, c in enumerate(centers):
        assert np.allclose(radius(c), rho)
        ang = 2 * np.pi * i / params.plies + 2 * np.pi * c[:, 2] / params.ply_pitch
        assert np.allclose(c[:, 0], rho * np.cos(ang)) and np.allclose(c[:, 1], rho * np.sin(ang))
        span = c[-1, 2] - c[0, 2]
        assert abs(span - 0.8) < 0.011 and c[0, 2] >= -0.5 and c[-1, 2] <= 0.5 + 1e-9
    noisy = tracked_ply_centers(params, z_range, seed=1, noise=0.1)
    assert abs(np.std(radius(noisy.points) - rho) / rho - 0.1) < 0.02


def test_bad_settings_are_refused(fibers):
    with pytest.raises(ParameterError, match="drop"):
        degrade(fibers, drop=1.5)
    with pytest.raises(ParameterError, match="positive"):
        degrade(fibers, piece_length=0)


def test_cli_writes_degraded_fibers_and_ply_centres(tmp_path, capsys):
    out, centers = tmp_path / "ct.bcc", tmp_path / "centres.obj"
    assert main(["degrade", str(reference_path("cotton1")), "-o", str(out), "--seed", "2",
                 "--ply-centers-out", str(centers), "--params", "cotton1", "--drop", "0.1"]) == 0
    got = read_curves(out)
    again = tmp_path / "again.bcc"
    main(["degrade", str(reference_path("cotton1")), "-o", str(again), "--seed", "2", "--drop", "0.1"])
    assert again.read_bytes() == out.read_bytes()
    assert len(got) > 300 and len(read_curves(centers)) == 3


@pytest.mark.parametrize("argv,message", [
    (["-o", "x.bcc", "--ply-centers-out", "c.obj"], "needs --params"),
    (["-o", "x.unknown"], "cannot tell the output format"),
    (["-o", "x.bcc", "--drop", "2"], "drop"),
])
def test_cli_errors_are_one_line(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / a) if a.startswith(("x.", "c.")) else a for a in argv]
    assert main(["degrade", str(reference_path("cotton1")), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_default_damage_is_the_default_degrade(fibers):
    """Damage() is today's default: the same output as degrade() for a seed."""
    a, b = degrade(fibers, 9), Damage().fibers(fibers, 9)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.offsets, b.offsets)


def test_lognormal_pieces_average_the_requested_length_and_spread_as_asked(fibers):
    lengths = {}
    for spread in (0.3, 1.2):
        out = degrade(fibers, 1, piece_length=0.5, piece_shape="lognormal", piece_spread=spread,
                      dust=0, drop=0, resample=0, jitter=0)
        lengths[spread] = np.array([arc_length(c) for c in out])
        # ~1200 pieces; those cut by the fiber ends (1/20) and the lost vertex make the mean a
        # little short: 12 % as for the exponential
        assert abs(lengths[spread].mean() - 0.5) < 0.12 * 0.5
    # the log-sd of the pieces follows the setting (the end-cut pieces widen both a little)
    for spread, got in lengths.items():
        assert abs(np.log(got[got > 0.05]).std() - spread) < 0.25


def test_merged_pieces_run_end_to_end_into_another(fibers):
    plain = degrade(fibers, 2, dust=0, drop=0, jitter=0, reverse=0, shuffle=False)
    merged = degrade(fibers, 2, dust=0, drop=0, jitter=0, reverse=0, shuffle=False, merge=0.5,
                     merge_reach=1e6)
    assert merged.n_points == plain.n_points
    # each merge removes one curve; a piece only merges when its partner is free: about half
    assert 0.25 * len(plain) < len(plain) - len(merged) <= 0.5 * len(plain)
    # a merged curve jumps: some of its steps are far longer than any vertex spacing
    jumps = [np.linalg.norm(np.diff(c, axis=0), axis=1).max() > 5 * SPACING for c in merged]
    assert 0 < np.sum(jumps) and not any(np.linalg.norm(np.diff(c, axis=0), axis=1).max() > 5 * SPACING
                                         for c in plain)


def test_tilted_scan_turns_fibers_and_ply_centres_alike(fibers):
    out = degrade(fibers, 3, dust=0, drop=0, jitter=0, piece_length=np.inf, tilt_degrees=4.0,
                  tilt_azimuth=0.3, reverse=0, shuffle=False)
    # a straight fiber along z now leans 4 degrees, towards the direction azimuth + 90 degrees
    d = out[0][-1] - out[0][0]
    assert np.degrees(np.arccos(d[2] / np.linalg.norm(d))) == pytest.approx(4.0, abs=1e-6)
    assert np.arctan2(d[1], d[0]) == pytest.approx(0.3 - np.pi / 2, abs=1e-6)
    params = load_preset("cotton1")
    flat = tracked_ply_centers(params, (-0.5, 0.5), seed=1, noise=0.0)
    leaning = tracked_ply_centers(params, (-0.5, 0.5), seed=1, noise=0.0, tilt_degrees=4.0, tilt_azimuth=0.3)
    assert np.allclose(leaning.points, tilt(flat, 4.0, 0.3).points)


def test_biased_ply_centres_sit_off_by_the_bias():
    params = load_preset("cotton1")
    rho = params.ply_radius / 2
    c = tracked_ply_centers(params, (-0.5, 0.5), seed=1, noise=0.0, radial_bias=0.05, phase_bias=0.1)
    assert np.allclose(radius(c.points), 1.05 * rho)
    first = c[0]
    ang = 2 * np.pi * first[:, 2] / params.ply_pitch + 0.1
    assert np.allclose(np.arctan2(first[:, 1], first[:, 0]), np.angle(np.exp(1j * ang)))


def test_damage_family_spans_its_ranges_and_is_fixed_for_a_seed():
    family = [damage_family(s) for s in range(200)]
    assert damage_family(3) == damage_family(3) and damage_family(3) != damage_family(4)
    pieces = np.array([d.piece_length for d in family])
    assert 0.1 <= pieces.min() < 0.15 and 0.7 < pieces.max() <= 1.0
    assert {d.piece_shape for d in family} == {"exponential", "lognormal"}
    assert max(d.jitter for d in family) <= 5e-4 and max(d.tilt_degrees for d in family) <= 5.0
    assert max(d.tilt_degrees for d in family) > 4.5 and max(d.merge for d in family) > 0.04


def test_bad_damage_settings_are_refused(fibers):
    with pytest.raises(ParameterError, match="piece_shape"):
        degrade(fibers, piece_shape="gamma")
    with pytest.raises(ParameterError, match="merge"):
        degrade(fibers, merge=2.0)


# -- the scans as they come (scan_damage) --------------------------------------------------

def plain(fibers, **kw):
    """degrade with only the named damage (no jitter, resampling, dust, drops, reversal, shuffle)."""
    base = dict(dust=0, drop=0, jitter=0, resample=0, reverse=0, shuffle=False, piece_length=np.inf)
    return degrade(fibers, 4, **{**base, **kw})


def test_bent_yarn_lies_on_an_arc_of_the_radius_asked(fibers):
    axis = Curves.from_list([np.column_stack([np.zeros(201), np.zeros(201), np.linspace(-3, 3, 201)])])
    arc = bend(axis, 15.0, azimuth=0.4)
    centre = 15.0 * np.array([np.cos(0.4), np.sin(0.4), 0.0])
    # the axis is on the circle of radius 15 about the centre of curvature, its length kept
    assert np.allclose(np.linalg.norm(arc.points - centre, axis=1), 15.0)
    assert arc_length(arc[0]) == pytest.approx(6.0, rel=1e-4)
    # a fiber off the axis keeps its distance from the bent axis: a cross-section stays one
    out = plain(fibers, bend_radius=15.0, bend_azimuth=0.4)
    off = np.linalg.norm(out.points - centre, axis=1) - 15.0
    r = radius(fibers.points)
    assert np.abs(np.abs(off) - np.abs(r * np.cos(np.arctan2(fibers.points[:, 1], fibers.points[:, 0]) - 0.4))
                  ).max() < RADIUS + 1e-9
    assert np.allclose(np.sort(np.abs(off))[-1], RADIUS, atol=0.01)


def test_oblique_end_cuts_take_the_ends_of_one_side(fibers):
    out = plain(fibers, end_cut_degrees=15.0)
    lo = np.array([c[:, 2].min() for c in out])
    hi = np.array([c[:, 2].max() for c in out])
    # a plane 15 degrees off the cross-section, through the sample's end at the rim: over a yarn
    # 2 RADIUS wide the fibers' ends spread by up to 2 RADIUS tan 15 degrees (0.027 cm) and a
    # vertex spacing, in one direction at each end
    spread = 2 * RADIUS * np.tan(np.radians(15))
    for ends in (lo, hi):
        assert 0.5 * spread < np.ptp(ends) <= spread + SPACING
    assert lo.min() >= -LENGTH / 2 and hi.max() <= LENGTH / 2 and lo.mean() > -LENGTH / 2 + 0.25 * spread


def test_gaps_lose_the_length_asked_after_every_break(fibers):
    broken = plain(fibers, piece_length=0.5)
    gapped = plain(fibers, piece_length=0.5, gap=0.1)
    lost = sum(arc_length(c) for c in broken) - sum(arc_length(c) for c in gapped)
    breaks = len(broken) - N_FIBERS
    # about 1140 gaps of mean 0.1 cm, cut at a vertex: the lost length per break is 0.1 to +-6 %
    # (1 sigma 3 %), less the gaps a short piece swallows whole (its rest is lost with it)
    assert 0.85 * 0.1 < lost / breaks < 1.15 * 0.1


def test_short_pieces_are_discarded(fibers):
    out = plain(fibers, piece_length=0.2, min_piece_length=0.1)
    assert min(arc_length(c) for c in out) >= 0.1
    assert len(out) < len(plain(fibers, piece_length=0.2))


def test_crowded_pieces_are_lost_more_often():
    # a dense core of 40 fibers within 0.01 and a sparse ring of 40 at 0.04-0.05
    rng = np.random.default_rng(3)
    r = np.concatenate([0.01 * np.sqrt(rng.random(40)), rng.uniform(0.04, 0.05, 40)])
    phi = rng.uniform(0, 2 * np.pi, 80)
    z = np.arange(-1.0, 1.0, SPACING)
    f = Curves.from_list([np.column_stack([np.full_like(z, a), np.full_like(z, b), z])
                          for a, b in zip(r * np.cos(phi), r * np.sin(phi))])
    kept = plain(f, piece_length=0.2, crowd_loss=0.3)
    every = plain(f, piece_length=0.2)
    core = lambda c: np.array([radius(p).mean() < 0.02 for p in c])  # noqa: E731
    lost_core = 1 - core(kept).sum() / core(every).sum()
    lost_ring = 1 - (~core(kept)).sum() / (~core(every)).sum()
    # 30 % lost on average, the core's pieces (the more crowded half) about three times as often
    assert 0.2 < 1 - len(kept) / len(every) < 0.4
    assert lost_core > 2 * lost_ring


def test_swapped_pieces_jump_onto_a_neighbour_and_keep_every_vertex(fibers):
    plain_out = plain(fibers, piece_length=1.0)
    swapped = plain(fibers, piece_length=1.0, swap=0.5, swap_reach=1e6)
    assert swapped.n_points == plain_out.n_points
    # a swap joins two fibers inside one curve: one step of it leaves the fiber's (x, y)
    moved = [np.abs(np.diff(c[:, :2], axis=0)).max() > 1e-9 for c in swapped]
    assert 0.1 * len(plain_out) < sum(moved) and not any(
        np.abs(np.diff(c[:, :2], axis=0)).max() > 1e-9 for c in plain_out)


def test_voxel_snapping_puts_vertices_on_the_grid(fibers):
    out = degrade(fibers, 2, voxel=5e-4)
    cells = out.points / 5e-4
    assert np.allclose(cells, np.round(cells), atol=1e-6)
    seg = out.segment_ids()
    same = seg[1:] == seg[:-1]
    assert not np.any(np.all(out.points[1:][same] == out.points[:-1][same], axis=1))


def test_wandering_ply_centres_drift_by_the_share_asked():
    params = load_preset("cotton1")
    rho = params.ply_radius / 2
    true = tracked_ply_centers(params, (-0.5, 0.5), seed=1, noise=0.0)
    wander = tracked_ply_centers(params, (-0.5, 0.5), seed=1, noise=0.0, wander=0.08)
    rms = np.sqrt(np.mean(np.sum((wander.points - true.points) ** 2, axis=1)))
    # four sines per coordinate of random phases: the RMS is 0.08 rho to within a factor 2
    assert 0.04 * rho < rms < 0.16 * rho


def test_scan_damage_adds_the_scans_damage_to_the_family():
    settings = [scan_damage(s) for s in range(100)]
    assert scan_damage(5) == scan_damage(5)
    assert all(12.0 <= d.bend_radius <= 40.0 and 3e-4 <= d.voxel <= 6e-4 for d in settings)
    assert all(-0.05 <= d.radial_bias <= -0.02 and 0.12 <= d.piece_length <= 0.3 for d in settings)
    assert max(d.swap for d in settings) > 0.07 and max(d.end_cut_degrees for d in settings) > 18
    # the family's own draws are kept: only the new kinds and the pieces change
    assert scan_damage(5).tilt_degrees == damage_family(5).tilt_degrees


def test_short_scan_damage_draws_a_micro_ct_field_of_view():
    drawn = [short_scan_damage(s) for s in range(100)]
    assert short_scan_damage(5) == short_scan_damage(5)
    assert all(0.15 <= length <= 0.5 and 0.04 <= d.piece_length <= 0.1 for length, d in drawn)
    assert all(0.05 <= d.swap <= 0.2 and 2.6e-4 <= d.voxel <= 3.3e-4 and d.min_piece_length == 0.02
               for _, d in drawn)
    # the traces are several times shorter than the view
    assert max(d.piece_length / length for length, d in drawn) < 0.7
