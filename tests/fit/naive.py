"""Plain numpy and scipy references for the fit's compiled kernels (core.fit.kernels).

Each function solves, vertex by vertex and with a general solver, the problem
a kernel solves from its sums: the orbit model of :mod:`core.fit.orbits` as
one dense least-squares problem, the loop model of
:func:`core.fit.migration.fit_loop_humps` as a non-negative least-squares
problem per (phase, fiber). Slow and obvious on purpose; the tests compare the
kernels with them on small inputs.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from core.curves import Curves
from core.fit import migration


def orbit_model_columns(z: np.ndarray, turn: np.ndarray, k: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """The orbit model's global columns ``(1, z, z^2, e^{ikz} turn)`` and per-fiber columns
    ``(e^{i(k+q)z}, e^{i(k-q)z})`` at every vertex."""
    d = np.column_stack([np.ones_like(z), z, z * z, np.exp(1j * k * z) * turn]).astype(complex)
    g = np.column_stack([np.exp(1j * (k + q) * z), np.exp(1j * (k - q) * z)])
    return d, g


def orbit_fit(offsets: np.ndarray, z: np.ndarray, w: np.ndarray, turn: np.ndarray, vertex: np.ndarray,
              k: float, q: float, weight: np.ndarray, slack: float, ridge: float = 1e-9):
    """The orbit fit at ``(k, q)`` as one dense complex least-squares problem.

    Minimises ``sum_f weight_f sum_v vertex_v |w_v - d_v x - g_v beta_f|^2`` plus
    ``|sum_f weight_f n_f beta_f0|^2 / slack`` (the soft constraint on the mean
    orbit term, ``n_f`` a fiber's vertex weight) plus the kernels' ridge
    ``weight_f ridge max(n_f, 1) |beta_f|^2``, over the global ``x`` (4) and
    every fiber's ``beta_f`` (2) at once.

    Returns
    -------
    x : ndarray (4,), beta : ndarray (fibers, 2), per_fiber : ndarray
        The unknowns and every fiber's ``sum_v vertex_v |w_v - model_v|^2``.
    """
    F = len(offsets) - 1
    seg = np.repeat(np.arange(F), np.diff(offsets))
    d, g = orbit_model_columns(z, turn, k, q)
    n = np.bincount(seg, vertex, F)
    G = d.shape[1]
    rows = np.zeros((len(z) + 2 * F + 1, G + 2 * F), complex)
    rhs = np.zeros(len(z) + 2 * F + 1, complex)
    scale = np.sqrt(weight[seg] * vertex)
    V = len(z)
    rows[:V, :G] = scale[:, None] * d
    for c in range(2):
        rows[np.arange(V), G + 2 * seg + c] = scale * g[:, c]
    rhs[:V] = scale * w
    for f in range(F):
        for c in range(2):
            rows[V + 2 * f + c, G + 2 * f + c] = np.sqrt(weight[f] * ridge * max(n[f], 1.0))
    rows[-1, G + 2 * np.arange(F)] = weight * n / np.sqrt(slack)
    sol = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    x, beta = sol[:G], sol[G:].reshape(F, 2)
    model = d @ x + np.sum(g * beta[seg], axis=1)
    per_fiber = np.bincount(seg, vertex * np.abs(w - model) ** 2, F)
    return x, beta, per_fiber


def orbit_residual(offsets, z, w, turn, k, q, x, beta) -> np.ndarray:
    """``|w - model|`` at every vertex, the model evaluated with numpy's exponentials."""
    seg = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    d, g = orbit_model_columns(z, turn, k, q)
    return np.abs(w - d @ x - np.sum(g * beta[seg], axis=1))


def loop_design(curves: Curves, theta: np.ndarray, s: float, phase: float, r_min: float,
                ends: tuple[np.ndarray, np.ndarray], sums: migration.HumpSums, q: int) -> tuple:
    """The loop model's columns at one phase: every vertex's ``m`` (Eq. 3) and its hump slot and
    lifted column ``h m`` (``h`` the loop's ramp, :func:`core.fit.migration._loop_ramp`)."""
    seg = curves.segment_ids()
    lo, hi = ends
    psi = s * theta + phase
    j, h = migration._loop_ramp(psi, s * (theta - lo[seg]), s * (hi[seg] - theta))
    m = 0.5 * (1 + r_min) + 0.5 * (1 - r_min) * np.cos(psi)
    slot = sums.first[q, seg] + j - sums.low[q, seg]
    return m, slot, h * m


def loop_fit(r: np.ndarray, w: np.ndarray, m: np.ndarray, slot: np.ndarray, lifted: np.ndarray,
             allowed: np.ndarray, min_gain: float, separable: float) -> tuple[float, float, dict[int, float]]:
    """One fiber's loop model by non-negative least squares on its vertices.

    Minimises ``sum_v w_v (r_v - R m_v - sum_j c_j lifted_v [slot_v = j])^2``
    over ``R >= 0`` and ``c_j >= 0`` (the humps in ``allowed`` only), with
    scipy's NNLS; then drops the humps whose ``c_j < min_gain R``, or all of
    them when R keeps less than ``separable`` of its column's weight once the
    humps took theirs (the Schur complement), and solves again, until none is
    dropped.

    Returns
    -------
    error, R, gains : float, float, dict
        The squared error, R and every allowed hump's ``c_j / R``.
    """
    sw = np.sqrt(w)
    humps = [int(j) for j in np.unique(slot) if allowed[j]]
    keep = list(humps)
    while True:
        cols = [sw * m] + [sw * lifted * (slot == j) for j in keep]
        X = np.column_stack(cols)
        coef, _ = nnls(X, sw * r, maxiter=50 * X.shape[1])
        R, c = coef[0], dict(zip(keep, coef[1:]))
        A = float(cols[0] @ cols[0])
        active = [j for j in keep if c[j] > 0]
        S = A - sum(float(cols[0] @ cols[1 + keep.index(j)]) ** 2 / float(cols[1 + keep.index(j)] @
                                                                            cols[1 + keep.index(j)])
                    for j in active)
        weak = S <= separable * (A if A > 0 else 1.0)
        drop = [j for j in active if c[j] < min_gain * R or weak]
        if not drop:
            break
        keep = [j for j in keep if j not in drop]
    error = float(np.sum((sw * r - X @ coef) ** 2))
    return error, float(R), {j: c.get(j, 0.0) / max(R, 1e-12) for j in humps}
