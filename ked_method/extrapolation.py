"""Richardson extrapolation of KED's Newmark integration (`ked.integrator = "richardson"`).

Average-acceleration Newmark is the trapezoidal rule on (Q, Q'), a symmetric one-step method: at a
fixed instant its global error has an expansion in even powers of the step,
    X_h(t) = X(t) + e2(t) h^2 + O(h^4),
with e2 smooth wherever the solution is. Two runs of the same loop, at h and at 2 h, then give the
fourth-order
    X(t) = X_h(t) + (X_h(t) - X_2h(t)) / 3 + O(h^4)
at the coarse run's instants (the even ones); at the odd instants the correction, e2 h^2 + O(h^4),
is interpolated linearly from its neighbours' (an O(h^4) error again).

A stiff mode the step does not resolve (the links' axial modes under a load applied at t = 0, e.g.
gravity on undeformed links) has no such expansion: the rule's amplification tends to -1 there,
so its transient alternates from step to step, differently in the two runs, and the combination
would keep it for long after Newmark alone has damped it. Both histories are therefore smoothed
first (Lindberg's smoothing of the trapezoidal rule, `smooth`), which removes the alternating part
and keeps an even expansion. The first instant (the given initial state) is not smoothed, so the
correction at the first odd instant is extrapolated from the two even instants after it, as at the
last instant of an odd number of steps.

Every output of a run is combined the same way (the states, the driving moments, ked2's first
pass), so everything read from them stays consistent. On the paper case the extrapolated run at
h = 1e-3 s is within 0.004 % of the converged answer in every channel (Newmark alone at 1e-3 s:
0.23 %, and 0.014 % at 2.5e-4 s): results/ked_step/, tests/test_ked_integrator.py.
"""

from __future__ import annotations

import math

import numpy as np

RICHARDSON_FACTOR = 1.0 / 3.0  # (2^p - 1)^-1 for the order p = 2 of Newmark and steps h, 2 h


def coarse_indices(n_instants: int) -> np.ndarray:
    """The fine run's instants (0, h, ..., (n - 1) h) that the coarse run at 2 h visits: the even ones."""
    return np.arange(0, n_instants, 2)


def smooth(history: np.ndarray, axis: int = 0, end_degree: int = 3) -> np.ndarray:
    """Lindberg's smoothing of a trapezoidal-rule history (instants along `axis`):
    (x_{i-1} + 2 x_i + x_{i+1}) / 4 inside, which removes a (-1)^i component exactly and adds
    h^2 x'' / 4 + O(h^4) to a smooth one (an even expansion still); the first instant (the given
    initial state) as it is, the last extrapolated from the smoothed ones before it by a polynomial
    of `end_degree` (cubic: O(h^4); lower when there are fewer instants)."""
    x = np.asarray(history, float)
    at = instants(x.ndim, axis)
    n = x.shape[axis]
    if n < 3:
        return x.copy()
    out = np.empty_like(x)  # every instant written below: the first copied, the inner ones, the last
    out[at(0)] = x[at(0)]
    inner = out[at(slice(1, -1))]
    np.multiply(x[at(slice(1, -1))], 2.0, out=inner)
    inner += x[at(slice(None, -2))]
    inner += x[at(slice(2, None))]
    inner *= 0.25
    out[at(-1)] = sum(w * out[at(-2 - j)] for j, w in enumerate(end_weights(n, end_degree)))
    return out


def end_weights(n: int, end_degree: int = 3) -> list[float]:
    """`smooth`'s weights of the last instant on the smoothed ones before it, out[-2], out[-3], ...:
    the polynomial of degree min(end_degree, n - 2) through them, extrapolated one step."""
    degree = min(end_degree, n - 2)
    return [float((-1) ** j * math.comb(degree + 1, j + 1)) for j in range(degree + 1)]


def instants(ndim: int, axis: int):
    """Index along `axis` of an array of `ndim` dimensions: at(i) = (:, ..., i, ...)."""
    return lambda index: (slice(None),) * axis + (index,) + (slice(None),) * (ndim - axis - 1)


def check_shapes(fine: np.ndarray, coarse: np.ndarray, axis: int) -> None:
    """Refuse (ValueError) a coarse history that is not at `coarse_indices` of the fine one's instants."""
    expected = list(np.shape(fine))
    expected[axis] = len(coarse_indices(np.shape(fine)[axis]))
    if list(np.shape(coarse)) != expected:
        raise ValueError(f"a coarse history of shape {np.shape(coarse)} does not match the fine one "
                         f"{np.shape(fine)} (every other instant along axis {axis})")


def extrapolate(fine: np.ndarray, coarse: np.ndarray, axis: int = 0, overwrite: bool = False) -> np.ndarray:
    """The Richardson-extrapolated history from the run at h (`fine`, its instants along `axis`)
    and the run at 2 h (`coarse`, at `coarse_indices` of the fine instants), both smoothed: by the
    compiled loop's `richardson` in one pass (the temporaries of `reference_extrapolate`, the same
    operations in numpy, cost five times as much), bit for bit the same. overwrite: into `fine`
    itself when it is a C-contiguous float array (a run's history its caller reads no more: no
    fresh pages to fault in), returned."""
    from .kernel import load_time_loop

    check_shapes(fine, coarse, axis)
    in_place = (overwrite and isinstance(fine, np.ndarray) and fine.dtype == np.float64
                and fine.flags.c_contiguous and fine.flags.writeable)
    fine, coarse = (np.ascontiguousarray(x, dtype=float) for x in (fine, coarse))
    shape = fine.shape
    n, m = shape[axis], coarse.shape[axis]
    outer, inner = math.prod(shape[:axis]), math.prod(shape[axis + 1:])
    weights = [np.array(end_weights(k) if k >= 3 else [0.0]) for k in (n, m)]
    out = fine if in_place else np.empty(shape)
    load_time_loop().richardson(fine.reshape(outer, n, inner), coarse.reshape(outer, m, inner),
                                RICHARDSON_FACTOR, *weights, out.reshape(outer, n, inner))
    return out


def reference_extrapolate(fine: np.ndarray, coarse: np.ndarray, axis: int = 0) -> np.ndarray:
    """`extrapolate` in numpy (its check, and its definition: `smooth`, the difference at the even
    instants, the correction interpolated onto the odd ones)."""
    n = np.shape(fine)[axis]
    check_shapes(fine, coarse, axis)
    at = instants(np.ndim(fine), axis)
    out = smooth(fine, axis)
    even = smooth(coarse, axis)  # in place from here on (the same values, fewer large temporaries)
    np.subtract(out[at(slice(None, None, 2))], even, out=even)
    even *= RICHARDSON_FACTOR                          # e2 h^2 + O(h^4) at the even instants
    m = even.shape[axis]
    if n % 2 == 0 and n > 1:  # the last instant is odd: beyond the last coarse one (linear)
        out[at(-1)] += 1.5 * even[at(-1)] - 0.5 * even[at(-2)] if m > 1 else even[at(-1)]
    if m > 1:                 # the odd instants between two even ones: the mean of theirs
        mean = np.add(even[at(slice(None, -1))], even[at(slice(1, None))])
        mean *= 0.5
        out[at(slice(1, 2 * m - 1, 2))] += mean
    if m > 2:   # beside the unsmoothed initial instant: from the two even instants after it instead
        out[at(1)] += (1.5 * even[at(1)] - 0.5 * even[at(2)]) - 0.5 * (even[at(0)] + even[at(1)])
    out[at(slice(None, None, 2))] += even
    return out
