"""Inverse dynamics of the flexible robot (the paper's section 3) on the KED model.

- driving force method: the KED run along the rigid-IK joint motion of the desired trajectory
  gives the flexible driving moments tau(t), beside the rigid ones;
- modified driving force method: iterate on the commanded pose x_cmd (start: the desired x_des).
  Run KED along the rigid motion of x_cmd; the platform then reaches x_cmd + z; correct
  x_cmd <- x_cmd - Q(x_cmd + z - x_des), the velocity and acceleration likewise with z' and z''
  (KED gives them at every step). The result is the joint motion theta*(t) = IK(x_cmd) and the
  moments tau*(t) that realise it.

Q is a zero-phase low-pass filter (4th-order Butterworth, forward and backward) with its cutoff at
`cutoff_ratio` times the robot's first natural frequency. Without it (cutoff_ratio = inf) the
iteration is the paper's literal one, and it diverges on the paper case: the error contains the
robot's modes (6.9-10 Hz), where a change of command changes z by more than itself, so each
correction grows the error there (measured: x10 per iteration). Below the first natural frequency
the correction contracts; this is the robustness filter of iterative learning control. The filter
needs the signal beyond the end of the run, so the iteration runs on the trajectory extended by
`extension` seconds and the result is cut back to the scenario's duration.

The iteration stops when the error it corrects (the filtered residual) is below `tolerance` times
its value for the driving force method (converged), when it grows beyond that value (diverged),
or after `max_iterations` corrections. The error left above the cutoff is reported, not hidden.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from planar3rrr.dynamics import driving_moments as rigid_moments
from planar3rrr.errors import SolverError
from planar3rrr.joint_motion import JointMotion
from planar3rrr.kinematics import RigidMotion, inverse_kinematics
from planar3rrr.scenario import Scenario
from planar3rrr.trajectory import nominal_pose

from .robot import KedSolution, natural_frequencies, simulate_motion
from .terms import Terms


@dataclass(frozen=True)
class Iteration:
    """Peak predicted pose errors (m, m, rad) after one KED run, over the scenario's duration:
    the whole error and the part below the cutoff (the part the iteration corrects)."""

    number: int
    max_dx: float
    max_dy: float
    max_dphi: float
    band_dx: float
    band_dy: float
    band_dphi: float


@dataclass(frozen=True)
class InverseResult:
    """Outcome of the modified driving force method at the integration times t."""

    t: np.ndarray
    theta: np.ndarray          # corrected joint motion theta*(t), (n, 3)
    tau: np.ndarray            # KED moments of the corrected motion tau*(t)
    tau_flexible: np.ndarray   # driving force method: KED moments along the rigid-IK motion
    tau_rigid: np.ndarray      # rigid-body moments of the desired trajectory
    history: list[Iteration]   # iteration 0 is the driving force method
    status: str                # "converged", "diverged" or "iteration limit"
    cutoff_hz: float
    tolerance: float
    max_iterations: int

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def joint_motion(self) -> JointMotion:
        return JointMotion(self.t, self.theta)


def driving_force_method(scenario: Scenario, terms: Terms | None = None) -> tuple[RigidMotion, KedSolution]:
    """KED along the rigid inverse kinematics of the desired trajectory (integration times)."""
    t = scenario.integration_times()
    motion = inverse_kinematics(scenario.robot, t, *nominal_pose(scenario.trajectory, t))
    return motion, simulate_motion(scenario, motion, terms)


def low_pass(cutoff_hz: float, time_step: float):
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (identity for an infinite cutoff)."""
    if not np.isfinite(cutoff_hz):
        return lambda x: x
    sos = butter(4, cutoff_hz, fs=1.0 / time_step, output="sos")
    return lambda x: sosfiltfilt(sos, x, axis=0)


def modified_driving_force_method(scenario: Scenario, tolerance: float = 0.01, max_iterations: int = 12,
                                  cutoff_ratio: float = 0.6, relaxation: float = 1.0, extension: float = 0.5,
                                  terms: Terms | None = None) -> InverseResult:
    """Iterate on the commanded pose (see the module docstring)."""
    if not (tolerance > 0 and max_iterations >= 1 and cutoff_ratio > 0 and extension >= 0):
        raise ValueError("tolerance and cutoff_ratio must be positive, max_iterations >= 1, extension >= 0")
    duration = scenario.trajectory.duration
    step = scenario.discretization.output_step
    long = scenario.with_values({"trajectory.duration": duration + step * round(extension / step)})
    t = long.integration_times()
    keep = t <= duration + 1e-9 * duration
    cutoff = cutoff_ratio * float(natural_frequencies(scenario, t=0.0, count=1, terms=terms)[0])
    band = low_pass(cutoff, t[1] - t[0])
    desired = nominal_pose(long.trajectory, t)
    command = [np.array(x) for x in desired]
    history: list[Iteration] = []
    first_band = None
    status = "iteration limit"
    while True:
        try:
            motion_k = inverse_kinematics(long.robot, t, *command)
            solution_k = simulate_motion(long, motion_k, terms)
        except SolverError:
            if not history:  # the driving force method itself failed: a model failure
                raise
            status = "diverged"  # a correction drove the model out of its range
            break
        motion, solution = motion_k, solution_k
        if len(history) == 0:
            tau_flexible = solution.tau
        residual = [c + zk - d for c, zk, d in zip(command, (solution.z, solution.z_d, solution.z_dd), desired)]
        update = [band(r) for r in residual]
        whole = np.max(np.abs(residual[0][keep]), axis=0)
        corrected = np.max(np.abs(update[0][keep]), axis=0)
        history.append(Iteration(len(history), *whole, *corrected))
        if first_band is None:
            first_band = np.maximum(corrected, np.finfo(float).tiny)
        if not np.all(np.isfinite(corrected)) or np.any(corrected > first_band):
            status = "diverged"
            break
        if np.all(corrected <= tolerance * first_band):
            status = "converged"
            break
        if len(history) > max_iterations:
            break
        command = [c - relaxation * u for c, u in zip(command, update)]
    rigid = inverse_kinematics(long.robot, t[keep], *(x[keep] for x in desired))
    return InverseResult(
        t=t[keep], theta=motion.theta[keep], tau=solution.tau[keep], tau_flexible=tau_flexible[keep],
        tau_rigid=rigid_moments(long, rigid), history=history, status=status, cutoff_hz=cutoff,
        tolerance=tolerance, max_iterations=max_iterations,
    )
