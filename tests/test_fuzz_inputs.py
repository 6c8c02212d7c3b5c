"""Property-based tests (hypothesis): generated scenario and study files (wrong types, NaN/inf,
extremes, random keys) give either a clean input error (ScenarioError / StudyError, exit 2) or a
valid scenario that the cheap checks accept and the rigid model runs; never another exception.

Values are drawn per key of the schema (so keys added to it are fuzzed too) from the key's own type
and from every other type."""
import math
import os
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from planar_robot.errors import InputError
from planar_robot.limits import check_response
from planar_robot.scenario import SCHEMA, ScenarioError, scenario_from_dict
from studies.models import check_input, run_model
from studies.study import StudyError, study_from_dict

FAST = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 60)), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

extreme_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, 5e-324, 1e-4, 1e-3, 0.5, 1.0, 2.0]),
)
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), extreme_floats,
                    st.text(max_size=8))
anything = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)), max_leaves=8)


def near(default):
    """Values of the default's type near and far from it (the keys' own type)."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(-3, 2 * default + 3) | st.integers(-10**6, 10**6)
    if isinstance(default, float):
        return st.floats(0.5 * default, 1.5 * default) if default else extreme_floats
    if isinstance(default, list):
        return st.lists(st.one_of(extreme_floats, st.lists(extreme_floats, max_size=3)), max_size=4)
    return anything


def key_values(section):
    keys = SCHEMA[section]
    return st.dictionaries(st.sampled_from(sorted(keys)),
                           st.one_of(anything, *(near(k.default) for k in keys.values() if k.default is not None)),
                           max_size=3)


scenario_maps = st.one_of(
    st.fixed_dictionaries({}, optional={s: key_values(s) for s in SCHEMA}),
    st.dictionaries(st.text(max_size=6), anything, max_size=3),  # random sections and keys
    anything,
)


def cheap_checks(raw):
    """Validate; on success the rigid model must run and its response pass the range check."""
    try:
        scenario = scenario_from_dict(raw)
        check_input("rigid", scenario)
    except ScenarioError:
        return None
    short = scenario.with_values({"trajectory.duration": scenario.discretization.output_step
                                  * max(1, round(0.05 / scenario.discretization.output_step))})
    response = run_model("rigid", short)
    assert np.isfinite(response.tau).all()
    check_response(short, response, "rigid")
    return scenario


@pytest.mark.slow
@FAST
@given(scenario_maps)
def test_a_generated_scenario_is_refused_cleanly_or_runs(raw):
    cheap_checks(raw)


@FAST
@given(st.fixed_dictionaries({}, optional={s: key_values(s) for s in ("robot", "links", "trajectory", "discretization")}))
def test_a_generated_scenario_through_toml_is_refused_cleanly_or_runs(raw):
    """The same through the TOML reader (what a file gives: no None, no NaN keys lost)."""
    import io

    def toml_value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(toml_value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f'"{k}" = {toml_value(x)}' for k, x in v.items()) + "}"
        return "None"  # TOML has no null: such a key is left out

    text = io.StringIO()
    for section, keys in raw.items():
        text.write(f"[{section}]\n")
        for key, value in keys.items():
            if "None" not in (tv := toml_value(value)):
                text.write(f"{key} = {tv}\n")
    try:
        parsed = tomllib.loads(text.getvalue())
    except (tomllib.TOMLDecodeError, ValueError):
        return  # not TOML (e.g. mixed-type arrays refused by the reader): read_toml names the file
    cheap_checks(parsed)


study_maps = st.one_of(
    st.fixed_dictionaries({}, optional={
        "name": st.one_of(st.text(max_size=10), anything, st.sampled_from(["../x", "a/b", ".", "ok_name"])),
        "title": anything, "description": anything, "kind": st.one_of(st.sampled_from(["response", "frequencies", "inverse"]), anything),
        "models": st.one_of(st.lists(st.sampled_from(["ked", "rigid", "exudyn-ancf", "nope"]), max_size=3), anything),
        "reference": anything, "x": st.one_of(st.sampled_from(["trajectory.frequency", "links.width"]), anything),
        "base": st.one_of(st.fixed_dictionaries({}, optional={s: key_values(s) for s in ("links", "trajectory")}), anything),
        "options": st.one_of(st.dictionaries(st.sampled_from(["times", "count", "tolerance", "self_convergence"]), anything, max_size=2), anything),
        "sweep": st.one_of(
            st.fixed_dictionaries({"grid": st.dictionaries(st.sampled_from(["trajectory.frequency", "links.width", "x.y"]), anything, max_size=2)}),
            st.fixed_dictionaries({"zip": st.dictionaries(st.sampled_from(["trajectory.radius", "links.height"]), anything, max_size=2)}),
            st.fixed_dictionaries({"case": st.lists(st.dictionaries(st.sampled_from(["label", "values"]), anything, max_size=2), max_size=2)}),
            anything),
    }),
    anything,
)


@FAST
@given(study_maps)
def test_a_generated_study_is_refused_cleanly_or_valid(raw):
    try:
        study = study_from_dict(raw)
    except StudyError:
        return
    assert study.models and study.cases and "/" not in study.name and not study.name.startswith(".")
    for case in study.cases[:3]:  # each case: an input error (recorded as invalid) or a scenario
        try:
            scenario_from_dict(study.raw(case))
        except InputError:
            pass


# --- command options (issue 20: inverse and animate options exited 1 or were accepted at extremes) ---

def paper():
    """The paper case, built once (validating it costs more than an example)."""
    global _PAPER
    if _PAPER is None:
        from planar_robot import paper_case

        _PAPER = paper_case()
    return _PAPER


_PAPER = None
option_values = st.one_of(extreme_floats, st.integers(-10**6, 10**6), st.none(), st.booleans(), st.text(max_size=4))


@pytest.mark.slow
@FAST
@given(st.sampled_from(["newton", "filtered", "plain"]),
       st.fixed_dictionaries({}, optional={name: option_values for name in (
           "tolerance", "max_iterations", "cutoff_ratio", "relaxation", "spacing", "max_correction", "time_step")}))
def test_generated_inverse_options_are_refused_by_name_or_accepted(method, options):
    """Either an InverseOptionError naming one of the given options, or settings the method takes:
    a positive spacing within the representable range and the very time step asked for."""
    from ked_method.inverse import INVERSE_TIME_STEP, inverse_scenario
    from ked_method.newton_krylov import spacing_limits
    from studies.inverse import InverseOptionError, check_inverse_options, check_scenario_options

    scenario = paper()
    try:
        settings = check_inverse_options(method, options)
        check_scenario_options(scenario, method, settings)
    except InverseOptionError as err:
        named = {"--" + k.replace("_", "-") for k, v in options.items() if v is not None}
        assert any(o in str(err) for o in named), (err, options)
        return
    if "time_step" in settings:
        assert inverse_scenario(scenario, settings["time_step"]).discretization.time_step == settings["time_step"]
    if method == "newton" and "spacing" in settings:
        low, high = spacing_limits(scenario, inverse_scenario(scenario, settings.get("time_step", INVERSE_TIME_STEP))
                                   .discretization.time_step)
        assert low <= settings["spacing"] <= high


@FAST
@given(extreme_floats, extreme_floats, extreme_floats)
def test_generated_animation_options_are_refused_by_name_or_drawable(scale, fps, frame_step):
    from studies.pictures import FPS_RANGE, MAX_SCALE, check_animation_options, frame_indices

    scenario = paper()
    try:
        check_animation_options(scale, fps)
        frames = frame_indices(scenario, frame_step)
    except ValueError as err:
        assert any(o in str(err) for o in ("--scale", "--fps", "--frame-step")), err
        return
    assert 0 < scale <= MAX_SCALE and FPS_RANGE[0] <= fps <= FPS_RANGE[1] and 1 <= len(frames) <= 1501
    assert 1 <= round(1000.0 / fps)  # a GIF delay the writer can store


reachable_pose = st.tuples(st.floats(-0.03, 0.03), st.floats(0.13, 0.17), st.floats(-0.02, 0.02)).map(list)
waypoint = st.one_of(reachable_pose, reachable_pose, st.lists(extreme_floats, min_size=1, max_size=4))


@FAST
@given(st.data())
def test_generated_waypoints_are_refused_by_key_or_followed(data):
    """A point-to-point trajectory of generated waypoints (mostly reachable poses, some garbage),
    segment times (mostly one per segment) and dwell: either refused naming a trajectory key, or a
    trajectory that passes through every waypoint at the end of its segment, at rest there."""
    from planar_robot.trajectory import nominal_pose

    points = data.draw(st.one_of(st.lists(reachable_pose, min_size=2, max_size=4), st.lists(waypoint, max_size=5)))
    count = data.draw(st.sampled_from([max(len(points) - 1, 0)] * 3 + [len(points), 0]))
    in_ms = st.integers(50, 600).map(lambda k: k / 1000)   # whole milliseconds: the output grid
    segment_times = data.draw(st.lists(st.one_of(in_ms, in_ms, extreme_floats), min_size=count, max_size=count))
    dwell = data.draw(st.one_of(st.integers(0, 300).map(lambda k: k / 1000), extreme_floats))
    raw = {"trajectory": {"kind": "point_to_point", "waypoints": points, "segment_times": segment_times,
                          "dwell": dwell}}
    try:
        scenario = scenario_from_dict(raw)
    except ScenarioError as err:
        assert "trajectory" in str(err), err
        return
    event("followed")
    ends = np.cumsum([t + scenario.trajectory.dwell for t in scenario.trajectory.segment_times])
    starts = np.r_[0.0, ends[:-1]]
    arrivals = starts + np.array(scenario.trajectory.segment_times)
    pose, velocity, _ = nominal_pose(scenario.trajectory, np.r_[0.0, arrivals])
    assert np.allclose(pose, np.array(scenario.trajectory.waypoints), atol=1e-12)
    assert np.abs(velocity).max() < 1e-9
