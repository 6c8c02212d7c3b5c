"""What a run may ask for and what a model may return: the up-front memory limits of a scenario, and
the physically meaningful range every model's response must stay in.

Sizes. Before anything is allocated, the memory a run needs is estimated from the scenario's sizes
(samples of the integration and output grids, elements per link) and refused above
`MEMORY_LIMIT` with a `ScenarioError` naming the keys. The estimates count the arrays that grow
with the sizes (8-byte floats):

- validation (every model): the rigid motion on the integration grid, `MOTION_FLOATS` per instant;
- outputs: `OUTPUT_FLOATS` per output instant;
- KED: the rigid motion and the Newmark state (3 N per step, N independent coordinates) on the
  integration grid, four times over with the Richardson extrapolation (the run at 2 h, the
  correction and the combined history beside the run at h: `KED_STATE_COPIES`), and per link the dense per-element geometric-stiffness pieces
  (n_e + 2 matrices of (4 (n_e + 1))^2);
- Exudyn: the drive table and the sensor records on its own grid (`exudyn.time_step`).

Range. A model's response is accepted only if every value is finite and the elastic displacement of
every platform joint, |(dx, dy) + dphi J c_j|, stays below `ELASTIC_FRACTION` of the shorter link
length. The fraction is a quarter: a response beyond it is an exploded or wildly nonlinear one
(an unstable section, a singular pose: e.g. the 0.12 m joint motion of the reference at
`orientation_amplitude = 1.0`), while the speed study's 3.5 Hz case (joint displacements about
20 mm, a tenth of a link), where the reference is converged and the linear KED's gap to it is the
finding, stays a result. `check_response` raises `SolverError` naming the first
instant outside the range.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planar_robot.errors import SolverError, compared
from planar_robot.description import Scenario
from planar_robot.errors import ScenarioError

GIB = 2.0**30
MEMORY_LIMIT = 4.0 * GIB  # a quarter of a small workstation's memory: several runs fit side by side
KED_STATE_COPIES = {"newmark": 1.0, "richardson": 4.0, "richardson3": 4.0}  # histories of the state per integrator (peak)
MOTION_FLOATS = 64        # RigidMotion: pose, theta, beta with two rates each, elbow and vertex with rates
OUTPUT_FLOATS = 32        # the response table and its copies (frames, resampling)
ELASTIC_FRACTION = 0.25   # largest elastic platform-joint displacement per shorter link length
# Largest magnitude of a length or position (m; a pose table's s, m, rad): far beyond any robot's
# reach, turn or run, and far below the 1e154 whose square overflows in the kinematics' |C - A|^2
# or the splines' linear algebra
MAX_COORDINATE = 1e6


# --- sizes -------------------------------------------------------------------------------------

def samples(duration: float, step: float) -> int:
    """Number of instants 0, step, ..., duration (without building the grid)."""
    return int(round(duration / step)) + 1


def finest_step(scenario: Scenario) -> float:
    """The finest time grid any model integrates on (KED's and Exudyn's steps, the output step)."""
    d = scenario.discretization
    return min(d.time_step, scenario.exudyn.time_step, d.output_step)


def validation_bytes(scenario: Scenario) -> float:
    """Memory of the trajectory check (on the finest grid, refined around its extrema: twice) and
    of the output table."""
    tr, d = scenario.trajectory, scenario.discretization
    return 8.0 * (2 * MOTION_FLOATS * samples(tr.duration, finest_step(scenario))
                  + OUTPUT_FLOATS * samples(tr.duration, d.output_step))


def ked_coordinates(scenario: Scenario) -> int:
    """Independent coordinates N of the KED model: per chain the two links' interior coordinates
    (reduced: static plus `modes_per_link` modes; full: every nodal DOF) and the elbow, plus z."""
    n_e, modes = scenario.discretization.elements_per_link, scenario.ked.modes_per_link
    per_link = 4 * (n_e + 1) if modes < 0 else 4 + modes
    return 3 * (2 * per_link + 2) + 3


def ked_bytes(scenario: Scenario) -> float:
    """Memory of a KED run (see the module docstring)."""
    n_e = scenario.discretization.elements_per_link
    steps = samples(scenario.trajectory.duration, scenario.discretization.time_step)
    link = (n_e + 2) * (4.0 * (n_e + 1)) ** 2
    state = 3 * ked_coordinates(scenario) * KED_STATE_COPIES[scenario.ked.integrator]
    return 8.0 * (steps * (MOTION_FLOATS + state) + 2 * link) + validation_bytes(scenario)


def exudyn_bytes(scenario: Scenario) -> float:
    """Memory of an Exudyn run: drive table and sensor records (about MOTION_FLOATS per step at the
    rigid links' quarter step, the finest the reference uses), plus its elements."""
    ex, n_e = scenario.exudyn, scenario.discretization.elements_per_link
    steps = samples(scenario.trajectory.duration, ex.time_step / 4.0)
    elements = 6 * n_e * ex.ge_element_factor
    return 8.0 * (steps * 2 * MOTION_FLOATS + elements * 1000) + validation_bytes(scenario)


def check_memory(scenario: Scenario, need: float, what: str) -> None:
    """Refuse a run whose estimated memory exceeds MEMORY_LIMIT, naming the sizes that set it."""
    if need > MEMORY_LIMIT:
        tr, d = scenario.trajectory, scenario.discretization
        raise ScenarioError(
            f"{what} would need about {need / GIB:.3g} GiB (limit {MEMORY_LIMIT / GIB:.3g} GiB): "
            f"trajectory.duration = {tr.duration!r} s, discretization.time_step = {d.time_step!r} s, "
            f"discretization.output_step = {d.output_step!r} s, exudyn.time_step = "
            f"{scenario.exudyn.time_step!r} s, discretization.elements_per_link = {d.elements_per_link}"
            + (f", ked.modes_per_link = {scenario.ked.modes_per_link}" if "'ked" in what else "")
            + (f", exudyn.ge_element_factor = {scenario.exudyn.ge_element_factor}" if "exudyn" in what else ""))


# --- range -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ElasticRange:
    """The physically meaningful range of a response: platform-joint elastic displacement below
    `max_joint_displacement` (m); every value finite."""

    max_joint_displacement: float


def elastic_range(scenario: Scenario) -> ElasticRange:
    """ELASTIC_FRACTION of the shorter link length."""
    return ElasticRange(ELASTIC_FRACTION * scenario.robot.shortest_link)


def joint_displacements(scenario: Scenario, errors: np.ndarray) -> np.ndarray:
    """|(dx, dy) + dphi J c_j| (n, 3) of the platform joints for the (n,3) errors (dphi about P),
    c_j at the nominal orientation (the arm turns with the rigid platform; only its length counts
    to first order)."""
    c = scenario.robot.platform_vertices_local  # (3, 2)
    lever = np.stack([-c[:, 1], c[:, 0]], axis=-1)  # J c_j
    d = errors[:, None, :2] + errors[:, None, 2:3] * lever[None]
    return np.linalg.norm(d, axis=-1)


def check_response(scenario: Scenario, response, model: str) -> None:
    """Raise SolverError naming the first instant where `response` is non-finite or outside
    `elastic_range(scenario)` (the moments and the gauge channels finite too)."""
    check_range(scenario, response.t, response.errors, np.column_stack([response.tau, *response.gauges.values()]),
                model)


def check_shapes(scenario: Scenario, shapes, model: str) -> None:
    """The same check (`check_range`) on a model's deformed shapes (`planar_robot.shapes.LinkShapes`:
    their platform errors, and every centre-line point finite), so that a picture of a run shows
    only what `check_response` accepts from the same run."""
    n = len(shapes.t)
    check_range(scenario, shapes.t, shapes.errors, np.reshape(shapes.points, (n, -1)), model)


def check_range(scenario: Scenario, t: np.ndarray, errors: np.ndarray, others: np.ndarray, model: str) -> None:
    """Raise SolverError naming the first instant where the platform errors (n, 3) or the other
    values (n, m: moments, shape points) are non-finite, or the errors are outside
    `elastic_range(scenario)`."""
    errors = np.asarray(errors, dtype=float)
    values = np.column_stack([errors, np.asarray(others, dtype=float)])
    finite = np.isfinite(values).all(axis=1)
    bound = elastic_range(scenario).max_joint_displacement
    with np.errstate(invalid="ignore", over="ignore"):
        moved = np.where(finite, joint_displacements(scenario, np.where(finite[:, None], errors, 0.0)).max(axis=1), np.inf)
    bad = ~finite | (moved > bound)
    if not bad.any():
        return
    k = int(np.argmax(bad))
    t = float(t[k])
    if not finite[k]:
        raise SolverError(f"{model}: non-finite result at t = {t:.6g} s (model failure)", time_reached=t)
    shown, limit = compared(moved[k], bound)
    raise SolverError(
        f"{model}: left the physically meaningful range at t = {t:.6g} s: a platform joint moved "
        f"{shown} m from its nominal position, more than {ELASTIC_FRACTION:g} of the shorter "
        f"link length ({limit} m)", time_reached=t)
