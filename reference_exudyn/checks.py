"""Element checks of the Exudyn links on their own: one link clamped by the robot's motor joint
(locked) under a static tip load, or pinned at both ends (a PRR leg's link) under a uniform
transverse load, built by the same code as the robot's links.

Used by the tests against P L^3 / (3 EI) (ANCF, Euler-Bernoulli) and
P L^3 / (3 EI) + P L / (kappa G A) (geometrically exact, shear-deformable), against the simply
supported beam's 5 q L^4 / (384 EI) + q L^2 / (8 kappa G A), against the clamped beam's natural
frequencies (the eigenvalue path with the constraint projection), and against the creep of a
Kelvin-Voigt bar under a ramped axial load (the axial damping beta EA).
"""
from __future__ import annotations

import math

import numpy as np

import exudyn as exu
from exudyn.itemInterface import LoadForceVector

from planar_robot.scenario import Scenario
from reference_exudyn.model import _Builder, default_elements


def solve(solver, settings, what: str) -> None:
    """Run one of Exudyn's solvers; a failure is a SolverError naming `what`."""
    from reference_exudyn.solver import SolverError

    try:
        ok = solver(settings)
    except (exu.SolverError, RuntimeError) as err:
        raise SolverError(f"Exudyn {what} failed ({err})") from None
    if not ok:
        raise SolverError(f"Exudyn {what} failed")


def static_cantilever(scenario: Scenario, links: str = "ancf", length: float | None = None,
                      load: float = 1e-3, elements: int | None = None, angle: float = 0.0) -> float:
    """Tip deflection (m, along the load) of one link clamped at the origin at `angle`, under a
    transverse tip load `load` (N), solved by Exudyn's static solver with the scenario's Newton
    tolerances. Link section and material from `scenario.links`."""
    if links not in ("ancf", "ge"):
        raise ValueError("static_cantilever: links must be 'ancf' or 'ge'")
    length = scenario.robot.legs[0].link_lengths[0] if length is None else length
    if elements is None:
        elements = default_elements(scenario, links)
    b = _Builder(scenario, links, elements)
    link = b.add_link(np.zeros(2), angle, length)
    b.add_motor(np.zeros(2), angle, link["root_rigid"])
    normal = np.array([-math.sin(angle), math.cos(angle)])
    b.mbs.AddLoad(LoadForceVector(markerNumber=link["tip_pos"], loadVector=[load * normal[0], load * normal[1], 0.0]))
    b.mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.staticSolver.newton.absoluteTolerance = scenario.exudyn.newton_absolute_tolerance
    settings.staticSolver.newton.relativeTolerance = scenario.exudyn.newton_relative_tolerance
    settings.staticSolver.verboseMode = 0
    settings.solution.file.write = False  # no solution/ folder in the working directory
    solve(b.mbs.SolveStatic, settings, f"static solve of the {links} cantilever")
    tip = link["nodes"][-1]
    displacement = np.asarray(b.mbs.GetNodeOutput(tip, exu.OutputVariableType.Displacement))[:2]
    return float(displacement @ normal)


def simply_supported_deflection(scenario: Scenario, links: str = "ancf", length: float | None = None,
                                load: float = 0.1, elements: int | None = None) -> float:
    """Mid-span deflection (m, along the load) of one link along x pinned at the origin and on a
    roller at its tip (the transverse coordinate of the tip node held), under a uniform transverse
    load `load` (N/m, as a body load on the elements), without lumped masses, by Exudyn's static
    solver with the scenario's Newton tolerances. Section and material from `scenario.links`;
    `elements` must be even (a node at mid-span)."""
    from exudyn.itemInterface import CoordinateConstraint, MarkerBodyPosition, MarkerNodeCoordinate, NodePointGround

    if links not in ("ancf", "ge"):
        raise ValueError("simply_supported_deflection: links must be 'ancf' or 'ge'")
    length = scenario.robot.legs[0].link_lengths[0] if length is None else length
    elements = default_elements(scenario, links) if elements is None else elements
    if elements % 2:
        raise ValueError(f"simply_supported_deflection: elements must be even, got {elements}")
    # the load as gravity across the link: the builder's own body loads
    g = -load / scenario.links.mass_per_length
    b = _Builder(scenario.with_values({"robot.lumped_mass": 0.0, "gravity.vector": [0.0, g]}), links, elements)
    link = b.add_link(np.zeros(2), 0.0, length)
    mbs = b.mbs
    b.pin(mbs.AddMarker(MarkerBodyPosition(bodyNumber=b.ground, localPosition=[0.0, 0.0, 0.0])), link["root_pos"])
    roller = mbs.AddNode(NodePointGround(referenceCoordinates=[length, 0.0, 0.0]))
    mbs.AddObject(CoordinateConstraint(markerNumbers=[
        mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=roller, coordinate=1)),
        mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=link["nodes"][-1], coordinate=1))]))
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.staticSolver.newton.absoluteTolerance = scenario.exudyn.newton_absolute_tolerance
    settings.staticSolver.newton.relativeTolerance = scenario.exudyn.newton_relative_tolerance
    settings.staticSolver.verboseMode = 0
    settings.solution.file.write = False
    solve(mbs.SolveStatic, settings, f"static solve of the simply supported {links} link")
    mid = link["nodes"][elements // 2]
    return float(-np.asarray(mbs.GetNodeOutput(mid, exu.OutputVariableType.Displacement))[1])


def cantilever_frequencies(scenario: Scenario, links: str = "ancf", length: float | None = None,
                           elements: int | None = None, count: int = 3) -> np.ndarray:
    """Lowest natural frequencies (Hz) of one link clamped by the locked motor joint, without lumped
    masses, from Exudyn's constrained eigenvalue solver (the path `natural_frequencies` uses)."""
    if links not in ("ancf", "ge"):
        raise ValueError("cantilever_frequencies: links must be 'ancf' or 'ge'")
    length = scenario.robot.legs[0].link_lengths[0] if length is None else length
    elements = default_elements(scenario, links) if elements is None else elements
    bare = scenario.with_values({"robot.lumped_mass": 0.0})
    b = _Builder(bare, links, elements)
    link = b.add_link(np.zeros(2), 0.0, length)
    b.add_motor(np.zeros(2), 0.0, link["root_rigid"])
    b.mbs.Assemble()
    omega2, _ = b.mbs.ComputeODE2Eigenvalues(ignoreAlgebraicEquations=False, useAbsoluteValues=True)
    freq = np.sqrt(np.sort(np.abs(np.asarray(omega2, dtype=float)))) / (2.0 * math.pi)
    return freq[:count]


def axial_creep(scenario: Scenario, links: str = "ancf", load: float = 100.0, ramp_time: float = 4.5e-3,
                time_step: float = 1e-5, elements: int | None = None) -> float:
    """Axial tip displacement (m) at t = ramp_time of one link clamped at the origin along x under
    an axial tip load ramped from 0 to `load` (N) over `ramp_time`, by the dynamic solver from rest.
    With the stiffness-proportional damping each axial mode relaxes with the same time beta
    (overdamped: at the paper's beta every axial mode has zeta = beta w / 2 > 18), so the tip lags
    the static displacement F(t) L / EA by (beta / T)(1 - exp(-T / beta)) of the final one."""
    if links not in ("ancf", "ge"):
        raise ValueError("axial_creep: links must be 'ancf' or 'ge'")
    if elements is None:
        elements = default_elements(scenario, links)
    b = _Builder(scenario, links, elements)
    link = b.add_link(np.zeros(2), 0.0, scenario.robot.legs[0].link_lengths[0])
    b.add_motor(np.zeros(2), 0.0, link["root_rigid"])

    def ramp(mbs, t, load_vector):
        return [load * min(t / ramp_time, 1.0), 0.0, 0.0]

    b.mbs.AddLoad(LoadForceVector(markerNumber=link["tip_pos"], loadVector=[load, 0.0, 0.0],
                                  loadVectorUserFunction=ramp))
    b.mbs.Assemble()
    from reference_exudyn.solver import simulation_settings

    solve(b.mbs.SolveDynamic, simulation_settings(scenario, time_step, ramp_time, links),
          f"dynamic solve of the {links} bar")
    tip = link["nodes"][-1]
    displacement = float(np.asarray(b.mbs.GetNodeOutput(tip, exu.OutputVariableType.Displacement))[0])
    b.sc.Reset()  # the load's user function and the system reference each other (see Model.release)
    return displacement
