"""The robot and its run as typed data: the mechanism description (a rigid platform on three legs of
kind RRR or PRR, each link rigid or flexible, docs/howto/robot.md), the links' material and section,
the trajectory, damping, gravity, discretization and model settings, and the `Scenario` that holds
them all. Everything a model needs is read from these frozen objects.

This module only holds data: reading and validating a scenario file is `planar_robot.scenario`'s,
which builds these objects (and which every other module of the package sits below).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from planar_robot.errors import ScenarioError

# The keys each trajectory kind takes besides `kind` and `duration`; another kind's key is refused.
TRAJECTORY_KINDS: dict[str, tuple[str, ...]] = {
    "circle": ("start", "radius", "frequency", "ramp_time", "orientation_amplitude"),
    "table": ("file",),
    "point_to_point": ("waypoints", "segment_times", "dwell"),
}

LEG_KINDS = ("RRR", "PRR")
# The actuators' drive (docs/howto/servo.md): "prescribed" (each actuated coordinate follows its command
# exactly, the default) or "servo" (a position-controlled motor of finite stiffness); the keys only
# a servo takes, and its named feedforwards (anything else is a CSV file of torques)
DRIVE_KINDS = ("prescribed", "servo")
SERVO_KEYS = ("stiffness", "damping", "rotor_inertia", "feedforward")
FEEDFORWARD_KINDS = ("none", "rigid", "ked2")
LINKS_PER_LEG = {"RRR": 2, "PRR": 1}


def _plain(v: Any) -> Any:
    """A value as plain Python data (tuples and arrays as lists) for a scenario's content."""
    return np.asarray(v).tolist() if isinstance(v, (np.ndarray, tuple)) else v


@dataclass(frozen=True)
class Links:
    density: float
    youngs_modulus: float
    poisson_ratio: float
    width: float
    height: float
    shear_coefficient: float
    yield_strength: float | None = None  # Pa; optional: flexible models warn above it (planar_robot.stress)

    @property
    def area(self) -> float:
        return self.width * self.height

    @property
    def second_moment(self) -> float:
        """Area moment about the out-of-plane axis; `height` lies in the plane of motion."""
        return self.width * self.height**3 / 12.0

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def mass_per_length(self) -> float:
        return self.density * self.area

    @property
    def rotary_inertia_per_length(self) -> float:
        return self.density * self.second_moment

    @property
    def axial_stiffness(self) -> float:
        return self.youngs_modulus * self.area

    @property
    def bending_stiffness(self) -> float:
        return self.youngs_modulus * self.second_moment

    @property
    def shear_stiffness(self) -> float:
        return self.shear_coefficient * self.shear_modulus * self.area


@dataclass(frozen=True)
class Leg:
    """One leg, from the ground to its platform joint C (docs/howto/robot.md).

    RRR: a motor at the base hinge A turns the active link (length link_lengths[0]); the passive
    link (link_lengths[1]) is pinned at the elbow B and at C. PRR: a slider driven along a straight
    rail (through `base`, direction `rail_angle_deg`) carries the link (link_lengths[0]), pinned at
    the slider B and at C. Links are listed from the base to the platform, each with its own
    switch (`flexible`) and material and section (`links`)."""

    kind: str
    base: tuple[float, float]                 # RRR: the base hinge A; PRR: the rail point
    link_lengths: tuple[float, ...]
    flexible: tuple[bool, ...]
    branch: int                                # RRR: the elbow's sign; PRR: +1 the larger slider solution
    platform_vertex_angle_deg: float
    links: tuple[Links, ...]
    rail_angle_deg: float | None = None        # PRR only
    slider_mass: float = 0.0                   # PRR only

    @property
    def prismatic(self) -> bool:
        return self.kind == "PRR"

    @property
    def rail_direction(self) -> np.ndarray:
        """Unit vector along the rail (PRR); the slider coordinate s is measured from `base` along it."""
        a = math.radians(self.rail_angle_deg)
        return np.array([math.cos(a), math.sin(a)])

    @property
    def distal_length(self) -> float:
        """Length of the link that reaches the platform (the passive link of an RRR leg)."""
        return self.link_lengths[-1]

    def content(self) -> dict[str, Any]:
        out = {"kind": self.kind, "base": list(self.base), "link_lengths": list(self.link_lengths),
               "flexible": list(self.flexible), "branch": self.branch,
               "platform_vertex_angle_deg": self.platform_vertex_angle_deg,
               "links": [{f.name: getattr(ln, f.name) for f in fields(ln)} for ln in self.links]}
        if self.prismatic:
            out.update(rail_angle_deg=self.rail_angle_deg, slider_mass=self.slider_mass)
        return out


@dataclass(frozen=True)
class Robot:
    """A rigid triangular platform (side, mass, inertia about its centroid P) on three legs, and the
    lumped mass at every link end. The arrays below are the legs' data stacked (leg i in row i),
    what the vectorised kinematics and dynamics read."""

    legs: tuple[Leg, Leg, Leg]
    platform_side: float
    platform_mass: float
    platform_inertia: float
    lumped_mass: float

    @property
    def circumradius(self) -> float:
        return self.platform_side / math.sqrt(3.0)

    @property
    def platform_vertex_angles_deg(self) -> tuple[float, float, float]:
        return tuple(leg.platform_vertex_angle_deg for leg in self.legs)

    @cached_property
    def platform_vertices_local(self) -> np.ndarray:
        """(3,2) position of vertex j relative to P in the platform frame."""
        g = np.radians(self.platform_vertex_angles_deg)
        return self.circumradius * np.column_stack([np.cos(g), np.sin(g)])

    @cached_property
    def base_joints(self) -> np.ndarray:
        """(3,2): the base hinge A_i of an RRR leg, the rail point of a PRR leg."""
        return np.array([leg.base for leg in self.legs], dtype=float)

    @cached_property
    def prismatic(self) -> np.ndarray:
        """(3,) True for a PRR leg."""
        return np.array([leg.prismatic for leg in self.legs])

    @cached_property
    def rail_directions(self) -> np.ndarray:
        """(3,2) unit vectors along the rails ((1, 0) for an RRR leg: unused)."""
        return np.array([leg.rail_direction if leg.prismatic else (1.0, 0.0) for leg in self.legs])

    @cached_property
    def rail_angles(self) -> np.ndarray:
        """(3,) rail angles (rad; 0 for an RRR leg: unused)."""
        return np.radians([leg.rail_angle_deg if leg.prismatic else 0.0 for leg in self.legs])

    @cached_property
    def proximal_lengths(self) -> np.ndarray:
        """(3,) length of the active link of an RRR leg (0 for a PRR leg)."""
        return np.array([0.0 if leg.prismatic else leg.link_lengths[0] for leg in self.legs])

    @cached_property
    def distal_lengths(self) -> np.ndarray:
        """(3,) length of the link that reaches the platform."""
        return np.array([leg.distal_length for leg in self.legs])

    @cached_property
    def branches(self) -> np.ndarray:
        """(3,) the legs' assembly modes, +1 or -1."""
        return np.array([leg.branch for leg in self.legs], dtype=float)

    @property
    def all_revolute(self) -> bool:
        return not self.prismatic.any()

    @property
    def shortest_link(self) -> float:
        return min(min(leg.link_lengths) for leg in self.legs)

    def geometry(self) -> list[Any]:
        """What the rigid kinematics read (no masses, no sections): the trajectory check's key."""
        return [self.platform_side] + [(leg.kind, leg.base, leg.rail_angle_deg, leg.link_lengths, leg.branch,
                                        leg.platform_vertex_angle_deg) for leg in self.legs]

    def content(self) -> dict[str, Any]:
        return {"legs": [leg.content() for leg in self.legs], "platform_side": self.platform_side,
                "platform_mass": self.platform_mass, "platform_inertia": self.platform_inertia,
                "lumped_mass": self.lumped_mass}


@dataclass(frozen=True)
class Trajectory:
    """The nominal motion of P (`planar_robot.trajectory`); the keys of other kinds are None."""

    kind: str
    start: tuple[float, float] | None
    radius: float | None
    frequency: float | None
    ramp_time: float | None
    orientation_amplitude: float | None
    duration: float
    file: str | None = None
    waypoints: tuple[tuple[float, float, float], ...] | None = None
    segment_times: tuple[float, ...] | None = None
    dwell: float | None = None
    table: Any = field(default=None, repr=False, compare=False)  # kind = "table": its PoseTable

    def content(self) -> dict[str, Any]:
        """The keys of this kind with their values; a table's samples by their hash, not its path."""
        out: dict[str, Any] = {"kind": self.kind, "duration": self.duration}
        for name in TRAJECTORY_KINDS[self.kind]:
            v = getattr(self, name)
            out[name] = np.asarray(v).tolist() if isinstance(v, tuple) else v
        if self.kind == "table":
            out["file"] = "sha256:" + self.table.content_hash
        return out


@dataclass(frozen=True)
class Damping:
    stiffness_proportional: float
    mass_proportional: float


@dataclass(frozen=True)
class Gravity:
    vector: tuple[float, float]


@dataclass(frozen=True)
class Discretization:
    elements_per_link: int
    time_step: float
    output_step: float


@dataclass(frozen=True)
class KedTerms:
    coriolis: bool
    centripetal: bool
    tangential: bool
    rotary_inertia: bool
    shear: bool
    lumped_mass: bool
    geometric_stiffness: bool
    foreshortening: bool
    axial_force_on_slope: bool
    platform_kinematics: bool
    constraint_curvature: bool
    modes_per_link: int
    integrator: str


@dataclass(frozen=True)
class ExudynSettings:
    time_step: float
    ge_element_factor: int
    newton_absolute_tolerance: float
    newton_relative_tolerance: float
    spectral_radius: float


@dataclass(frozen=True)
class Drive:
    """The actuators' drive ([drive], docs/howto/servo.md). kind "prescribed": the servo keys are None.
    kind "servo": per leg (tuples of three) the stiffness k_p (N m/rad, N/m), damping k_d
    (N m s/rad, N s/m) and rotor inertia J (kg m^2; kg on a PRR leg, added to the slider), and the
    feedforward: "none", "rigid", "ked2" or the absolute path of a CSV file of torques (`table`:
    its `planar_robot.drive.FeedforwardTable`, read at validation)."""

    kind: str = "prescribed"
    stiffness: tuple[float, float, float] | None = None
    damping: tuple[float, float, float] | None = None
    rotor_inertia: tuple[float, float, float] | None = None
    feedforward: str | None = None
    table: Any = field(default=None, repr=False, compare=False)

    @property
    def servo(self) -> bool:
        return self.kind == "servo"

    def content(self) -> dict[str, Any]:
        """The drive's keys with their values; a feedforward file by the hash of its samples."""
        if not self.servo:
            return {"kind": self.kind}
        ff = self.feedforward if self.table is None else "sha256:" + self.table.content_hash
        return {"kind": self.kind, "stiffness": list(self.stiffness), "damping": list(self.damping),
                "rotor_inertia": list(self.rotor_inertia), "feedforward": ff}


PRESCRIBED = Drive()


SECTION_TYPES = {
    "robot": Robot, "links": Links, "trajectory": Trajectory, "damping": Damping,
    "gravity": Gravity, "discretization": Discretization, "ked": KedTerms, "exudyn": ExudynSettings,
}


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario. `values` keeps the explicit key values (the file's content)."""

    robot: Robot
    links: Links
    trajectory: Trajectory
    damping: Damping
    gravity: Gravity
    discretization: Discretization
    ked: KedTerms
    exudyn: ExudynSettings
    drive: Drive = PRESCRIBED
    values: dict = field(default_factory=dict, repr=False, compare=False)
    validate: Callable[[dict], "Scenario"] = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        # a read-only copy: the values a scenario was built from cannot change under it (nor under
        # with_values, which starts from them) when the given mapping or a reader's copy is changed
        object.__setattr__(self, "values", read_only(self.values))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every key with its value (defaults filled in, optional keys resolved): the content that
        identifies a run."""
        out = self.sections(SECTION_TYPES)
        if self.drive.servo:  # a prescribed drive adds nothing: its runs keep their content (cache keys)
            out["drive"] = self.drive.content()
        return out

    def sections(self, names) -> dict[str, dict[str, Any]]:
        """`to_dict`'s entries of the named sections (of `SECTION_TYPES`) alone: what a cache key
        that reads only those needs, without forming the others."""
        out: dict[str, dict[str, Any]] = {}
        for section in names:
            obj = getattr(self, section)
            if section in ("robot", "trajectory"):
                out[section] = obj.content()
                continue
            out[section] = {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}
        return out

    def with_values(self, changes: dict[str, Any]) -> "Scenario":
        """A new scenario with dotted keys changed, e.g. {"links.width": 0.004}; validated again (by
        the validation that built this one: `planar_robot.scenario.scenario_from_dict`)."""
        return self.validate(merge_values(self.values, changes))

    # The writers of scenario files, `planar_robot.scenario.scenario_text` and the atomic write of
    # `planar_robot.response`: set by `planar_robot.scenario`, which builds every Scenario (and
    # sets `validate` likewise), since this module sits below both and may not import them.
    text_of: ClassVar[Callable[[dict], str] | None] = None
    write_text: ClassVar[Callable[[Any, str], None] | None] = None

    def to_toml(self) -> str:
        """The scenario file's text: its given keys (`values`; the others are defaults), which
        `planar_robot.scenario.load_scenario` reads back into an equal scenario. A pose table's
        file is named by its absolute path."""
        return type(self).text_of(self.values)

    def save(self, path: str | Path) -> None:
        """Write `to_toml()` to path (atomically: no partial file is left behind)."""
        type(self).write_text(path, self.to_toml())

    def __repr__(self) -> str:
        legs = self.robot.legs
        kinds = [leg.kind for leg in legs]
        name = f"3-{kinds[0]}" if len(set(kinds)) == 1 else "-".join(kinds)
        rigid = sum(not f for leg in legs for f in leg.flexible)
        ln, tr = self.links, self.trajectory
        motion = (f"circle r = {tr.radius:g} m at {tr.frequency:g} Hz" if tr.kind == "circle" else tr.kind)
        given = [f"{s}.{k} = {_plain(v.item() if isinstance(v, np.generic) else v)!r}"
                 for s, c in self.values.items() for k, v in c.items() if k != "legs"]
        legs_given = "legs" in self.values.get("robot", {})
        given = [g if len(g) <= 60 else g[:57] + "..." for g in given]
        shown = ", ".join(given[:6]) + (f", ... ({len(given)} keys)" if len(given) > 6 else "")
        return (f"Scenario({name} robot" + (f" ({rigid} rigid link(s))" if rigid else "")
                + f"; links {ln.width * 1e3:g} x {ln.height * 1e3:g} mm, E = {ln.youngs_modulus:.3g} Pa, "
                f"rho = {ln.density:g} kg/m^3; platform {self.robot.platform_mass:g} kg; trajectory {motion}, "
                f"{tr.duration:g} s; output step {self.discretization.output_step:g} s; "
                + ("robot given as [[robot.legs]]; " if legs_given else "")
                + (f"given: {shown}" if given else "every other key default" if legs_given
                   else "every key default: the paper case") + ")")

    def output_times(self) -> np.ndarray:
        """Output samples t = 0, output_step, ..., duration."""
        n = int(round(self.trajectory.duration / self.discretization.output_step))
        return np.arange(n + 1) * self.discretization.output_step

    def integration_times(self, time_step: float | None = None) -> np.ndarray:
        """Integration instants t = 0, h, ..., duration at the given (default: the scenario's) step."""
        h = self.discretization.time_step if time_step is None else time_step
        n = int(round(self.trajectory.duration / h))
        return np.arange(n + 1) * h


_READ_ONLY = "a Scenario's values are read-only; make a changed scenario with Scenario.with_values({...})"


def _refuse(self, *args, **kwargs):
    raise TypeError(_READ_ONLY)


class ReadOnlyDict(dict):
    """A dict that refuses changes; `dict(x)`, `{**x}` and `copy.deepcopy(x)` give mutable copies."""

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):  # pickling (worker processes) rebuilds it without item assignment
        return ReadOnlyDict, (dict(self),)

    def __copy__(self) -> dict:
        return dict(self)

    def __deepcopy__(self, memo) -> dict:
        return {k: copy.deepcopy(v, memo) for k, v in self.items()}


class ReadOnlyList(list):
    """A list that refuses changes; `list(x)`, `[*x]` and `copy.deepcopy(x)` give mutable copies."""

    __setitem__ = __delitem__ = __iadd__ = __imul__ = append = extend = insert = pop = remove = _refuse
    clear = sort = reverse = _refuse

    def __reduce__(self):
        return ReadOnlyList, (list(self),)

    def __copy__(self) -> list:
        return list(self)

    def __deepcopy__(self, memo) -> list:
        return [copy.deepcopy(v, memo) for v in self]


def read_only(value: Any) -> Any:
    """A read-only deep copy of a raw scenario mapping (its tables and lists; scalars as they are)."""
    if isinstance(value, dict):
        return ReadOnlyDict({k: read_only(v) for k, v in value.items()})
    if isinstance(value, list):
        return ReadOnlyList(read_only(v) for v in value)
    return value


def merge_values(raw: dict[str, dict[str, Any]], changes: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """A copy of a raw scenario mapping with dotted keys ("links.width") set."""
    out = {s: dict(v) for s, v in raw.items()}
    for dotted, value in changes.items():
        section, _, key = dotted.partition(".")
        if not key:
            raise ScenarioError(f"'{dotted}': expected 'section.key'")
        out.setdefault(section, {})[key] = value
    return out
