"""Joining broken fiber pieces (core.fit.chain.join_pieces)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from core.curves import Curves
from core.fit.chain import join_pieces
from core.fit.degrade import degrade
from core.generate import generate
from core.model import Sample
from core.presets import load_preset


def _owners(pieces: Curves, fibers: Curves) -> np.ndarray:
    """The input fiber each piece comes from: majority of its vertices' nearest points on the fibers."""
    sid = fibers.segment_ids()
    inner = sid[1:] == sid[:-1]
    a, b = fibers.points[:-1][inner], fibers.points[1:][inner]
    u = np.linspace(0.0, 1.0, 12)[:, None, None]
    dense = (a[None] * (1 - u) + b[None] * u).reshape(-1, 3)
    owner = np.tile(sid[:-1][inner], 12)[cKDTree(dense).query(pieces.points)[1]]
    seg = pieces.segment_ids()
    return np.array([np.bincount(owner[seg == c]).argmax() for c in range(len(pieces))])


def test_pieces_of_a_generated_yarn_are_joined_to_their_own_fibers():
    """cotton1 broken into ~0.3 cm pieces with 5 um jitter: at least half of the breaks are
    joined (59 % measured; where a piece of under three vertices was lost the gap exceeds
    four spacings and stays open), and at most 5 % of the chains mix two fibers (a neighbour
    lies a few vertex spacings away, the lateral-miss test separates them)."""
    fibers = generate(load_preset("cotton1"), Sample(length=1.0), seed=3)
    pieces = degrade(fibers, seed=4, dust=0.0)
    result = join_pieces(pieces)
    owner = _owners(pieces, fibers)
    breaks = len(pieces) - len(np.unique(owner))
    assert result.joins >= 0.5 * breaks
    chains = [m for m in result.members if len(m) > 1]
    mixed = sum(len(set(owner[m])) > 1 for m in chains)
    assert mixed <= 0.05 * len(chains)
    assert sorted(i for m in result.members for i in m) == list(range(len(pieces)))
    assert result.curves.n_points == pieces.n_points


def test_a_joined_chain_runs_in_one_direction():
    """A fiber cut in three, the middle piece reversed: one curve, z monotone, all vertices kept."""
    z = np.linspace(0.0, 1.0, 101)
    fiber = np.stack([0.02 * np.cos(6 * z), 0.02 * np.sin(6 * z), z], axis=1)
    parts = [fiber[:30], fiber[31:70][::-1], fiber[71:]]
    result = join_pieces(Curves.from_list(parts))
    assert result.joins == 2 and len(result.curves) == 1
    dz = np.diff(result.curves.points[:, 2])
    assert np.all(dz > 0) or np.all(dz < 0)
    assert result.curves.n_points == 99


def test_side_by_side_fibers_are_not_joined():
    """Two parallel pieces, the second starting where the first ends but 0.6 spacings aside:
    the straight continuation misses it, so they stay apart (a control with no offset joins)."""
    z = np.linspace(0.0, 0.5, 51)
    first = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    for offset, joins in ((0.006, 0), (0.0, 1)):
        second = first + [offset, 0.0, 0.52]
        assert join_pieces(Curves.from_list([first, second])).joins == joins


def test_no_join_where_apart_holds():
    """Two hairs leaving one root in opposite directions form a straight line through it and are
    joined (control); with the root marked ``apart``, as the pipeline marks ply centres, they are not."""
    t = np.linspace(0.0, 0.05, 11)[:, None]
    direction = np.array([0.6, 0.0, 0.8])
    root = np.array([0.01, 0.0, 0.2])
    step = 0.001 * direction + t * direction
    hairs = Curves.from_list([root + step, root - step])
    assert join_pieces(hairs).joins == 1

    def near_root(points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - root, axis=1) < 0.005

    assert join_pieces(hairs, apart=near_root).joins == 0


def test_inputs_with_nothing_to_join_come_back_whole():
    """One curve, or curves whose vertices all coincide (no spacing to scale by): no joins, every
    curve its own chain, the points untouched."""
    z = np.linspace(0.0, 1.0, 11)
    line = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    for curves in (Curves.from_list([line]), Curves.from_list([np.zeros((3, 3)), np.zeros((4, 3))])):
        result = join_pieces(curves)
        assert result.joins == 0
        assert result.members == [[i] for i in range(len(curves))]
        assert np.array_equal(result.curves.points, curves.points)
