"""The response table of a KED solution (docs/reference/files.md): its platform errors, driving moments and
strain gauges at the scenario's output instants, for the run itself and for its estimate."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planar_robot.response import Response, pose_errors

from .gauges import strain_gauges

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.kinematics import RigidMotion

    from .terms import Terms


def solution_response(scenario: Scenario, motion: RigidMotion, z: np.ndarray, tau: np.ndarray, Q: np.ndarray,
                      eps1: np.ndarray | None, Q1: np.ndarray | None, terms: Terms | None = None,
                      deviation: np.ndarray | None = None) -> Response:
    """The response (at the output instants) of a solution along `motion` (z, tau, Q at its
    instants; ked2's first-pass eps1 and Q1, or None; a servo's joint deviations e, or None); the
    gauges from the states at the output instants only, which are instants of the motion."""
    t, t_out = motion.t, scenario.output_times()
    idx = np.rint(t_out / (t[1] - t[0])).astype(int)

    def sample(X: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t_out, t, X[:, j]) for j in range(X.shape[1])])

    gauges = strain_gauges(scenario, motion, rows_at(Q, idx), idx, terms=terms,
                           eps1=None if eps1 is None else rows_at(eps1, idx), Q1=None if Q1 is None else rows_at(Q1, idx))
    # the rigid pose of the commanded motion plus the elastic error
    return Response.from_errors(t_out, pose_errors(scenario, t_out, sample(motion.pose + z)), sample(tau), gauges,
                                None if deviation is None else sample(deviation))


def rows_at(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """x[idx] (rows at the instants idx); every instant in order: x itself (read only, so the copy
    of a whole history would only cost)."""
    return x if len(idx) == len(x) and np.array_equal(idx, np.arange(len(x))) else x[idx]
