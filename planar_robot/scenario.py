"""Scenario files: the schema of every key (type, default, check), loading, validation.

A scenario is a TOML file whose keys all default to the paper case (docs/reference/scenario.md), so an empty
file is the paper case. The schema below is data: one entry per key with its type, default and the
check it must pass. Everything a model needs is read from the resulting frozen `Scenario`; a study
changes a scenario's values (`Scenario.with_values`), never a model.

Validation of the trajectory itself (reachability, distance to singularities) lives in
`planar_robot.kinematics.check_trajectory`, called by `load_scenario` / `scenario_from_dict`, so
that every bad input is refused before a simulation starts.
"""
from __future__ import annotations

import json
import math
import numbers
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from planar_robot.description import (
    DRIVE_KINDS, FEEDFORWARD_KINDS, PRESCRIBED, SERVO_KEYS, Drive, LEG_KINDS, LINKS_PER_LEG, SECTION_TYPES, TRAJECTORY_KINDS, Damping, Discretization, ExudynSettings, Gravity, KedTerms, Leg,
    Links, Robot, Scenario, Trajectory, merge_values,
)
from planar_robot.errors import ScenarioError
from planar_robot.kinematics import check_trajectory
from planar_robot.limits import MAX_COORDINATE, check_memory, validation_bytes
from planar_robot.response import write_atomic


# --- checks (each returns an error message or None) -------------------------------------------
# Each named check states the limits it holds (`limits`, read by the scenario-key reference,
# `planar_robot.key_docs`); a key whose check is written inline states them in key_docs.KEY_LIMITS.

def states(limits: str) -> Callable[[Callable], Callable]:
    """Mark a check with the limits it holds, in words ("> 0")."""
    def mark(check: Callable) -> Callable:
        check.limits = limits
        return check
    return mark


@states("> 0")
def _positive(v: Any) -> str | None:
    return None if v > 0 else "must be positive"


@states(">= 0")
def _non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be non-negative"


@states("in (-1, 0.5)")
def _poisson(v: float) -> str | None:
    return None if -1.0 < v < 0.5 else "must lie in (-1, 0.5)"


@states("three [x, y] points")
def _points3(v: list) -> str | None:
    ok = len(v) == 3 and all(isinstance(p, list) and len(p) == 2 for p in v)
    return None if ok else "must be three [x, y] points"


@states("three entries")
def _three(v: list) -> str | None:
    return None if len(v) == 3 else "must have three entries"


@states("three values, each +1 or -1")
def _branches(v: list) -> str | None:
    return None if len(v) == 3 and all(b in (1, -1) for b in v) else "must be three values of +1 or -1"


@states("two entries [x, y]")
def _pair(v: list) -> str | None:
    return None if len(v) == 2 else "must have two entries [x, y]"


@states(f"one of {', '.join(TRAJECTORY_KINDS)}")
def _known_kind(v: str) -> str | None:
    return None if v in TRAJECTORY_KINDS else f"must be one of {sorted(TRAJECTORY_KINDS)}"


@states("two or more [X, Y, phi] poses")
def _waypoints(v: list) -> str | None:
    ok = len(v) >= 2 and all(len(p) == 3 for p in v)
    return None if ok else "must be two or more [X, Y, phi] poses"


@states("one or more entries, each > 0")
def _positive_entries(v: list) -> str | None:
    return None if v and all(x > 0 for x in v) else "must be a list of positive numbers"


@states("> 0, each")
def _positive_each(v: list) -> str | None:
    return None if all(x > 0 for x in v) else "must be positive (one number, or one per leg)"


@states(">= 0, each")
def _non_negative_each(v: list) -> str | None:
    return None if all(x >= 0 for x in v) else "must be non-negative (one number, or one per leg)"


def _feedforward(v: str) -> str | None:
    named = ", ".join(f'"{k}"' for k in FEEDFORWARD_KINDS)
    return None if v in FEEDFORWARD_KINDS or v.lower().endswith(".csv") else \
        f"must be one of {named} or a CSV file (t, tau_1, tau_2, tau_3) ending in .csv"


def _magnitude(v: Any) -> float:
    """The largest |x| of a number or a (nested) list of numbers."""
    return max((_magnitude(x) for x in v), default=0.0) if isinstance(v, list) else abs(v)


def _geometric(check: Callable[[Any], str | None] | None) -> Callable[[Any], str | None]:
    """`check` and the bound of a length or position: within +-MAX_COORDINATE m (a 1e300 m link
    would overflow the kinematics' squares long before it could mean a robot)."""
    def both(v: Any) -> str | None:
        if check is not None and (msg := check(v)) is not None:
            return msg
        return None if _magnitude(v) <= MAX_COORDINATE else f"must lie within +-{MAX_COORDINATE:g} m (far beyond any robot)"
    both.limits = "; ".join(filter(None, (getattr(check, "limits", None), f"within +-{MAX_COORDINATE:g} m")))
    return both


TRAJECTORY_REQUIRED = {"table": ("file",), "point_to_point": ("waypoints", "segment_times")}
# KED's time integrators (`ked.integrator`) and the default `discretization.time_step` of each: the
# largest step of the halving sequence of the committed step study (results/ked_step/) whose every
# channel is within 0.1 % of the converged result, for ked and ked2, paper case and 4 Hz ("richardson3":
# the step of its solution's instants, its Newmark runs at 2, 4 and 6 times it)
KED_TIME_STEPS = {"richardson": 1e-3, "newmark": 2.5e-4, "richardson3": 1e-3}
RICHARDSON3_STEPS = 12  # the fewest steps of "richardson3" (`ked_method.harmonic_extrapolation`): two common instants


@dataclass(frozen=True)
class Key:
    """One scenario key: its type ('float', 'int', 'bool', 'str', 'floats', 'ints', 'points',
    'per_leg': one number or three, one per leg, read as three),
    default (None: optional, resolved by the section), and a check."""

    kind: str
    default: Any
    check: Callable[[Any], str | None] | None = None


# The schema: section -> key -> Key. The defaults are the paper case (docs/models.md).
SCHEMA: dict[str, dict[str, Key]] = {
    "robot": {
        "base_joints": Key("points", [[-0.3, 0.0], [0.15, 0.1], [0.2, 0.0]], _geometric(_points3)),
        "active_length": Key("float", 0.2, _geometric(_positive)),
        "passive_length": Key("float", 0.2, _geometric(_positive)),
        "platform_side": Key("float", 0.042, _geometric(_positive)),
        "platform_mass": Key("float", 0.1, _positive),
        "platform_inertia": Key("float", None, _positive),  # default m a^2 / 12
        "platform_vertex_angles_deg": Key("floats", [250.0, 130.0, 10.0], _three),
        "elbow_branches": Key("ints", [1, -1, 1], _branches),
        "lumped_mass": Key("float", 0.04, _non_negative),
        # the mechanism as legs (docs/howto/robot.md): three [[robot.legs]] tables (LEG_KEYS) in place
        # of the five 3-RRR keys above, which then must not be given
        "legs": Key("tables", None),
    },
    "links": {
        "density": Key("float", 7800.0, _positive),
        "youngs_modulus": Key("float", 2.1e11, _positive),
        "poisson_ratio": Key("float", 0.3, _poisson),
        "width": Key("float", 0.003, _geometric(_positive)),
        "height": Key("float", 0.003, _geometric(_positive)),
        "shear_coefficient": Key("float", None, _positive),  # default 10(1+nu)/(12+11nu)
        # optional (Pa): every flexible model warns when a link's peak surface stress exceeds it
        "yield_strength": Key("float", None, _positive),
    },
    "trajectory": {
        "kind": Key("str", "circle", _known_kind),
        "start": Key("floats", [0.0, 0.15], _geometric(_pair)),
        "radius": Key("float", 0.03, _geometric(_non_negative)),
        "frequency": Key("float", 2.5, _non_negative),
        "ramp_time": Key("float", 0.5, _positive),
        "orientation_amplitude": Key("float", 0.02, None),
        "duration": Key("float", 1.5, _positive),  # table, point_to_point: default their length
        # kind = "table": CSV with columns t, X, Y, phi; relative to the scenario file
        "file": Key("str", None),
        # kind = "point_to_point": rest-to-rest segments through the waypoints, a dwell after each
        "waypoints": Key("points", None, _geometric(_waypoints)),
        "segment_times": Key("floats", None, _positive_entries),
        "dwell": Key("float", 0.0, _non_negative),
    },
    "damping": {
        "stiffness_proportional": Key("float", 9e-4, _non_negative),
        "mass_proportional": Key("float", 0.0, _non_negative),
    },
    "gravity": {
        "vector": Key("floats", [0.0, 0.0], _pair),
    },
    "discretization": {
        "elements_per_link": Key("int", 4, _positive),
        # the KED step; default: its integrator's (KED_TIME_STEPS), the largest of a halving sequence
        # within 0.1 % of the converged result in every channel, paper case and 4 Hz (results/ked_step/,
        # tests/test_ked_robot.py)
        "time_step": Key("float", None, _positive),
        "output_step": Key("float", 1e-3, _positive),
    },
    # Coupling terms of the KED model (switched off one at a time by the ablation study).
    "ked": {
        "coriolis": Key("bool", True),
        "centripetal": Key("bool", True),
        "tangential": Key("bool", True),
        "rotary_inertia": Key("bool", True),
        "shear": Key("bool", True),
        "lumped_mass": Key("bool", True),
        "geometric_stiffness": Key("bool", True),
        # second-order terms of `ked2` (ignored by `ked`): see ked_method.second_order
        "foreshortening": Key("bool", True),
        "axial_force_on_slope": Key("bool", True),
        "platform_kinematics": Key("bool", True),
        "constraint_curvature": Key("bool", True),
        # fixed-interface (Craig-Bampton) modes kept per link; -1: the full FE model
        "modes_per_link": Key("int", 2, lambda v: None if v >= -1 else "must be -1 (full model) or a number of modes"),
        # the time integrator, a numerical choice (docs/models.md, `ked_method.extrapolation`): "newmark"
        # (average acceleration, second order), "richardson" (Newmark at h and 2 h extrapolated: fourth order)
        # or "richardson3" (Newmark at 2 h, 4 h and 6 h extrapolated, interpolated onto h: sixth order)
        "integrator": Key("str", "richardson", lambda v: None if v in KED_TIME_STEPS else
                          f"must be one of {', '.join(repr(k) for k in KED_TIME_STEPS)}"),
    },
    # Solver settings of the Exudyn reference.
    "exudyn": {
        # converged default (python -m reference_exudyn convergence); KED uses discretization.time_step
        "time_step": Key("float", 1e-3, _positive),
        # geometrically exact (linear) beam elements per link = this factor x elements_per_link
        "ge_element_factor": Key("int", 2, _positive),
        # Exudyn's default 1e-10 is below the round-off of the stiff axial direction: fails at rest
        "newton_absolute_tolerance": Key("float", 1e-6, _positive),
        # 1e-4 changes the paper-case histories by < 1e-4 relative and saves 40 % of Newton steps
        "newton_relative_tolerance": Key("float", 1e-4, _positive),
        "spectral_radius": Key("float", 0.9, lambda v: None if 0 <= v <= 1 else "must lie in [0, 1]"),
    },
    # The actuators' drive (docs/howto/servo.md, `planar_robot.drive`): "prescribed" (the default: each
    # actuated coordinate follows its command exactly) or "servo", tau = tau_ff + k_p (q_cmd - q) +
    # k_d (q_cmd' - q') with a rotor inertia J on the actuated joint. The other keys are the servo's
    # (refused with kind = "prescribed"); stiffness is required with kind = "servo".
    "drive": {
        "kind": Key("str", "prescribed", lambda v: None if v in DRIVE_KINDS else
                    f"must be one of {', '.join(repr(k) for k in DRIVE_KINDS)}"),
        "stiffness": Key("per_leg", None, _positive_each),       # k_p: N m/rad (RRR), N/m (PRR)
        "damping": Key("per_leg", [0.0] * 3, _non_negative_each),  # k_d: N m s/rad, N s/m
        "rotor_inertia": Key("per_leg", [0.0] * 3, _non_negative_each),  # J: kg m^2 (RRR), kg (PRR)
        # "none", "rigid" (rigid inverse dynamics + J q_cmd''), "ked2" (the Newton inverse of ked2:
        # its joint motion as q_cmd, its driving forces + J q_cmd'' as tau_ff) or a CSV file with
        # columns t, tau_1, tau_2, tau_3 (relative to the scenario file), used as given
        "feedforward": Key("str", "rigid", _feedforward),
    },
}


# The keys of one [[robot.legs]] table. `kind` decides which links the leg has (LINKS_PER_LEG) and
# which of the kind-only keys it takes; the per-link lists have one entry per link, base to platform.
LEG_KEYS: dict[str, Key] = {
    "kind": Key("str", None, lambda v: None if v in LEG_KINDS else f"must be one of {list(LEG_KINDS)}"),
    "base_point": Key("floats", None, _geometric(_pair)),         # RRR: the motor's hinge A
    "rail_point": Key("floats", None, _geometric(_pair)),         # PRR: a point of the rail, where s = 0
    "rail_angle_deg": Key("float", None),             # PRR: the rail's direction
    "link_lengths": Key("floats", None, _geometric(_positive_entries)),  # default 0.2 m each (the paper's links)
    "flexible": Key("bools", None),                   # default: every link flexible
    "branch": Key("int", 1, lambda v: None if v in (1, -1) else "must be +1 or -1"),
    "slider_mass": Key("float", 0.0, _non_negative),  # PRR: the slider's mass (kg)
    "platform_vertex_angle_deg": Key("float", None),  # the platform joint's angle from P
    "widths": Key("floats", None, _geometric(_positive_entries)),   # per link; default links.width
    "heights": Key("floats", None, _geometric(_positive_entries)),  # per link (in the plane); default links.height
    "yield_strengths": Key("floats", None, _positive_entries),  # per link (Pa); default links.yield_strength
}
LEG_KIND_ONLY = {"base_point": "RRR", "rail_point": "PRR", "rail_angle_deg": "PRR", "slider_mass": "PRR"}
LEG_REQUIRED = {"RRR": ("base_point", "platform_vertex_angle_deg"),
                "PRR": ("rail_point", "rail_angle_deg", "platform_vertex_angle_deg")}
LEGACY_ROBOT_KEYS = ("base_joints", "active_length", "passive_length", "platform_vertex_angles_deg", "elbow_branches")
DEFAULT_LINK_LENGTH = 0.2


def _article(kind: str) -> str:
    return "an" if kind == "RRR" else "a"


def _shown(value: Any) -> str:
    """A given value as it reads in TOML where it can (true, not True), else its repr."""
    try:
        return json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return repr(value)


# What a kind-only key means on the kind it does not belong to (the key its author may have meant).
_KIND_ONLY_HINT = {
    "base_point": "a PRR leg's rail is rail_point and rail_angle_deg",
    "rail_point": "an RRR leg's motor hinge is base_point",
    "rail_angle_deg": "an RRR leg has no rail",
    "slider_mass": "an RRR leg has no slider; the masses at its elbow are the links' robot.lumped_mass",
}


def _leg(k: int, given: Any, links: dict[str, Any]) -> Leg:
    """Leg k (1-based) from its [[robot.legs]] table; every error names the leg (and its kind once
    known) and the key: "'robot.legs' leg 2 (PRR): 'rail_angle_deg' ..."."""
    where = f"'robot.legs' leg {k}"
    if not isinstance(given, dict):
        raise ScenarioError(f"{where}: expected a table of keys ([[robot.legs]]), got {given!r}")
    unknown = [name for name in given if name not in LEG_KEYS]
    if unknown:
        raise ScenarioError(f"{where}: unknown key '{unknown[0]}'; known: {', '.join(LEG_KEYS)}")
    if "kind" not in given:
        raise ScenarioError(f"{where}: 'kind' is required (one of {list(LEG_KINDS)})")

    def value(name: str) -> Any:
        key = LEG_KEYS[name]
        if name not in given:
            return key.default
        v = _convert(name, key, given[name], label=f"{where}: '{name}'")
        if key.check is not None and (msg := key.check(v)) is not None:
            raise ScenarioError(f"{where}: '{name}' = {given[name]!r}: {msg}")
        return v

    kind = value("kind")
    where = f"'robot.legs' leg {k} ({kind})"  # from here on the kind is known: every message names it
    for name, owner in LEG_KIND_ONLY.items():
        if name in given and owner != kind:
            raise ScenarioError(f"{where}: '{name}' belongs to {_article(owner)} {owner} leg "
                                f"({_KIND_ONLY_HINT[name]})")
    for name in LEG_REQUIRED[kind]:
        if name not in given:
            raise ScenarioError(f"{where}: '{name}' is required")
    v = {name: value(name) for name in LEG_KEYS}
    n = LINKS_PER_LEG[kind]
    lengths = v["link_lengths"] or [DEFAULT_LINK_LENGTH] * n
    flexible = v["flexible"] if v["flexible"] is not None else [True] * n
    widths = v["widths"] or [links["width"]] * n
    heights = v["heights"] or [links["height"]] * n
    strengths = v["yield_strengths"] or [links["yield_strength"]] * n
    for name, entries in (("link_lengths", lengths), ("flexible", flexible), ("widths", widths), ("heights", heights),
                          ("yield_strengths", strengths)):
        if len(entries) != n:  # a default has the right length: only a given list can be wrong
            what = "[active, passive]" if kind == "RRR" else "[link]"
            raise ScenarioError(f"{where}: '{name}' = {_shown(given[name])}: must have {n} entr{'ies' if n > 1 else 'y'}, "
                                f"one per link of {_article(kind)} {kind} leg {what}")
    sections = tuple(Links(**{**links, "width": w, "height": h, "yield_strength": y})
                     for w, h, y in zip(widths, heights, strengths))
    base = v["base_point"] if kind == "RRR" else v["rail_point"]
    return Leg(kind=kind, base=tuple(base), link_lengths=tuple(lengths), flexible=tuple(flexible),
               branch=v["branch"], platform_vertex_angle_deg=v["platform_vertex_angle_deg"], links=sections,
               rail_angle_deg=v["rail_angle_deg"], slider_mass=v["slider_mass"])


def _robot(given: dict[str, Any], r: dict[str, Any], links: dict[str, Any]) -> Robot:
    """The robot from its [robot] values: three legs from [[robot.legs]], or the legacy 3-RRR keys
    (three RRR legs, every link flexible with the [links] section)."""
    common = {name: r[name] for name in ("platform_side", "platform_mass", "platform_inertia", "lumped_mass")}
    if r["legs"] is None:
        legs = tuple(
            Leg(kind="RRR", base=tuple(r["base_joints"][i]), link_lengths=(r["active_length"], r["passive_length"]),
                flexible=(True, True), branch=r["elbow_branches"][i],
                platform_vertex_angle_deg=r["platform_vertex_angles_deg"][i], links=(Links(**links),) * 2)
            for i in range(3))
        return Robot(legs=legs, **common)
    both = [name for name in LEGACY_ROBOT_KEYS if name in given]
    if both:
        raise ScenarioError(f"'robot.{both[0]}' and 'robot.legs' are both given: with [[robot.legs]] each leg "
                            f"gives its own base, lengths, branch and platform vertex")
    if len(r["legs"]) != 3:
        raise ScenarioError(f"'robot.legs': {len(r['legs'])} legs given; the platform is carried by three "
                            "(three [[robot.legs]] tables, one per platform joint)")
    return Robot(legs=tuple(_leg(k + 1, leg, links) for k, leg in enumerate(r["legs"])), **common)


# --- parsing -----------------------------------------------------------------------------------

def _convert(where: str, key: Key, value: Any, label: str | None = None) -> Any:
    """Type-check one value (TOML ints are accepted where floats are expected). Errors begin with
    `label` (default: the dotted key `where` in quotes)."""

    def is_num(x: Any) -> bool:  # numpy scalars too (np.float64, np.int64: what a script computes)
        return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))

    def is_int(x: Any) -> bool:
        return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))

    def finite(x: Any) -> bool:
        """A float-representable finite number (a 400-digit TOML integer overflows a float)."""
        try:
            return math.isfinite(x)
        except OverflowError:
            return False

    label = label or f"'{where}'"

    def bad(expected: str) -> ScenarioError:
        given = repr(value)
        given = given if len(given) <= 80 else f"{given[:40]}...{given[-20:]} ({len(given)} characters)"
        return ScenarioError(f"{label}: expected {expected}, got {given}")

    if key.kind == "float":
        if not is_num(value) or not finite(value):
            raise bad("a finite number")
        return float(value)
    if key.kind == "int":
        # beyond 2^53 an integer has no exact float, and the size estimates are floats
        if not is_int(value) or abs(int(value)) > 2**53:
            raise bad("an integer (of magnitude at most 2^53)")
        return int(value)
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if key.kind == "str":
        if not isinstance(value, str):
            raise bad("a string")
        return value
    if key.kind == "bools":
        if not isinstance(value, list) or not all(isinstance(x, bool) for x in value):
            raise bad("a list of true or false")
        return list(value)
    if key.kind == "tables":
        if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
            raise bad("tables ([[robot.legs]] entries)")
        return value
    if key.kind == "floats":
        if not isinstance(value, list) or not all(is_num(x) and finite(x) for x in value):
            raise bad("a list of numbers")
        return [float(x) for x in value]
    if key.kind == "per_leg":
        if is_num(value) and finite(value):
            return [float(value)] * 3
        if isinstance(value, list) and len(value) == 3 and all(is_num(x) and finite(x) for x in value):
            return [float(x) for x in value]
        raise bad("a finite number or a list of three (one per leg)")
    if key.kind == "ints":
        if not isinstance(value, list) or not all(is_int(x) for x in value):
            raise bad("a list of integers")
        return [int(x) for x in value]
    if key.kind == "points":
        if not isinstance(value, list) or not all(
            isinstance(p, list) and all(is_num(x) and finite(x) for x in p) for p in value
        ):
            raise bad("a list of [X, Y, phi] poses" if where.endswith("waypoints") else "a list of [x, y] points")
        return [[float(x) for x in p] for p in value]
    raise AssertionError(key.kind)


def _section_values(raw: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Check every key of the raw mapping; return section -> key -> value with defaults filled."""
    if not isinstance(raw, dict):
        raise ScenarioError("a scenario must be a table of sections")
    for section, content in raw.items():
        if section not in SCHEMA:
            raise ScenarioError(f"unknown section '[{section}]'; known: {', '.join(SCHEMA)}")
        if not isinstance(content, dict):
            raise ScenarioError(f"'{section}' must be a table ([{section}])")
        for key in content:
            if key not in SCHEMA[section]:
                raise ScenarioError(
                    f"unknown key '{section}.{key}'; known: {', '.join(SCHEMA[section])}"
                )
    values: dict[str, dict[str, Any]] = {}
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        values[section] = {}
        for name, key in keys.items():
            where = f"{section}.{name}"
            if name in given:
                v = _convert(where, key, given[name])
                if key.check is not None and (msg := key.check(v)) is not None:
                    raise ScenarioError(f"'{where}' = {given[name]!r}: {msg}")
            else:
                v = key.default
            values[section][name] = v
    return values


def _resolve(values: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Fill the optional keys whose default depends on others, and check relations between keys."""
    r, ln, d = values["robot"], values["links"], values["discretization"]
    if d["time_step"] is None:
        d["time_step"] = KED_TIME_STEPS[values["ked"]["integrator"]]
    if r["platform_inertia"] is None:
        r["platform_inertia"] = r["platform_mass"] * r["platform_side"] ** 2 / 12.0
    if ln["shear_coefficient"] is None:
        nu = ln["poisson_ratio"]
        ln["shear_coefficient"] = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)
    tr = values["trajectory"]
    if tr["kind"] == "point_to_point":
        # a segment shorter than the output step is a jump between two samples, not a motion
        short = [T for T in tr["segment_times"] if T < d["output_step"]]
        if short:
            raise ScenarioError(f"'trajectory.segment_times' = {tr['segment_times']!r}: each segment must last at "
                                f"least the output step (discretization.output_step = {d['output_step']!r} s), "
                                f"not {short[0]!r} s")
    for multiple, step in WHOLE_MULTIPLES:
        what = " (the cycle of trajectory.segment_times and dwell)" if (
            multiple == "trajectory.duration" and tr["kind"] == "point_to_point") else ""
        _multiple(multiple, _dotted(values, multiple), step, _dotted(values, step), what)
    steps = tr["duration"] / d["time_step"]
    if values["ked"]["integrator"] == "richardson3" and steps < RICHARDSON3_STEPS - 1e-9:
        raise ScenarioError(f"'ked.integrator' = 'richardson3' needs trajectory.duration = {tr['duration']!r} s to "
                            f"last at least {RICHARDSON3_STEPS} steps of discretization.time_step = "
                            f"{d['time_step']!r} s (its runs at 2, 4 and 6 steps meet after 12), not {steps:.3g}")
    return values


def _dotted(values: dict[str, dict[str, Any]], key: str) -> Any:
    section, _, name = key.partition(".")
    return values[section][name]


def _trajectory_kind(given: dict[str, Any], values: dict[str, Any]) -> None:
    """Refuse the keys of another trajectory kind, require the kind's own, set the others to None,
    and give a table or point-to-point motion its own length as default duration."""
    kind = values["kind"]
    for name in given:
        owner = next((k for k, keys in TRAJECTORY_KINDS.items() if name in keys), None)
        if owner is not None and owner != kind:
            raise ScenarioError(f"'trajectory.{name}' belongs to kind = \"{owner}\", not to kind = \"{kind}\"")
    for name in TRAJECTORY_REQUIRED.get(kind, ()):
        if name not in given:
            raise ScenarioError(f"'trajectory.{name}' is required with kind = \"{kind}\"")
    for other, keys in TRAJECTORY_KINDS.items():
        if other != kind:
            values.update(dict.fromkeys(keys))
    if kind == "point_to_point":
        if len(values["segment_times"]) != len(values["waypoints"]) - 1:
            raise ScenarioError(f"'trajectory.segment_times' has {len(values['segment_times'])} entries; "
                                f"{len(values['waypoints'])} waypoints need {len(values['waypoints']) - 1}")
        if "duration" not in given:
            values["duration"] = sum(values["segment_times"]) + values["dwell"] * len(values["segment_times"])
    if kind == "table":
        # imported here: pose_table loads pandas and scipy, which a run of another kind never needs
        from planar_robot.pose_table import read_pose_table

        table = read_pose_table(values["file"], values["duration"] if "duration" in given else None)
        if "duration" not in given:
            values["duration"] = table.end
        values["table"] = table


def _drive(given: dict[str, Any], values: dict[str, Any], duration: float) -> Drive:
    """The drive from its [drive] values: with kind = "prescribed" the servo keys are refused (they
    would do nothing); with kind = "servo" `stiffness` is required and a feedforward file is read
    (`planar_robot.drive.read_feedforward_table`, every error naming it) and must cover the run,
    t = 0 .. `duration`."""
    kind = values["kind"]
    if kind == "prescribed":
        for name in SERVO_KEYS:
            if name in given:
                raise ScenarioError(f"'drive.{name}' belongs to kind = \"servo\"; the drive is kind = \"prescribed\" "
                                    "(each actuator follows its command exactly): give drive.kind = \"servo\"")
        return PRESCRIBED
    if values["stiffness"] is None:
        raise ScenarioError("'drive.stiffness' is required with kind = \"servo\" (k_p: N m/rad on an RRR leg, "
                            "N/m on a PRR leg; one number or one per leg)")
    table = None
    if values["feedforward"] not in FEEDFORWARD_KINDS:
        from planar_robot.drive import read_feedforward_table  # here: only a file feedforward reads one

        table = read_feedforward_table(values["feedforward"])
        table.evaluate(np.array([0.0, duration]))  # a file that does not cover the run: refused now
    return Drive(kind=kind, stiffness=tuple(values["stiffness"]), damping=tuple(values["damping"]),
                 rotor_inertia=tuple(values["rotor_inertia"]), feedforward=values["feedforward"], table=table)


# The keys that name a file, relative to the scenario file's folder (section, key, whether a value
# names a file: a feedforward only when it is not one of the named ones).
FILE_KEYS = (("trajectory", "file", lambda v: True),
             ("drive", "feedforward", lambda v: v not in FEEDFORWARD_KINDS))


def _moved_files(raw: dict[str, Any], move: Callable[[str], str]) -> dict[str, Any]:
    out = {s: dict(v) if isinstance(v, dict) else v for s, v in raw.items()}
    for section, name, is_file in FILE_KEYS:
        table = out.get(section)
        if isinstance(table, dict) and isinstance(table.get(name), str) and is_file(table[name]):
            table[name] = move(table[name])
    return out


def resolve_files(raw: dict[str, Any], folder: str | Path) -> dict[str, Any]:
    """A copy of a raw scenario mapping whose relative files (`trajectory.file`, a
    `drive.feedforward` file) are relative to `folder`."""
    return _moved_files(raw, lambda v: str((Path(folder) / v).resolve()))


# The keys that must each be a whole multiple of another (multiple, step; `_multiple`): a step
# is no continuous quantity (an optimisation variable, `studies.design`, may not be one of these).
WHOLE_MULTIPLES = (("discretization.output_step", "discretization.time_step"),
                   ("trajectory.duration", "discretization.output_step"),
                   ("discretization.output_step", "exudyn.time_step"))
def relative_files(raw: dict[str, Any], folder: str | Path) -> dict[str, Any]:
    """A copy of a raw scenario mapping (its `trajectory.file` absolute, `resolve_files`) with the
    file relative to `folder`, where the mapping is written: read from there (`load_scenario`), it
    runs as it is, wherever the folder is moved with its files."""
    return _moved_files(raw, lambda v: os.path.relpath(v, Path(folder).resolve()))


MAX_STEPS = 1e12  # grid points of any run beyond which no run fits in memory (checked before the estimate)


def _multiple(name: str, value: float, of_name: str, of: float, what: str = "") -> None:
    ratio = value / of
    if not ratio <= MAX_STEPS:   # inf or nan included: the estimates below would overflow
        raise ScenarioError(f"'{name}' = {value!r}{what} is {ratio:.3g} times '{of_name}' = {of!r}: more than "
                            f"{MAX_STEPS:.0e} steps, far beyond what any run can hold")
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ScenarioError(f"'{name}' = {value!r} is not a whole multiple of '{of_name}' = {of!r}")


def scenario_from_dict(raw: dict[str, Any], check_motion: bool = True) -> Scenario:
    """Validate a raw mapping (as read from TOML) and build the scenario.

    The sizes are checked against `planar_robot.limits.MEMORY_LIMIT` first. With `check_motion` (the
    default) the trajectory is also checked for reachability and distance to singularities on the
    integration grid (`planar_robot.kinematics.check_times`)."""
    values = _section_values(raw)
    _trajectory_kind(raw.get("trajectory", {}), values["trajectory"])
    values = _resolve(values)
    typed = {"robot": _robot(raw.get("robot", {}), values["robot"], values["links"]),
             "drive": _drive(raw.get("drive", {}), values["drive"], values["trajectory"]["duration"])}
    for section, cls in SECTION_TYPES.items():
        v = dict(values[section])
        if section == "robot":
            continue
        if section in ("trajectory", "gravity"):
            v = {k: tuple(tuple(p) if isinstance(p, list) else p for p in x) if isinstance(x, list) else x
                 for k, x in v.items()}
        typed[section] = cls(**v)
    scenario = Scenario(**typed, values=raw, validate=scenario_from_dict)
    check_memory(scenario, validation_bytes(scenario), "checking this scenario")
    if check_motion:
        try:
            check_trajectory(scenario)
        except ScenarioError as err:
            if scenario.trajectory.kind != "table":
                raise
            raise ScenarioError(f"{scenario.trajectory.file}: {err}") from None
    return scenario


def read_toml(path: str | Path, what: str = "scenario", error: type[Exception] = ScenarioError) -> dict:
    """The mapping of a TOML file; a missing, malformed, oversized or non-regular file (a FIFO,
    a device: `planar_robot.files.read_input`) raises `error` naming it. A leading UTF-8 byte-order
    mark is skipped."""
    from planar_robot.files import MAX_TOML_BYTES, read_input

    path = Path(path)
    data = read_input(path, f"{what} file", MAX_TOML_BYTES, error)  # a regular file of bounded size
    try:
        # a UTF-8 byte-order mark (some editors write one) is not part of the TOML text
        return tomllib.loads(data.decode("utf-8").removeprefix("\ufeff"))
    except UnicodeDecodeError as err:
        raise error(f"{what} file {path}: not UTF-8 text (byte {err.start}: {err.reason})") from None
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not valid TOML: {err}") from None
    except RecursionError:  # arrays or inline tables nested thousands deep: no scenario is
        raise error(f"{path}: not a usable TOML file: arrays or tables nested too deeply") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (an empty file is the paper case); a relative
    `trajectory.file` is relative to the scenario file."""
    return scenario_from_dict(resolve_files(read_toml(path), Path(path).parent))


def paper_case() -> Scenario:
    """The paper case (all defaults)."""
    return scenario_from_dict({})


def _toml_string(v: str) -> str:
    """A TOML basic string: quotes, backslashes and the control characters escaped."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    """One TOML value: booleans, strings, numbers (nan, inf; numpy scalars as Python's), lists of them."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        v = float(v)
        if not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    raise TypeError(f"{v!r}: not a value a scenario file holds")


def scenario_text(raw: dict[str, Any]) -> str:
    """The TOML text of a raw scenario mapping (what `read_toml` reads back): a table per section,
    the legs as [[robot.legs]] tables after the [robot] keys; floats written to round-trip."""
    lines: list[str] = []
    for section, table in raw.items():
        scalars = {k: v for k, v in table.items() if not (section == "robot" and k == "legs")}
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in scalars.items()]
        for leg in table.get("legs", []) if section == "robot" else []:
            lines.append("[[robot.legs]]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in leg.items()]
        lines.append("")
    return "\n".join(lines)


# Scenario.to_toml and Scenario.save write with these (planar_robot.description may not import them).
Scenario.text_of = staticmethod(scenario_text)
Scenario.write_text = staticmethod(write_atomic)
