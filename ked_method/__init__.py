"""The paper's Kineto-Elastodynamics (KED) model of the flexible 3-RRR (SPEC section 7).

Timoshenko elements in the frames of the links' nominal rigid motion, the kinematic and dynamic
constraint conditions of the platform, the system equations in independent coordinates and a
fixed-step Newmark integrator from rest. Does not import `reference_exudyn`.

Public API:
- `simulate(scenario, joint_motion=None, terms=None, order=1) -> Response` at
  scenario.output_times() (order 2: the second-order model `ked2`, `ked_method.second_order`),
  with the strain-gauge channels of its six links (`ked_method.gauges`);
- `simulate_motion(scenario, motion, terms=None, order=1) -> KedSolution` along a given
  `RigidMotion` (z, z', z'' and the driving moments at the integration times);
- `natural_frequencies(scenario, t=0.0, count=10) -> np.ndarray` (Hz, motors locked);
- `Terms`: the switches of the coupling terms.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .modes import natural_frequencies
from .simulation import KedSolution, simulate_motion
from .terms import Terms

if TYPE_CHECKING:
    from planar_robot.joint_motion import JointMotion
    from planar_robot.response import Response
    from planar_robot.scenario import Scenario

__all__ = ["simulate", "simulate_motion", "natural_frequencies", "KedSolution", "Terms"]


def simulate(scenario: Scenario, joint_motion: JointMotion | None = None,
             terms: Terms | None = None, order: int = 1, estimate: bool = False) -> Response:
    """KED response of the scenario (SPEC section 4 table) driven by the rigid IK of its
    trajectory or by `joint_motion`; errors are actual minus the nominal trajectory; the gauges
    of every link (`planar_robot.gauges`). order 1: the paper's linear KED (`ked`); 2: the
    second-order KED (`ked2`). estimate: the response carries the run's estimate of its own
    discrepancy against the nonlinear reference (`Response.estimate`, `ked_method.estimate`;
    a `ked` run then runs the second pass too, its response unchanged)."""
    from dataclasses import replace

    from planar_robot.dynamics import driving_moments as rigid_moments
    from planar_robot.kinematics import commanded_motion
    from planar_robot.response import Response, pose_errors
    from planar_robot.discrepancy import estimated_channels

    from .axial_force import motion_at
    from .estimate import estimate as estimate_of, series_ratio
    from .gauges import strain_gauges
    from .layout import build_robot, modes_of
    from .terms import terms_from_section

    if order not in (1, 2):
        raise ValueError(f"KED order must be 1 (ked) or 2 (ked2), not {order!r}")
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t, joint_motion)
    sol = simulate_motion(scenario, motion, terms, order=2 if estimate else order, with_first=estimate)
    t_out = scenario.output_times()
    # output instants are integration instants
    idx = np.rint(t_out / (t[1] - t[0])).astype(int)

    def sample(X: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t_out, t, X[:, j]) for j in range(X.shape[1])])

    def response(z: np.ndarray, tau: np.ndarray, Q: np.ndarray, eps1, Q1) -> Response:
        """The response of one solution; the gauges from its stored states at the output instants."""
        gauges = strain_gauges(scenario, motion, Q[idx], idx, terms=terms,
                               eps1=None if eps1 is None else eps1[idx], Q1=None if Q1 is None else Q1[idx])
        # the rigid pose of the commanded motion plus the elastic error
        return Response.from_errors(t_out, pose_errors(scenario, t_out, sample(motion.pose + z)), sample(tau), gauges)

    if not estimate:
        return response(sol.z, sol.tau, sol.Q, sol.eps1, sol.Q1)
    both = response(sol.z, sol.tau, sol.Q, sol.eps1, sol.Q1)
    model = build_robot(scenario, terms_from_section(scenario.ked) if terms is None else terms, modes_of(scenario))
    first = response(sol.X1[0][:, model.z_columns], sol.tau1, sol.X1[0], None, None)
    # the rigid model's response (its moments give the oscillating part tau - tau_rigid) from this motion
    rigid = Response.from_errors(t_out, first.errors * 0.0, rigid_moments(scenario, motion_at(motion, idx)))
    c1, c12 = estimated_channels(first, rigid), estimated_channels(both, rigid)
    found = estimate_of(order, c1, {c: c12[c] - c1[c] for c in c1}, series_ratio(model, motion, sol.X1, sol.X))
    return replace(first if order == 1 else both, estimate=found)
