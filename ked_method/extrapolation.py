"""Richardson extrapolation of KED's Newmark integration (`ked.integrator = "richardson"`).

Average-acceleration Newmark is the trapezoidal rule on (Q, Q'), a symmetric one-step method: at a
fixed instant its global error has an expansion in even powers of the step,
    X_h(t) = X(t) + e2(t) h^2 + O(h^4),
with e2 smooth wherever the solution is (the consistent start at rest, the smooth rigid motion).
Two runs of the same loop, at h and at 2 h, then give the fourth-order
    X(t) = X_h(t) + (X_h(t) - X_2h(t)) / 3 + O(h^4)
at the coarse run's instants (the even ones). At the odd instants the correction, e2 h^2 + O(h^4),
is the mean of its two neighbours' (linear interpolation of the smooth e2 over 2 h: an O(h^4)
error again); after the last coarse instant (an odd number of steps) it is extrapolated linearly.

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


def extrapolate(fine: np.ndarray, coarse: np.ndarray, axis: int = 0) -> np.ndarray:
    """The Richardson-extrapolated history from the run at h (`fine`, its instants along `axis`)
    and the run at 2 h (`coarse`, at `coarse_indices` of the fine instants)."""
    if axis:
        return np.moveaxis(extrapolate(np.moveaxis(fine, axis, 0), np.moveaxis(coarse, axis, 0)), 0, axis)
    fine, coarse = np.asarray(fine, float), np.asarray(coarse, float)
    n = fine.shape[0]
    if coarse.shape[0] != len(coarse_indices(n)) or coarse.shape[1:] != fine.shape[1:]:
        raise ValueError(f"a coarse history of shape {coarse.shape} does not match the fine one {fine.shape} "
                         "(every other instant)")
    even = RICHARDSON_FACTOR * (fine[::2] - coarse)   # e2 h^2 + O(h^4) at the even instants
    correction = np.empty_like(fine)
    correction[::2] = even
    correction[1:-1:2] = 0.5 * (even[:-1] + even[1:])[: len(correction[1:-1:2])]
    if n % 2 == 0 and n > 1:  # the last instant is odd: beyond the last coarse one
        correction[-1] = even[-1] + 0.5 * (even[-1] - even[-2]) if len(even) > 1 else even[-1]
    return fine + correction
