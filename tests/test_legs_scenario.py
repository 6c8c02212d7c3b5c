"""Robots as legs ([[robot.legs]]): a bad description is refused on the command line with exit 2,
naming the leg and the key (or the instant and the leg), and nothing is written; the example
robots run."""
import re

import numpy as np
import pytest

from legs_toml import ROBOTS, example, write  # tests/ helper
from planar_robot.kinematics import SERIAL_TOLERANCE, check_times, platform_vertices
from planar_robot.scenario import LEGACY_ROBOT_KEYS, SCHEMA, ScenarioError, load_scenario, scenario_from_dict
from planar_robot.trajectory import nominal_pose
from studies.cli import main


def refused(tmp_path, capsys, doc) -> str:
    """Run the description on the rigid model; assert exit 2 and no output; return stderr."""
    f = write(tmp_path / "robot.toml", doc)
    out = tmp_path / "out"
    assert main(["run", str(f), "--model", "rigid", "--out", str(out)]) == 2
    assert not out.exists()
    return capsys.readouterr().err


def changed(name, leg, **keys):
    """The example `name` with keys of leg `leg` (0-based) set (None: removed)."""
    doc = example(name)
    for key, v in keys.items():
        if v is None:
            doc["robot"]["legs"][leg].pop(key)
        else:
            doc["robot"]["legs"][leg][key] = v
    return doc


@pytest.mark.parametrize("name", sorted(p.stem for p in ROBOTS.glob("*.toml")))
def test_every_example_robot_runs_on_the_rigid_model(tmp_path, name):
    assert main(["run", str(ROBOTS / f"{name}.toml"), "--model", "rigid", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "response.csv").stat().st_size > 0


BAD_LEGS = [
    # (example, leg, keys, the message's words)
    ("3prr", 1, {"kind": "RPR"}, "'robot.legs' leg 2: 'kind' = 'RPR': must be one of ['RRR', 'PRR']"),
    ("3prr", 2, {"kind": None}, "'robot.legs' leg 3: 'kind' is required"),
    ("3prr", 1, {"rail_angle_deg": float("nan")}, "'robot.legs' leg 2 (PRR): 'rail_angle_deg': expected a finite number, got nan"),
    ("3prr", 1, {"rail_angle_deg": float("inf")}, "'robot.legs' leg 2 (PRR): 'rail_angle_deg': expected a finite number, got inf"),
    ("3prr", 1, {"rail_angle_deg": None}, "'robot.legs' leg 2 (PRR): 'rail_angle_deg' is required"),
    ("3prr", 0, {"rail_angle_deg": "east"}, "'robot.legs' leg 1 (PRR): 'rail_angle_deg': expected a finite number, got 'east'"),
    ("3prr", 2, {"rail_point": [0.0, 0.1, 0.2]}, "'robot.legs' leg 3 (PRR): 'rail_point' = [0.0, 0.1, 0.2]: must have two entries"),
    ("3prr", 2, {"rail_point": None}, "'robot.legs' leg 3 (PRR): 'rail_point' is required"),
    ("mixed", 0, {"base_point": [0.0]}, "'robot.legs' leg 1 (RRR): 'base_point' = [0.0]: must have two entries"),
    ("mixed", 2, {"link_lengths": [0.2, 0.2]}, "'robot.legs' leg 3 (PRR): 'link_lengths' = [0.2, 0.2]: must have 1 entry"),
    ("mixed", 1, {"link_lengths": [0.2]}, "'robot.legs' leg 2 (RRR): 'link_lengths' = [0.2]: must have 2 entries"),
    ("mixed", 1, {"flexible": [True]}, "'robot.legs' leg 2 (RRR): 'flexible' = [true]: must have 2 entries"),
    ("3prr", 0, {"flexible": [True, False]}, "'robot.legs' leg 1 (PRR): 'flexible' = [true, false]: must have 1 entry"),
    ("mixed", 0, {"widths": [0.003]}, "'robot.legs' leg 1 (RRR): 'widths' = [0.003]: must have 2 entries"),
    ("mixed", 2, {"heights": [0.003, 0.003]}, "'robot.legs' leg 3 (PRR): 'heights' = [0.003, 0.003]: must have 1 entry"),
    ("3prr", 1, {"branch": 0}, "'robot.legs' leg 2 (PRR): 'branch' = 0: must be +1 or -1"),
    ("mixed", 0, {"branch": 2}, "'robot.legs' leg 1 (RRR): 'branch' = 2: must be +1 or -1"),
    ("mixed", 0, {"branch": 1.0}, "'robot.legs' leg 1 (RRR): 'branch': expected an integer"),
    ("mixed", 0, {"slider_mass": 0.1}, "'robot.legs' leg 1 (RRR): 'slider_mass' belongs to a PRR leg"),
    ("mixed", 1, {"rail_point": [0.0, 0.0]}, "'robot.legs' leg 2 (RRR): 'rail_point' belongs to a PRR leg"),
    ("3prr", 0, {"base_point": [0.0, 0.0]}, "'robot.legs' leg 1 (PRR): 'base_point' belongs to an RRR leg"),
    ("3prr", 2, {"elbow": 1}, "'robot.legs' leg 3: unknown key 'elbow'"),
    ("3prr", 2, {"slider_mass": -0.2}, "'robot.legs' leg 3 (PRR): 'slider_mass' = -0.2: must be non-negative"),
    ("3prr", 2, {"platform_vertex_angle_deg": None}, "'robot.legs' leg 3 (PRR): 'platform_vertex_angle_deg' is required"),
    # a PRR leg whose rail lies farther from its platform joint than the link reaches
    ("3prr", 1, {"rail_point": [0.5, 0.5]}, "trajectory unreachable at t = 0 s: platform joint 2 at (0.0210, 0.1621) m "
                                           "is out of reach of leg 2 (PRR)"),
]


@pytest.mark.parametrize("name, leg, keys, words", BAD_LEGS)
def test_a_bad_leg_is_refused_naming_the_leg_and_key(tmp_path, capsys, name, leg, keys, words):
    err = refused(tmp_path, capsys, changed(name, leg, **keys))
    assert words in err


def test_an_unreachable_prr_start_says_how_far_the_rail_is():
    """The distance in the message is the platform joint's from the rail, beyond the link."""
    sc = load_scenario(ROBOTS / "3prr.toml")
    C = platform_vertices(sc.robot, nominal_pose(sc.trajectory, np.array([0.0]))[0])[0][0, 1]
    point, angle = np.array([0.5, 0.5]), np.radians(120.0)
    d = C - point
    across = abs(np.cos(angle) * d[1] - np.sin(angle) * d[0])
    assert across > 0.2
    with pytest.raises(ScenarioError, match=rf"{across:.4f} m from its rail, more than its link's 0\.2 m"):
        scenario_from_dict(changed("3prr", 1, rail_point=[0.5, 0.5]))


@pytest.mark.parametrize("lengths", [1.1, 1.5, 1.9])
def test_a_rail_one_to_two_link_lengths_away_is_out_of_reach_not_a_singularity(lengths):
    """Leg 1's rail (horizontal) moved down until its platform joint is `lengths` link lengths
    from it at the start: the link cannot reach it (the reach measure, distance over the link's
    length, is above 1). Refused as out of reach, naming the leg and that distance, both by the
    trajectory check of the scenario and by the inverse kinematics of the pose itself; not as the
    serial singularity of a link across its rail, which is where a leg stands at exactly one
    link's length."""
    from planar_robot.kinematics import commanded_motion

    base = load_scenario(ROBOTS / "3prr.toml")
    C1 = platform_vertices(base.robot, nominal_pose(base.trajectory, np.array([0.0]))[0])[0][0, 0]
    distance = lengths * 0.2
    doc = changed("3prr", 0, rail_point=[-0.03, float(C1[1] - distance)])
    words = rf"out of reach of leg 1 \(PRR\): {distance:.4f} m from its rail, more than its link's 0\.2 m"
    with pytest.raises(ScenarioError, match=r"trajectory unreachable at t = 0 s: .*" + words):
        scenario_from_dict(doc)
    unchecked = scenario_from_dict(doc, check_motion=False)
    with pytest.raises(ScenarioError, match=r"pose out of reach at t = 0 s: .*" + words):
        commanded_motion(unchecked, np.array([0.0, 0.01]))


@pytest.mark.parametrize("count", [2, 4])
def test_a_platform_on_other_than_three_legs_is_refused(tmp_path, capsys, count):
    doc = example("3prr")
    doc["robot"]["legs"] = (doc["robot"]["legs"] * 2)[:count]
    assert f"'robot.legs': {count} legs given; the platform is carried by three" in refused(tmp_path, capsys, doc)


@pytest.mark.parametrize("key", LEGACY_ROBOT_KEYS)
def test_legacy_robot_keys_together_with_legs_are_refused(tmp_path, capsys, key):
    doc = example("mixed")
    doc["robot"] = {key: SCHEMA["robot"][key].default, **doc["robot"]}
    assert f"'robot.{key}' and 'robot.legs' are both given" in refused(tmp_path, capsys, doc)


def test_a_prr_link_near_perpendicular_to_its_rail_is_a_serial_singularity(tmp_path, capsys):
    """Leg 1's rail (horizontal) moved up until, at the top of the circle, its platform joint is
    0.9995 of the link's length from the rail: the link stands within 1.8 deg of perpendicular to
    the rail there (|cos| = 0.032), but not at the start. The message names the leg and the first
    instant, which an independent evaluation of the measure confirms: below the tolerance there,
    above it at every instant of the check grid before."""
    base = load_scenario(ROBOTS / "3prr.toml")
    t = check_times(base)
    C1 = platform_vertices(base.robot, nominal_pose(base.trajectory, t)[0])[0][:, 0]
    height = C1[:, 1].max() - 0.9995 * 0.2
    err = refused(tmp_path, capsys, changed("3prr", 0, rail_point=[-0.03, float(height)]))
    assert "serial singularity" in err and "link of leg 1 (PRR) nearly perpendicular to its rail" in err
    when = float(re.search(r"at t = ([0-9.e+-]+) s", err).group(1))

    def measure(t):  # |cos(beta - rail angle)| = sqrt(1 - (distance from the rail / l)^2); rail along x
        y = platform_vertices(base.robot, nominal_pose(base.trajectory, np.atleast_1d(t))[0])[0][:, 0, 1]
        return np.sqrt(1.0 - ((y - height) / 0.2) ** 2)

    assert 0.0 < when < base.trajectory.duration
    assert measure(when)[0] < SERIAL_TOLERANCE
    assert measure(t[t < when]).min() >= SERIAL_TOLERANCE
    value = float(re.search(r"\| = ([0-9.e+-]+) <", err).group(1))
    assert value == pytest.approx(measure(when)[0], rel=1e-2)
