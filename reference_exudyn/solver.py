"""Running the Exudyn model: solver settings, the time integration with its success check, and the
conversion of the sensors into the response table of SPEC section 4.

Integrator: Exudyn's implicit generalized-alpha (index 3) at a fixed step (no adaptive step, so a
convergence study really compares the steps it names). Newton tolerances come from the scenario's
`[exudyn]` section: the stiff axial direction of the links leaves round-off residuals near 1e-8,
which Exudyn's default absolute tolerance (1e-10) never reaches, even at rest.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import exudyn as exu

from planar3rrr.kinematics import commanded_motion
from planar3rrr.response import Response, pose_errors
from planar3rrr.scenario import Scenario
from reference_exudyn.drive import TableDrive, make_symbolic_offset, symbolic_available
from reference_exudyn.model import Model, build_model


class SolverError(RuntimeError):
    """Exudyn did not complete a solve; the message names the time reached."""

    def __init__(self, message: str, time_reached: float | None = None) -> None:
        super().__init__(message)
        self.time_reached = time_reached


DRIVES = ("auto", "symbolic", "python")


@dataclass
class RunResult:
    """Raw histories of one run on the integration grid, plus how it was run."""

    t: np.ndarray            # (n,) integration instants where sensors were recorded
    pose: np.ndarray         # (n,3) actual pose of P
    tau: np.ndarray          # (n,3) moment each motor applies to its active link (ccw +)
    root_angle: np.ndarray   # (n,3) angle of the active link's root tangent
    time_step: float
    elements_per_link: int
    links: str
    drive: str
    wall_time: float         # seconds spent in the time integration


def simulation_settings(scenario: Scenario, time_step: float, end_time: float) -> Any:
    """Generalized-alpha settings for this problem (fixed step, tolerances from `[exudyn]`)."""
    ex = scenario.exudyn
    s = exu.SimulationSettings()
    ti = s.timeIntegration
    ti.endTime = end_time
    ti.numberOfSteps = max(1, int(round(end_time / time_step)))
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ti.newton.absoluteTolerance = ex.newton_absolute_tolerance
    ti.newton.relativeTolerance = ex.newton_relative_tolerance
    ti.generalizedAlpha.spectralRadius = ex.spectral_radius
    s.solution.file.write = False
    s.solution.sensors.writePeriod = time_step  # every step; resampled to the output grid later
    s.show.computationTime = False
    return s


def solve_dynamic(model: Model, settings: Any, what: str = "time integration") -> float:
    """Run the generalized-alpha integration; raise SolverError naming the time reached on failure.
    Returns the wall time."""
    start = time.perf_counter()
    end = settings.timeIntegration.endTime
    err: BaseException | None = None
    try:
        ok = model.mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha)
    except (exu.SolverError, RuntimeError) as e:  # Exudyn raises on some failures, returns False on others
        ok, err = False, e
    wall = time.perf_counter() - start
    reached = float(model.mbs.systemData.GetTime())
    if not ok or reached < end - 1e-9 * max(1.0, end):
        detail = f" ({err})" if err is not None else ""
        raise SolverError(
            f"Exudyn {what} failed at t = {reached:.6g} s of {end:.6g} s ({model.links} links, "
            f"h = {settings.timeIntegration.endTime / settings.timeIntegration.numberOfSteps:.3g} s){detail}",
            time_reached=reached)
    return wall


def _drive_functions(scenario: Scenario, model_mbs: Any, joint_motion: Any, drive: str,
                     time_step: float) -> tuple[list, str]:
    """Per chain (offset, offset_t) functions for the motor joints, and the drive actually used."""
    if drive == "auto":
        drive = "symbolic" if symbolic_available(scenario, joint_motion) else "python"
    if drive == "symbolic":
        if not symbolic_available(scenario, joint_motion):
            raise ValueError("the symbolic drive exists only for the circle trajectory without a joint-motion file")
        from exudyn.advancedUtilities import CreateSymbolicUserFunction

        funcs = []
        for i in range(3):
            # recorded once; the returned object must stay alive as long as the system
            sym = CreateSymbolicUserFunction(model_mbs, make_symbolic_offset(scenario, i),
                                             "offsetUserFunction", itemTypeName="ObjectJointGeneric")
            funcs.append((sym, 0))  # index-3 generalized-alpha never asks for the rate
        return funcs, drive
    if drive == "python":
        t_grid = scenario.integration_times(time_step)
        motion = commanded_motion(scenario, t_grid, joint_motion)
        table = TableDrive(motion.theta, motion.theta_d, time_step)
        return [(table.offset_function(i), table.offset_rate_function(i)) for i in range(3)], drive
    raise ValueError(f"drive must be one of {DRIVES}, got {drive!r}")


def run(scenario: Scenario, joint_motion: Any = None, links: str = "ancf", *, drive: str = "auto",
        time_step: float | None = None, elements_per_link: int | None = None,
        end_time: float | None = None) -> RunResult:
    """Simulate the robot driven along the commanded joint motion; histories on the integration grid.

    Defaults: `[exudyn] time_step`, `[discretization] elements_per_link`, the scenario's duration."""
    h = scenario.exudyn.time_step if time_step is None else float(time_step)
    T = scenario.trajectory.duration if end_time is None else float(end_time)
    start = commanded_motion(scenario, np.array([0.0]), joint_motion)
    # symbolic functions are recorded against a MainSystem: build the drive after the system exists
    holder: dict = {}

    def drive_factory(mbs: Any) -> list:
        funcs, holder["drive"] = _drive_functions(scenario, mbs, joint_motion, drive, h)
        return funcs

    model = build_model(scenario, start, links=links, elements_per_link=elements_per_link,
                        drive=drive_factory)
    settings = simulation_settings(scenario, h, T)
    wall = solve_dynamic(model, settings)
    return _collect(model, h, holder["drive"], wall)


def _collect(model: Model, h: float, drive: str, wall: float) -> RunResult:
    mbs = model.mbs
    pos = mbs.GetSensorStoredData(model.sensors["position"])
    rot = mbs.GetSensorStoredData(model.sensors["rotation"])
    t = pos[:, 0]
    pose = np.column_stack([pos[:, 1], pos[:, 2], rot[:, -1]])
    # TorqueLocal is the joint's moment on its first marker (ground); the motor's moment on the
    # link is its opposite (checked against a static tip load and the rigid inverse dynamics)
    tau = np.column_stack([-mbs.GetSensorStoredData(s)[:, 3] for s in model.sensors["torque"]])
    roots = []
    for i, s in enumerate(model.sensors["root"]):
        d = mbs.GetSensorStoredData(s)
        if model.links == "ancf":  # displacement of the slope from its reference (cos, sin) theta0
            th0 = model.theta0[i]
            ang = np.arctan2(math.sin(th0) + d[:, 4], math.cos(th0) + d[:, 3])
            ang = th0 + np.unwrap(ang - th0)
        else:
            ang = d[:, -1]
        roots.append(ang)
    return RunResult(t=t, pose=pose, tau=tau, root_angle=np.column_stack(roots), time_step=h,
                     elements_per_link=model.elements_per_link, links=model.links, drive=drive,
                     wall_time=wall)


def resample(run_result: RunResult, t_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose and moments at the output instants (linear interpolation; exact when the output grid
    is a subset of the integration grid, the usual case)."""
    t = run_result.t
    if t_out[-1] > t[-1] + 1e-9:
        raise SolverError(f"results end at t = {t[-1]:.6g} s, before the last output instant {t_out[-1]:.6g} s",
                          time_reached=float(t[-1]))
    pose = np.column_stack([np.interp(t_out, t, run_result.pose[:, k]) for k in range(3)])
    tau = np.column_stack([np.interp(t_out, t, run_result.tau[:, k]) for k in range(3)])
    return pose, tau


def simulate(scenario: Scenario, joint_motion: Any = None, links: str = "ancf", **options: Any) -> Response:
    """The response table (SPEC section 4) of the Exudyn model with `links` in {"ancf", "ge", "rigid"},
    sampled at `scenario.output_times()`; errors are actual minus the scenario's nominal pose.
    `options` go to `run` (drive, time_step, elements_per_link)."""
    result = run(scenario, joint_motion, links, **options)
    t_out = scenario.output_times()
    pose, tau = resample(result, t_out)
    return Response.from_errors(t_out, pose_errors(scenario, t_out, pose), tau)
