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

import numpy as np

RICHARDSON_FACTOR = 1.0 / 3.0  # (2^p - 1)^-1 for the order p = 2 of Newmark and steps h, 2 h


def coarse_indices(n_instants: int) -> np.ndarray:
    """The fine run's instants (0, h, ..., (n - 1) h) that the coarse run at 2 h visits: the even ones."""
    return np.arange(0, n_instants, 2)


def smooth(history: np.ndarray) -> np.ndarray:
    """Lindberg's smoothing of a trapezoidal-rule history (instants along axis 0):
    (x_{i-1} + 2 x_i + x_{i+1}) / 4 inside, which removes a (-1)^i component exactly and adds
    h^2 x'' / 4 + O(h^4) to a smooth one (an even expansion still); the first instant (the given
    initial state) as it is, the last extrapolated from the three smoothed before it."""
    out = np.array(history, float)
    if len(out) < 3:
        return out
    out[1:-1] = 0.25 * (history[:-2] + 2.0 * history[1:-1] + history[2:])
    out[-1] = (4.0 * out[-2] - 6.0 * out[-3] + 4.0 * out[-4] - out[-5] if len(out) > 4 else
               3.0 * out[-2] - 3.0 * out[-3] + out[-4] if len(out) > 3 else 2.0 * out[-2] - out[-3])
    return out


def extrapolate(fine: np.ndarray, coarse: np.ndarray, axis: int = 0) -> np.ndarray:
    """The Richardson-extrapolated history from the run at h (`fine`, its instants along `axis`)
    and the run at 2 h (`coarse`, at `coarse_indices` of the fine instants), both smoothed."""
    if axis:
        return np.moveaxis(extrapolate(np.moveaxis(fine, axis, 0), np.moveaxis(coarse, axis, 0)), 0, axis)
    n = np.shape(fine)[0]
    if np.shape(coarse)[0] != len(coarse_indices(n)) or np.shape(coarse)[1:] != np.shape(fine)[1:]:
        raise ValueError(f"a coarse history of shape {np.shape(coarse)} does not match the fine one "
                         f"{np.shape(fine)} (every other instant)")
    fine, coarse = smooth(fine), smooth(coarse)
    even = RICHARDSON_FACTOR * (fine[::2] - coarse)   # e2 h^2 + O(h^4) at the even instants
    correction = np.empty_like(fine)
    correction[::2] = even
    inner = len(even) - 1                              # odd instants between two even ones
    correction[1:2 * inner:2] = 0.5 * (even[:-1] + even[1:])
    if len(even) > 2:   # beside the unsmoothed initial instant: from the two even instants after it
        correction[1] = 1.5 * even[1] - 0.5 * even[2]
    if n % 2 == 0 and n > 1:  # the last instant is odd: beyond the last coarse one
        correction[-1] = 1.5 * even[-1] - 0.5 * even[-2] if len(even) > 1 else even[-1]
    return fine + correction
