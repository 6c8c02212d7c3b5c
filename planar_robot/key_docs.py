"""What each scenario key means: the one-line meaning of every key of `planar_robot.scenario.SCHEMA`
and `LEG_KEYS`, the limits of the keys whose check is written inline, the default of the keys
whose default is computed; and the scenario-key reference page built from them with the schema's
types, defaults and checks and the units of `planar_robot.units` (`key_reference`).

A table beside the schema rather than fields on `Key`: the schema's lines stay as they are. The
reference reads every section of SCHEMA, so a new section appears in it by itself; a key without
a meaning here fails tests/test_docs.py, and so does a meaning left here for a key that is gone.
"""
from __future__ import annotations

import json
from typing import Any

from planar_robot.scenario import KED_TIME_STEPS, LEG_KEYS, LEG_KIND_ONLY, LEG_REQUIRED, SCHEMA, Key
from planar_robot.units import KEY_UNITS, LEG_KEY_UNITS

_KED_TERM = "KED coupling term switch (the ablation study turns them off one at a time): "
_KED2_TERM = "ked2's second-order term (ignored by ked): "

# One line per key "section.name": what it is.
KEY_MEANINGS: dict[str, str] = {
    "robot.base_joints": "3-RRR form: the motors' axes A_i, [x, y] each",
    "robot.active_length": "3-RRR form: length of every active link (motor to elbow)",
    "robot.passive_length": "3-RRR form: length of every passive link (elbow to platform joint)",
    "robot.platform_side": "side a of the platform's equilateral triangle of joints",
    "robot.platform_mass": "mass of the rigid platform",
    "robot.platform_inertia": "the platform's moment of inertia about its centroid P",
    "robot.platform_vertex_angles_deg": "3-RRR form: angle from P of platform joint j, in the platform frame",
    "robot.elbow_branches": "3-RRR form: assembly mode of each leg, theta = atan2(C - A) + branch acos(...)",
    "robot.lumped_mass": "point mass at each end of every link (one on a motor axis does not move)",
    "robot.legs": "the robot as three [[robot.legs]] tables (the leg keys below), in place of the 3-RRR form",
    "links.density": "density of the links' material",
    "links.youngs_modulus": "Young's modulus E (exudyn-ancf and exudyn-ge: at most 2e12 Pa)",
    "links.poisson_ratio": "Poisson's ratio nu (shear modulus and shear coefficient)",
    "links.width": "section width, out of the plane of motion",
    "links.height": "section height, in the plane of motion (bending stiffness E width height^3 / 12)",
    "links.shear_coefficient": "Timoshenko shear coefficient of the section",
    "links.yield_strength": "flexible models warn when a link's peak surface stress exceeds it",
    "trajectory.kind": "the nominal motion of P: the paper's ramped circle, a pose table or point-to-point segments",
    "trajectory.start": "circle: start point (X0, Y0) of P, the circle's rightmost point",
    "trajectory.radius": "circle: radius r of the circle",
    "trajectory.frequency": "circle: revolutions per second once the ramp is over",
    "trajectory.ramp_time": "circle: the smooth start from rest lasts this long",
    "trajectory.orientation_amplitude": "circle: amplitude of the platform angle, phi = amplitude sin(psi)",
    "trajectory.duration": "length of the run",
    "trajectory.file": "table: CSV of poses t, X, Y, phi, relative to the scenario file",
    "trajectory.waypoints": "point_to_point: the poses [X, Y, phi] the segments join",
    "trajectory.segment_times": "point_to_point: duration of each rest-to-rest segment",
    "trajectory.dwell": "point_to_point: rest after each segment",
    "damping.stiffness_proportional": "Rayleigh beta on the elastic stiffness (Exudyn: at most 0.1 s)",
    "damping.mass_proportional": "Rayleigh alpha (KED only: the Exudyn models refuse it)",
    "gravity.vector": "gravity in the plane of motion (the paper's robot moves in a horizontal plane)",
    "discretization.elements_per_link": "finite elements per link (KED and exudyn-ancf)",
    "discretization.time_step": "KED's time step",
    "discretization.output_step": "sampling step of the response (a whole multiple of the time steps)",
    "ked.coriolis": _KED_TERM + "Coriolis terms of the moving frame",
    "ked.centripetal": _KED_TERM + "centripetal terms",
    "ked.tangential": _KED_TERM + "tangential (angular acceleration) terms",
    "ked.rotary_inertia": _KED_TERM + "rotary inertia of the sections",
    "ked.shear": _KED_TERM + "shear deformation (Timoshenko; off: Euler-Bernoulli)",
    "ked.lumped_mass": _KED_TERM + "the lumped masses' elastic inertia",
    "ked.geometric_stiffness": _KED_TERM + "axial force of the rigid motion on the transverse deflection",
    "ked.foreshortening": _KED2_TERM + "Green strain u' + v'^2/2, the chord shortening of a bent link",
    "ked.axial_force_on_slope": _KED2_TERM + "elastic axial force on the slope v'",
    "ked.platform_kinematics": _KED2_TERM + "platform joints move by -eps^2/2 (C_j - P) besides eps J (C_j - P)",
    "ked.constraint_curvature": _KED2_TERM + "curvature of the platform-joint constraint times the joint force",
    "ked.modes_per_link": "fixed-interface (Craig-Bampton) modes kept per link; -1 keeps the full FE model",
    "ked.integrator": ("KED's time integrator: newmark (average acceleration), richardson (Newmark at h and 2 h, "
                       "extrapolated) or richardson3 (Newmark at 2 h, 4 h and 6 h, extrapolated, interpolated onto h)"),
    "exudyn.time_step": "the Exudyn reference's time step (generalized-alpha)",
    "exudyn.ge_element_factor": "exudyn-ge: elements per link = this factor x elements_per_link",
    "exudyn.newton_absolute_tolerance": "Exudyn's Newton absolute tolerance (its own 1e-10 fails at rest)",
    "exudyn.newton_relative_tolerance": "Exudyn's Newton relative tolerance",
    "exudyn.spectral_radius": "generalized-alpha spectral radius at infinite frequency (numerical damping)",
    "drive.kind": "prescribed: every actuator follows its command exactly; servo: a position-controlled motor",
    "drive.stiffness": "servo gain k_p on q_cmd - q (N/m on a PRR leg); one number or one per leg; required by a servo",
    "drive.damping": "servo gain k_d on q_cmd' - q' (N s/m on a PRR leg); one number or one per leg",
    "drive.rotor_inertia": "rotor inertia J on the actuated joint (kg, added to the slider, on a PRR leg); one number or one per leg",
    "drive.feedforward": "tau_ff: none, rigid (rigid inverse dynamics + J q_cmd''), ked2 (the Newton inverse's motion and forces) or a CSV file t, tau_1, tau_2, tau_3",
}

# One line per key of a [[robot.legs]] table.
LEG_KEY_MEANINGS: dict[str, str] = {
    "kind": "RRR (a motor turns the active link) or PRR (a slider driven along a rail)",
    "base_point": "the motor's axis A, [x, y]",
    "rail_point": "a point of the rail, [x, y], where the slider position s = 0",
    "rail_angle_deg": "direction of the rail from the x axis; s grows along it",
    "link_lengths": "one per link, base to platform: RRR [active, passive], PRR [link]",
    "flexible": "one switch per link: false makes that link a rigid body",
    "branch": "assembly mode: RRR the elbow's side; PRR +1 the larger of the two slider positions",
    "slider_mass": "the slider's own mass",
    "platform_vertex_angle_deg": "angle from P of the platform joint this leg carries, in the platform frame",
    "widths": "one section width per link",
    "heights": "one section height per link, in the plane of motion",
    "yield_strengths": "one per link: flexible models warn when the link's stress exceeds it",
}

# The limits of the keys whose check is written inline in the schema (the named checks state
# theirs: `planar_robot.scenario.states`).
KEY_LIMITS: dict[str, str] = {
    "ked.modes_per_link": ">= -1",
    "ked.integrator": f"one of {', '.join(KED_TIME_STEPS)}",
    "exudyn.spectral_radius": "in [0, 1]",
    "drive.kind": "prescribed or servo",
    "drive.feedforward": "none, rigid, ked2 or a file ending in .csv",
    "legs.kind": "RRR or PRR",
    "legs.branch": "+1 or -1",
}

# The default of a key whose default is computed from others (its schema default is None).
COMPUTED_DEFAULTS: dict[str, str] = {
    "robot.platform_inertia": "m a^2 / 12 (a uniform triangular plate)",
    "links.shear_coefficient": "10 (1 + nu) / (12 + 11 nu) (a rectangle)",
    "links.yield_strength": "none: no stress warning",
    "robot.legs": "none: the 3-RRR form",
    "trajectory.file": "none (required by kind = table)",
    "trajectory.waypoints": "none (required by kind = point_to_point)",
    "trajectory.segment_times": "none (required by kind = point_to_point)",
    "discretization.time_step": ", ".join(f"{h:g} s with {name}" for name, h in KED_TIME_STEPS.items()),
    "drive.stiffness": "none (required by kind = servo)",
    "legs.kind": "required",
    "legs.base_point": "required (RRR)",
    "legs.rail_point": "required (PRR)",
    "legs.rail_angle_deg": "required (PRR)",
    "legs.link_lengths": "0.2 m each",
    "legs.flexible": "every link flexible",
    "legs.platform_vertex_angle_deg": "required",
    "legs.widths": "links.width",
    "legs.heights": "links.height",
    "legs.yield_strengths": "links.yield_strength",
}

# The default trajectory.duration of the other kinds (the circle's is its schema default).
DURATION_NOTE = "circle: 1.5 s; table: its last t; point_to_point: the cycle, sum(segment_times) + dwell x segments"

_TYPES = {"float": "number", "int": "integer", "bool": "boolean", "str": "string", "floats": "list of numbers",
          "ints": "list of integers", "bools": "list of booleans", "points": "list of lists of numbers",
          "tables": "array of tables", "per_leg": "number, or list of three numbers (one per leg)"}


def undocumented() -> list[str]:
    """The schema keys without a meaning or a unit, and the keys with limits-less checks: what
    the reference would show blank (tests/test_docs.py asserts none)."""
    missing = [f"meaning of {k}" for k in _schema_keys() if k not in KEY_MEANINGS]
    missing += [f"meaning of legs.{k}" for k in LEG_KEYS if k not in LEG_KEY_MEANINGS]
    missing += [f"unit of {k}" for k in _schema_keys() if k not in KEY_UNITS]
    missing += [f"unit of legs.{k}" for k in LEG_KEYS if k not in LEG_KEY_UNITS]
    every = [(k, key) for k, key in _schema_items()] + [(f"legs.{k}", key) for k, key in LEG_KEYS.items()]
    missing += [f"limits of {k}" for k, key in every if key.check is not None and not limits(k, key)]
    return missing


def stale() -> list[str]:
    """Entries of these tables for keys the schema no longer has."""
    keys = set(_schema_keys())
    legs = {f"legs.{k}" for k in LEG_KEYS}
    return sorted((set(KEY_MEANINGS) - keys) | {f"legs.{k}" for k in LEG_KEY_MEANINGS} - legs
                  | (set(KEY_LIMITS) | set(COMPUTED_DEFAULTS)) - keys - legs)


def _schema_items() -> list[tuple[str, Key]]:
    return [(f"{section}.{name}", key) for section, keys in SCHEMA.items() for name, key in keys.items()]


def _schema_keys() -> list[str]:
    return [k for k, _ in _schema_items()]


def limits(name: str, key: Key) -> str:
    """The limits a key's value must keep, in words ("" for a key without a check)."""
    if key.check is None:
        return ""
    return KEY_LIMITS.get(name) or getattr(key.check, "limits", "")


def default_text(name: str, key: Key) -> str:
    """The default as it reads in a TOML file, or what it is computed from."""
    if name == "trajectory.duration":
        return DURATION_NOTE
    if key.default is None:
        return COMPUTED_DEFAULTS.get(name, "none")
    return json.dumps(key.default)


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|")


def _row(name: str, shown: str, key: Key, unit: str, meaning: str) -> str:
    return (f"| `{shown}` | {_TYPES.get(key.kind, key.kind)} | {_cell(default_text(name, key))} | {_cell(unit or '-')} "
            f"| {_cell(limits(name, key) or '-')} | {_cell(meaning or 'UNDOCUMENTED')} |")


HEADER = "| key | type | default | unit | limits | meaning |\n|---|---|---|---|---|---|"


def key_reference() -> str:
    """The scenario-key reference as Markdown: every section of SCHEMA in its order, then the keys
    of a [[robot.legs]] table, each key with its type, default, unit, limits and meaning."""
    parts = []
    for section, keys in SCHEMA.items():
        rows = [_row(f"{section}.{name}", name, key, KEY_UNITS.get(f"{section}.{name}", ""),
                     KEY_MEANINGS.get(f"{section}.{name}", "")) for name, key in keys.items()]
        parts.append(f"## `[{section}]`\n\n{HEADER}\n" + "\n".join(rows))
    rows = []
    for name, key in LEG_KEYS.items():
        kinds = LEG_KIND_ONLY.get(name, "RRR, PRR")
        required = [k for k, names in LEG_REQUIRED.items() if name in names]
        note = f" (kinds: {kinds}{'; required by ' + ', '.join(required) if required else ''})"
        rows.append(_row(f"legs.{name}", name, key, LEG_KEY_UNITS.get(name, ""), LEG_KEY_MEANINGS.get(name, "") + note))
    parts.append(f"## `[[robot.legs]]`\n\nOne table per leg, three in all, in place of the 3-RRR form of "
                 f"`[robot]` (whose five keys are then refused).\n\n{HEADER}\n" + "\n".join(rows))
    return "\n\n".join(parts) + "\n"
