"""Sixth-order extrapolation of KED's Newmark integration from three runs on the harmonic step
sequence H, 2 H, 3 H (`ked.integrator = "richardson3"`), and its dense output onto the solution's
instants.

Newmark's global error at a fixed instant is an expansion in even powers of the step
(`ked_method.extrapolation`): X_H = X + e2 H^2 + e4 H^4 + O(H^6). Three runs at H, 2 H and 3 H
then give
    X = sum_j w_j X_{r_j H} + O(H^6),   sum_j w_j r_j^(2p) = 1, 0, 0 for p = 0, 1, 2,
r = (1, 2, 3), w = (3/2, -3/5, 1/10) (`extrapolation_weights`). The steps 1, 2, 3 rather than
Romberg's 1, 2, 4: the coarsest run is 3 H instead of 4 H, its error constant sum_j w_j r_j^6 is 36
instead of 64, and the three runs end together whenever the number of steps is a multiple of 6.

As with two runs, every history is first smoothed (Lindberg, `extrapolation.smooth`), here with the
last instant extrapolated by a quintic (an O(H^6) end, where the cubic's O(H^4) would dominate the
last instants). The combination exists at the instants common to the three runs (every 6 H);
elsewhere its correction, sum_j w_j S_j - S_1 = O(H^2), is interpolated by a cubic through the
common instants around it (an O(H^2 (6 H)^4) error), the unsmoothed initial instant left out of
the nodes (as `extrapolation.extrapolate` does).

The runs' finest step H is `RUN_STRIDE` times the solution's step h (`discretization.time_step`,
the output instants being instants of it): the combined (Q, Q', Q'') is interpolated onto the
instants between by the quintic Hermite interpolant of (Q, Q', Q'') at the ends of each step
(`hermite_dense`, O(H^6) in Q); the moments are the runs' own, combined the same way and
interpolated by a cubic (`lagrange_between`; `simulation.harmonic_runs` says why). On the paper case
at h = 1e-3 s (runs at 2, 4 and 6 ms: 750 + 375 + 250 steps against the two-run extrapolation's
1500 + 750) every channel is within 0.008 % of the converged answer, 0.016 % at 4 Hz, ked and ked2
(the ked_step study, tests/test_ked_integrator.py, tests/test_harmonic_extrapolation.py).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .extrapolation import instants, smooth

STEP_RATIOS = (1, 2, 3)      # the runs' steps in units of the finest, H
RUN_STRIDE = 2               # H = RUN_STRIDE h, h the solution's step
END_DEGREE = 5               # the smoothing's extrapolation of the last instant: quintic, O(H^6)
CORRECTION_DEGREE = 3        # the correction between the common instants: cubic


def extrapolation_weights(ratios: tuple[int, ...] = STEP_RATIOS) -> np.ndarray:
    """w with sum_j w_j r_j^(2p) = (1, 0, ..., 0) for p < len(ratios): the combination of runs at
    r_j H that cancels the H^2, ..., H^(2 len - 2) terms of an even error expansion."""
    powers = np.array([[float(r) ** (2 * p) for r in ratios] for p in range(len(ratios))])
    return np.linalg.solve(powers, np.eye(len(ratios))[0])


def run_indices(n_instants: int, stride: int) -> np.ndarray:
    """The solution's instants (0, h, ..., (n - 1) h) that a run of `stride` h visits."""
    return np.arange(0, n_instants, stride)


def extrapolate_harmonic(histories: list[np.ndarray], axis: int = 0) -> np.ndarray:
    """The sixth-order history at the finest run's instants from the runs at H, 2 H, 3 H
    (`histories`, each at `run_indices` of the finest's with stride 1, 2, 3; instants along `axis`)."""
    fine = histories[0]
    n = np.shape(fine)[axis]
    common = math.lcm(*STEP_RATIOS)
    for r, x in zip(STEP_RATIOS, histories):
        expected = list(np.shape(fine))
        expected[axis] = len(run_indices(n, r))
        if list(np.shape(x)) != expected:
            raise ValueError(f"the history of the run at {r} H has shape {np.shape(x)}, not {tuple(expected)} "
                             f"(the finest run's {np.shape(fine)} at a stride of {r} along axis {axis})")
    m = len(run_indices(n, common))
    if m < 2:
        raise ValueError(f"the sixth-order extrapolation needs at least {common} steps of the finest run, not {n - 1}")
    at = instants(np.ndim(fine), axis)
    smoothed = [smooth(x, axis, END_DEGREE) for x in histories]
    weights = extrapolation_weights()
    correction = sum(w * s[at(slice(None, None, common // r))][at(slice(None, m))]
                     for w, r, s in zip(weights, STEP_RATIOS, smoothed)) - smoothed[0][at(slice(None, None, common))]
    return smoothed[0] + lagrange_between(correction, common, n, axis)


def lagrange_between(values: np.ndarray, spacing: int, n: int, axis: int, skip_first: bool = True) -> np.ndarray:
    """`values` at the instants 0, spacing, 2 spacing, ... (along `axis`) at every instant 0 .. n - 1
    by local cubic Lagrange polynomials (`CORRECTION_DEGREE`, lower when there are too few nodes)
    through the nodes around each; skip_first: the first node (the initial instant, where the
    correction is zero but not its smooth continuation) left out of every stencil, zero there."""
    x = np.moveaxis(np.asarray(values, float), axis, 0)
    rest = x.shape[1:]
    nodes, weights = lagrange_stencils(n, spacing, x.shape[0], int(skip_first))
    out = np.einsum("np,npk->nk", weights, np.take(x.reshape(x.shape[0], -1), nodes, axis=0)).reshape(n, *rest)
    out[::spacing] = x[:len(range(0, n, spacing))]  # at the nodes: the values themselves
    if skip_first:
        out[0] = 0.0
    return np.moveaxis(out, 0, axis)


@lru_cache(maxsize=32)
def lagrange_stencils(n: int, spacing: int, m: int, first_node: int) -> tuple[np.ndarray, np.ndarray]:
    """`lagrange_between`'s nodes (n, points) (indices of the m values, from `first_node` on) and
    weights (n, points) of every instant 0 .. n - 1 (read-only: cached per grid)."""
    points = min(CORRECTION_DEGREE + 1, m - first_node)
    i = np.arange(n, dtype=float)
    first = np.clip(np.floor(i / spacing).astype(int) - (points // 2 - 1), first_node, m - points)
    nodes = first[:, None] + np.arange(points)                      # (n, points)
    weights = np.ones((n, points))
    for a in range(points):
        for b in range(points):
            if a != b:
                weights[:, a] *= (i - spacing * nodes[:, b]) / (spacing * (nodes[:, a] - nodes[:, b]))
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights


def hermite_dense(X: np.ndarray, stride: int, n_instants: int, H: float) -> np.ndarray:
    """(Q, Q', Q'') (3, m, N) at the instants of step H (s) = stride h -> (3, n_instants, N) at step h,
    by the quintic Hermite interpolant of (Q, Q', Q'') at the two ends of each step (Q' and Q''
    its derivatives); instants after the last step (n_instants - 1 not a multiple of stride) from
    the last step's interpolant continued."""
    Q, V, A = (np.asarray(x, float) for x in X)
    m = Q.shape[0]
    if m < 2 or len(range(0, n_instants, stride)) != m:
        raise ValueError(f"{m} instants at a stride of {stride} do not cover {n_instants} instants")
    out = np.empty((3, n_instants, Q.shape[1]))
    out[:, ::stride] = np.stack([Q, V, A])
    for j in range(1, stride):
        inside = min(m - 1, len(range(j, n_instants, stride)))   # instants j + stride k, k < m - 1
        for order in range(3):
            out[order, j:j + stride * inside:stride] = hermite_derivative(order, j / stride, H, Q, V, A,
                                                                          slice(0, inside), slice(1, inside + 1))
        for i in range((m - 1) * stride + j, n_instants, stride):  # beyond the last step: its interpolant continued
            for order in range(3):
                out[order, i] = hermite_derivative(order, (i - (m - 2) * stride) / stride, H, Q, V, A, m - 2, m - 1)
    return out


def hermite_derivative(order: int, s: float, H: float, Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                       left, right) -> np.ndarray:
    """The `order`-th time derivative of the quintic Hermite interpolant of the step from the
    instants `left` to `right` (of H s) at its fraction s."""
    b0, b1, b2 = hermite_basis(order, s)
    c0, c1, c2 = hermite_basis(order, 1.0 - s)
    sign = (-1.0) ** order  # d/ds of g(1 - s)
    value = (b0 * Q[left] + (H * b1) * V[left] + (H ** 2 * b2) * A[left]
             + (sign * c0) * Q[right] - (sign * H * c1) * V[right] + (sign * H ** 2 * c2) * A[right])
    return value / H ** order


def hermite_basis(order: int, s: float) -> tuple[float, float, float]:
    """The quintic Hermite basis of the left end (value, slope, curvature: 1 at s = 0 in its own
    derivative, 0 in the others and at s = 1) and its `order`-th derivative in s."""
    if order == 0:
        return (1 - 10 * s**3 + 15 * s**4 - 6 * s**5, s - 6 * s**3 + 8 * s**4 - 3 * s**5,
                0.5 * (s**2 - 3 * s**3 + 3 * s**4 - s**5))
    if order == 1:
        return (-30 * s**2 + 60 * s**3 - 30 * s**4, 1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
                0.5 * (2 * s - 9 * s**2 + 12 * s**3 - 5 * s**4))
    return (-60 * s + 180 * s**2 - 120 * s**3, -36 * s + 96 * s**2 - 60 * s**3,
            0.5 * (2 - 18 * s + 36 * s**2 - 20 * s**3))
