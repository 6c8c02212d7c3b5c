"""The paper's Kineto-Elastodynamics (KED) model (SPEC section 7) of the flexible planar parallel
robot on any legs (SPEC section 10: RRR or PRR mixed freely, each link flexible or rigid; the
paper's 3-RRR by default).

Timoshenko elements in the frames of the links' nominal rigid motion, the kinematic and dynamic
constraint conditions of the platform, the system equations in independent coordinates and a
fixed-step Newmark integrator from rest. Does not import `reference_exudyn`.

Public API:
- `simulate(scenario, joint_motion=None, terms=None, order=1) -> Response` at
  scenario.output_times() (order 2: the second-order model `ked2`, `ked_method.second_order`),
  with the strain-gauge channels of its flexible links (`ked_method.gauges`);
- `simulate_motion(scenario, motion, terms=None, order=1) -> KedSolution` along a given
  `RigidMotion` (z, z', z'' and the driving forces, moments or rail forces, at the integration times);
- `natural_frequencies(scenario, t=0.0, count=10) -> np.ndarray` (Hz, actuators locked);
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
             terms: Terms | None = None, order: int = 1) -> Response:
    """KED response of the scenario (SPEC section 4 table) driven by the rigid IK of its
    trajectory or by `joint_motion`; errors are actual minus the nominal trajectory; the gauges
    of every link (`planar_robot.gauges`). order 1: the paper's linear KED (`ked`); 2: the
    second-order KED (`ked2`)."""
    from planar_robot.kinematics import commanded_motion
    from planar_robot.response import Response, pose_errors

    from .gauges import strain_gauges

    t = scenario.integration_times()
    motion = commanded_motion(scenario, t, joint_motion)
    sol = simulate_motion(scenario, motion, terms, order=order)
    t_out = scenario.output_times()
    actual = motion.pose + sol.z  # the rigid pose of the commanded motion plus the elastic error

    def sample(X: np.ndarray) -> np.ndarray:  # output instants are integration instants
        return np.column_stack([np.interp(t_out, t, X[:, j]) for j in range(X.shape[1])])

    # the gauges after the loop, from the stored states at the output instants only
    idx = np.rint(t_out / (t[1] - t[0])).astype(int)
    gauges = strain_gauges(scenario, motion, sol.Q[idx], idx, terms=terms,
                           eps1=None if sol.eps1 is None else sol.eps1[idx], Q1=None if sol.Q1 is None else sol.Q1[idx])
    return Response.from_errors(t_out, pose_errors(scenario, t_out, sample(actual)), sample(sol.tau), gauges)
