"""Inverse dynamics of the flexible robot (the paper's section 3) on the KED model.

- driving force method: the KED run along the rigid-IK joint motion of the desired trajectory
  gives the flexible driving moments tau(t), beside the rigid ones;
- modified driving force method: find the commanded pose x_cmd(t) whose rigid-IK joint motion
  brings the platform onto the desired one, r(x_cmd) = x_cmd + z(x_cmd) - x_des = 0, where KED
  gives the elastic pose error z along the rigid motion of x_cmd. The result is the joint motion
  theta*(t) = IK(x_cmd) and the moments tau*(t) that realise it. Three methods solve it:
  * `plain`: the paper's literal fixed-point iteration x_cmd <- x_cmd - r (velocity and
    acceleration likewise with z' and z''). It diverges on the paper case: the error contains the
    robot's modes (6.9-10 Hz), where a change of command changes z by more than itself, so each
    correction grows the error there (measured: x10 per iteration);
  * `filtered`: the same iteration with the correction passed through Q, a zero-phase low-pass
    filter (4th-order Butterworth, forward and backward) with its cutoff at `cutoff_ratio` times
    the robot's first natural frequency: below it the correction contracts (the robustness filter
    of iterative learning control), above it the error stays. The filter needs the signal beyond
    the end of the run, so it runs on the trajectory extended by `extension` seconds;
  * `newton`: Newton-Krylov on the whole band (`ked_method.newton_krylov`).

Every method ends in `finish`, which checks the corrected joint motion against the bound on the
correction (a motor must be able to follow it) and reports its smoothness.

The model is KED of order 1 (`ked`, the paper's linear KED) or 2 (`ked2`, the second-order KED);
every run is counted (`ModelRuns`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planar_robot.dynamics import driving_moments as rigid_moments
from planar_robot.errors import SolverError
from planar_robot.joint_motion import COLUMNS as JOINT_COLUMNS, JointMotion, leg_columns
from planar_robot.kinematics import RigidMotion, inverse_kinematics
from planar_robot.scenario import Scenario
from planar_robot.trajectory import nominal_pose

from .modes import natural_frequencies
from .simulation import KedSolution, simulate_motion
from .terms import Terms

MODEL_ORDERS = {"ked": 1, "ked2": 2}
METHODS = ("newton", "filtered", "plain")
INVERSE_TIME_STEP = 1e-3  # the inverse's internal KED step: KED is converged to ~0.1 % L2 there
INVERSE_INTEGRATOR = "newmark"  # with that step: the inverse's own setting (`ked.integrator` does not change it)
MAX_CORRECTION_RATIO = 0.1  # default bound: peak joint correction / rigid joint stroke


class ModelRuns:
    """KED of a given order along rigid motions, counting the runs and the wall time."""

    def __init__(self, scenario: Scenario, order: int = 1, terms: Terms | None = None):
        if order not in MODEL_ORDERS.values():
            raise ValueError(f"KED order {order!r}: must be one of {sorted(MODEL_ORDERS.values())}")
        self.scenario, self.order, self.terms = scenario, order, terms
        self.count = 0
        self.start = time.perf_counter()

    def __call__(self, motion: RigidMotion) -> KedSolution:
        self.count += 1
        return simulate_motion(self.scenario, motion, self.terms, order=self.order)

    @property
    def wall_time(self) -> float:
        return time.perf_counter() - self.start


@dataclass(frozen=True)
class Iteration:
    """One step of a method: peak predicted pose errors (m, m, rad) over the scenario's duration
    after it, the whole error and the part the method corrects (band_*: below the filter's cutoff,
    or within the Newton method's correction basis), the norm the method drives to zero, the
    Krylov iterations of the step, and the model runs and wall time (s) so far."""

    number: int
    max_dx: float
    max_dy: float
    max_dphi: float
    band_dx: float
    band_dy: float
    band_dphi: float
    residual_norm: float
    krylov_iterations: int
    model_runs: int
    wall_time: float


@dataclass(frozen=True)
class Smoothness:
    """The joint correction theta*(t) - theta_rigid(t) a motor must follow, per joint: its peak
    (rad) and the peak of its angular acceleration (rad/s^2), and the bound on the peak (rad)."""

    peak_correction: np.ndarray
    peak_correction_acceleration: np.ndarray
    bound: np.ndarray

    @property
    def within_bound(self) -> bool:
        return bool(np.all(self.peak_correction <= self.bound))


@dataclass(frozen=True)
class InverseResult:
    """Outcome of an inverse method at the scenario's output times t."""

    t: np.ndarray
    theta: np.ndarray          # corrected joint motion theta*(t), (n, 3)
    tau: np.ndarray            # KED moments of the corrected motion tau*(t)
    tau_flexible: np.ndarray   # driving force method: KED moments along the rigid-IK motion
    tau_rigid: np.ndarray      # rigid-body moments of the desired trajectory
    history: list[Iteration]   # iteration 0 is the driving force method
    status: str                # "converged", "diverged", "stalled", "iteration limit", "not corrected"
                               # (newton: the projection solved, the model's actual error not) or
                               # "correction too large"
    method: str
    model: str
    smoothness: Smoothness
    settings: dict[str, Any] = field(default_factory=dict)
    columns: tuple[str, ...] = tuple(JOINT_COLUMNS)  # the joint-motion file's (theta_i / s_i per leg)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def reason(self) -> str:
        """Why the result is refused (empty when it is not)."""
        if self.status == "correction too large":
            s = self.smoothness
            return (f"the peak joint correction {np.array2string(s.peak_correction, precision=4)} (rad or m, per "
                    f"leg) exceeds the bound {np.array2string(s.bound, precision=4)} "
                    f"({self.settings['max_correction']} of the rigid joint stroke)")
        if self.converged:
            return ""
        if self.status == "not corrected":
            return (f"the {self.method} method solved its projection, but the model's pose error against the "
                    f"nominal trajectory is still {self.settings['error_ratio']:.3g} of the driving force method's "
                    f"(RMS), not below the tolerance {self.settings['tolerance']:g}: the correction basis cannot "
                    "carry it (a finer --spacing)")
        return f"the {self.method} method stopped: {self.status}"

    def joint_motion(self) -> JointMotion:
        return JointMotion(self.t, self.theta, self.columns)


def inverse_scenario(scenario: Scenario, time_step: float = INVERSE_TIME_STEP) -> Scenario:
    """The scenario at the inverse's internal KED step and integrator (`INVERSE_INTEGRATOR`): the
    largest multiple of the scenario's own step that is at most `time_step` and divides the output
    step."""
    h, out = scenario.discretization.time_step, scenario.discretization.output_step
    # k h divides out: k h <= out (a huge time_step clamped first: its ratio to h would overflow)
    k = max(1, min(int(np.floor(min(time_step, out) / h * (1 + 1e-9))), int(round(out / h))))
    while k > 1 and abs(out / (k * h) - round(out / (k * h))) > 1e-9 * out / h:
        k -= 1
    return scenario.with_values({"discretization.time_step": k * h, "ked.integrator": INVERSE_INTEGRATOR})


def driving_force_method(scenario: Scenario, terms: Terms | None = None) -> tuple[RigidMotion, KedSolution]:
    """KED along the rigid inverse kinematics of the desired trajectory (integration times)."""
    t = scenario.integration_times()
    motion = inverse_kinematics(scenario.robot, t, *nominal_pose(scenario.trajectory, t))
    return motion, simulate_motion(scenario, motion, terms)


def peaks(x: np.ndarray) -> np.ndarray:
    return np.max(np.abs(x), axis=0)


def finish(scenario: Scenario, t: np.ndarray, command: list[np.ndarray], solution: KedSolution,
           tau_flexible: np.ndarray, history: list[Iteration], status: str, method: str, model: str,
           max_correction: float, settings: dict[str, Any]) -> InverseResult:
    """The result at the output times from the final command pose (x, x', x'' at times t, covering
    the output times) and its KED run; a converged result whose joint correction exceeds
    `max_correction` times the rigid joint stroke is refused."""
    t_out = scenario.output_times()
    at = np.searchsorted(t, t_out - 1e-9 * t_out[-1])  # output instants are integration instants
    desired = nominal_pose(scenario.trajectory, t_out)
    rigid = inverse_kinematics(scenario.robot, t_out, *desired)
    corrected = inverse_kinematics(scenario.robot, t_out, *(x[at] for x in command))
    stroke = np.ptp(rigid.joint, axis=0)
    smooth = Smoothness(peaks(corrected.joint - rigid.joint), peaks(corrected.joint_dd - rigid.joint_dd),
                        max_correction * stroke)
    if status == "converged" and not smooth.within_bound:
        status = "correction too large"
    return InverseResult(
        t=t_out, theta=corrected.joint, tau=solution.tau[at], tau_flexible=tau_flexible[at],
        tau_rigid=rigid_moments(scenario, rigid), history=history, status=status, method=method,
        model=model, smoothness=smooth, settings={**settings, "max_correction": max_correction},
        columns=tuple(leg_columns(scenario.robot)))


def low_pass(cutoff_hz: float, time_step: float):
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (identity for an infinite cutoff)."""
    if not np.isfinite(cutoff_hz):
        return lambda x: x
    from scipy.signal import butter, sosfiltfilt  # here: scipy.signal takes seconds to import

    sos = butter(4, cutoff_hz, fs=1.0 / time_step, output="sos")
    return lambda x: sosfiltfilt(sos, x, axis=0)


def modified_driving_force_method(scenario: Scenario, tolerance: float = 0.01, max_iterations: int = 12,
                                  cutoff_ratio: float = 0.6, relaxation: float = 1.0, extension: float = 0.5,
                                  terms: Terms | None = None, model: str = "ked",
                                  max_correction: float = MAX_CORRECTION_RATIO,
                                  time_step: float = INVERSE_TIME_STEP) -> InverseResult:
    """The fixed-point iteration on the commanded pose (see the module docstring): `filtered`, or
    `plain` for cutoff_ratio = inf."""
    if not (tolerance > 0 and max_iterations >= 1 and cutoff_ratio > 0 and extension >= 0 and max_correction > 0):
        raise ValueError("tolerance, cutoff_ratio and max_correction must be positive, max_iterations >= 1, "
                         "extension >= 0")
    scenario = inverse_scenario(scenario, time_step)
    duration = scenario.trajectory.duration
    step = scenario.discretization.output_step
    long = scenario.with_values({"trajectory.duration": duration + step * round(extension / step)})
    t = long.integration_times()
    keep = t <= duration + 1e-9 * duration
    cutoff = cutoff_ratio * float(natural_frequencies(scenario, t=0.0, count=1, terms=terms)[0])
    band = low_pass(cutoff, t[1] - t[0])
    run = ModelRuns(long, MODEL_ORDERS[model], terms)
    desired = nominal_pose(long.trajectory, t)
    command = [np.array(x) for x in desired]
    history: list[Iteration] = []
    first_band = None
    status = "iteration limit"
    while True:
        try:
            solution = run(inverse_kinematics(long.robot, t, *command))
        except SolverError:
            if not history:  # the driving force method itself failed: a model failure
                raise
            status = "diverged"  # a correction drove the model out of its range
            break
        if len(history) == 0:
            tau_flexible = solution.tau
        residual = [c + zk - d for c, zk, d in zip(command, (solution.z, solution.z_d, solution.z_dd), desired)]
        update = [band(r) for r in residual]
        corrected = peaks(update[0][keep])
        history.append(Iteration(len(history), *peaks(residual[0][keep]), *corrected,
                                 float(np.sqrt(np.mean(update[0][keep] ** 2))), 0, run.count, run.wall_time))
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
    settings = {"tolerance": tolerance, "max_iterations": max_iterations, "cutoff_ratio": cutoff_ratio,
                "cutoff_hz": cutoff, "relaxation": relaxation, "extension": extension,
                "time_step": scenario.discretization.time_step}
    return finish(scenario, t, command, solution, tau_flexible, history, status,
                  "plain" if not np.isfinite(cutoff_ratio) else "filtered", model, max_correction, settings)
