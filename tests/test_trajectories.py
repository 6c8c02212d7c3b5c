"""The user's own trajectories: pose tables (kind = "table") and rest-to-rest point-to-point
motions (kind = "point_to_point"): exact derivatives, every bad table refused by the command line
naming the file and the problem (exit 2, no output), the circle reproduced from a table of its
samples by every model, the cache key holding the table's content, and the residual vibration."""
import shutil

import numpy as np
import pandas as pd
import pytest

from planar_robot import ScenarioError, load_scenario, paper_case, scenario_from_dict
from planar_robot.dynamics import simulate_rigid
from planar_robot.trajectory import nominal_pose, rest_to_rest, rest_windows
from studies.cli import main
from studies.metrics import discrepancies, relative_l2, residual_vibration
from studies.models import run_model
from studies.runner import case_key
from studies.study import DEFINITIONS, load_study
from test_scenario import serial_singular_start

PICK = {"kind": "point_to_point", "waypoints": [[0.0, 0.15, 0.0], [0.03, 0.13, 0.01], [-0.02, 0.17, -0.01]],
        "segment_times": [0.3, 0.4], "dwell": 0.1}


def write_table(path, t, pose):
    pd.DataFrame({"t": t, "X": pose[:, 0], "Y": pose[:, 1], "phi": pose[:, 2]}).to_csv(
        path, index=False, float_format="%.17g")
    return path


@pytest.fixture(scope="module")
def circle_table(tmp_path_factory):
    """The paper's circle sampled every 1 ms, as a pose table."""
    t = np.arange(1501) * 1e-3
    return write_table(tmp_path_factory.mktemp("table") / "circle.csv", t, nominal_pose(paper_case().trajectory, t)[0])


def test_table_interpolant_has_the_circles_derivatives(circle_table):
    circle = paper_case()
    table = scenario_from_dict({"trajectory": {"kind": "table", "file": str(circle_table)}})
    assert table.trajectory.duration == 1.5
    t = circle.integration_times()
    for exact, spline, scale in zip(nominal_pose(circle.trajectory, t), nominal_pose(table.trajectory, t),
                                    (1e-9, 1e-8, 1e-5)):
        assert np.max(np.abs(spline - exact)) < scale * np.max(np.abs(exact))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["ked", "exudyn-ancf", "rigid"])
def test_table_sampled_from_the_circle_reproduces_the_circle_run(circle_table, model):
    circle = paper_case()
    table = scenario_from_dict({"trajectory": {"kind": "table", "file": str(circle_table)}})
    a, b = run_model(model, circle).to_frame(), run_model(model, table).to_frame()
    for c in a.columns[1:]:
        if np.linalg.norm(a[c]) > 0:
            assert relative_l2(b[c].to_numpy(), a[c].to_numpy()) < 1e-3, c
        else:  # the rigid model has no errors
            assert np.max(np.abs(b[c])) < 1e-12, c
    if model != "rigid":  # and the oscillating moments
        d = discrepancies(run_model(model, table), run_model(model, circle), simulate_rigid(circle))
        assert max(v for k, v in d.items() if k.startswith("l2_")) < 1e-3


def test_point_to_point_is_rest_to_rest_through_the_waypoints_with_exact_derivatives():
    s = scenario_from_dict({"trajectory": PICK})
    tr = s.trajectory
    assert tr.duration == pytest.approx(0.3 + 0.4 + 2 * 0.1)
    t = s.integration_times(2.5e-4)   # fine enough for the finite differences' h^2 error
    pose, vel, acc = nominal_pose(tr, t)
    h = t[1] - t[0]
    assert np.max(np.abs(np.gradient(pose, h, axis=0) - vel)[1:-1]) < 1e-5 * np.max(np.abs(vel))
    assert np.max(np.abs(np.gradient(vel, h, axis=0) - acc)[1:-1]) < 1e-4 * np.max(np.abs(acc))
    for k, when in enumerate([0.0, 0.3, 0.4, 0.8, 0.9]):
        at = nominal_pose(tr, np.array([when]))
        assert np.allclose(at[0][0], PICK["waypoints"][[0, 1, 1, 2, 2][k]], atol=1e-15)
        assert np.allclose(at[1], 0.0, atol=1e-15) and np.allclose(at[2], 0.0, atol=1e-15)
    # jerk-continuous: the profile's third derivative vanishes at both ends
    tau = np.linspace(0.0, 1.0, 100001)
    jerk = np.gradient(rest_to_rest(tau)[2], tau)
    assert np.all(np.abs(jerk[[0, -1]]) < 1e-3 * np.max(np.abs(jerk)))
    assert np.allclose(rest_windows(tr), [(0.3, 0.4), (0.8, 0.9)])


def test_residual_vibration_is_the_peak_error_in_the_dwell_windows():
    s = scenario_from_dict({"trajectory": PICK, "discretization": {"time_step": 1e-3}})
    response = run_model("ked", s)
    res = residual_vibration(response, rest_windows(s.trajectory))
    inside = ((response.t >= 0.3) & (response.t <= 0.4)) | ((response.t >= 0.8) & (response.t <= 0.9))
    assert res["residual_dy"] == np.max(np.abs(response.dy[inside])) > 0
    assert res["residual_dy"] < np.max(np.abs(response.dy))  # the peak is during the motion


def test_relative_table_path_is_relative_to_the_scenario_file_and_the_cache_holds_its_content(
        tmp_path, circle_table, monkeypatch):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    shutil.copy(circle_table, tmp_path / "a" / "poses.csv")
    shutil.copy(circle_table, tmp_path / "b" / "other.csv")
    (tmp_path / "a" / "s.toml").write_text('[trajectory]\nkind = "table"\nfile = "poses.csv"\nduration = 1.0\n')
    monkeypatch.chdir(tmp_path)
    s = load_scenario(tmp_path / "a" / "s.toml")
    moved = scenario_from_dict({"trajectory": {"kind": "table", "file": "b/other.csv", "duration": 1.0}})
    assert case_key(s.to_dict(), "ked", "v") == case_key(moved.to_dict(), "ked", "v")
    pose = nominal_pose(paper_case().trajectory, np.arange(1501) * 1e-3)[0]
    pose[700:, 1] += 1e-6
    write_table(tmp_path / "b" / "other.csv", np.arange(1501) * 1e-3, pose)
    changed = scenario_from_dict({"trajectory": {"kind": "table", "file": "b/other.csv", "duration": 1.0}})
    assert case_key(s.to_dict(), "ked", "v") != case_key(changed.to_dict(), "ked", "v")


def test_the_standard_study_finds_its_table_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = load_study(DEFINITIONS / "12_trajectories.toml")
    scenarios = [study.scenario(c) for c in study.cases]
    assert {s.trajectory.kind for s in scenarios} == {"point_to_point", "table"}
    assert all(rest_windows(s.trajectory) for s in scenarios)


@pytest.mark.slow
def test_inverse_works_with_a_table_trajectory(tmp_path, circle_table):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[trajectory]\nkind = "table"\nfile = "{circle_table}"\nduration = 1.0\n'
                        '[discretization]\ntime_step = 1e-3\n')
    assert main(["inverse", str(scenario), "--out", str(tmp_path / "out")]) == 0
    assert len(pd.read_csv(tmp_path / "out" / "joint_motion.csv")) == 1001


# --- bad tables: each check, by the command line, naming the file and the problem ----------------

def rest_ramp(n=50, step=0.01):
    t = np.arange(n) * step
    u = rest_to_rest(t / t[-1])[0]
    return t, np.column_stack([0.01 * u, 0.15 + 0.01 * u, 0.0 * u])


def constant(pose, n=20):
    return np.arange(n) * 0.01, np.tile(pose, (n, 1))


def table_text(t, pose, header="t,X,Y,phi"):
    return header + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in np.column_stack([t, pose])) + "\n"


def with_value(lines, line, column, value):
    """The table's text with one field replaced (line 0 is the header)."""
    fields = lines[line].split(",")
    fields[column] = value
    return "\n".join(lines[:line] + [",".join(fields)] + lines[line + 1:]) + "\n"


def bad_tables():
    t, p = rest_ramp()
    good = table_text(t, p)
    lines = good.splitlines()
    moving = t.copy()
    return [
        ("missing", None, "pose table not found"),
        ("header", good.replace("t,X,Y,phi", "t,X,Y"), "the header must name the columns t, X, Y, phi"),
        ("columns", table_text(t, np.column_stack([p, p[:, :1]]), "t,X,Y,phi,z"), "found t, X, Y, phi, z"),
        ("text", with_value(lines, 5, 2, "abc"), "line 6, column Y: 'abc' is not a finite number"),
        ("nan", with_value(lines, 8, 3, "nan"), "line 9, column phi: 'nan' is not a finite number"),
        # 1e154 and above overflowed in the spline's linear algebra: "SVD did not converge", exit 1
        ("huge", with_value(lines, 7, 1, "1e154"), "line 8, column X: '1e154' is out of range"),
        ("huge_time", with_value(lines, 50, 0, "1e300"), "line 51, column t: '1e300' is out of range"),
        ("short", table_text(t[:5], p[:5]), "5 sample(s); a quintic spline needs at least 6"),
        ("start", table_text(t + 0.01, p), "t must start at 0, the first sample is at t = 0.01 s"),
        ("order", table_text(np.where(np.arange(len(t)) == 10, t[9], moving), p),
         "t must increase strictly: line 12 has t = 0.09 s after 0.09 s"),
        ("short_time", good, "covers t = 0 .. 0.49 s, less than trajectory.duration = 0.6 s"),
        ("moving", table_text(t, np.column_stack([0.01 * t, 0.15 + 0 * t, 0 * t])),
         "does not start at rest: its first samples imply a velocity (X', Y', phi') = (0.01 m/s"),
        ("unreachable", table_text(*constant([0.0, 0.5, 0.0])), "trajectory unreachable at t = 0 s"),
        ("singular", table_text(*constant(serial_singular_start() + [0.0])), "serial singularity at t = 0 s"),
    ]


@pytest.mark.parametrize("name, text, message", bad_tables(), ids=[b[0] for b in bad_tables()])
def test_a_bad_table_exits_2_naming_the_file_and_the_problem_and_writes_nothing(tmp_path, capsys, name, text,
                                                                                message):
    table = tmp_path / "poses.csv"
    if text is not None:
        table.write_text(text)
    duration = "duration = 0.6\n" if name == "short_time" else ""
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[trajectory]\nkind = "table"\nfile = "poses.csv"\n{duration}')
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--model", "rigid", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(table) in err and message in err, err
    assert not out.exists()


KIND_KEYS = [
    ({"kind": "table", "file": "x.csv", "radius": 0.01}, "'trajectory.radius' belongs to kind = \"circle\""),
    ({"file": "x.csv"}, "'trajectory.file' belongs to kind = \"table\", not to kind = \"circle\""),
    ({**PICK, "frequency": 1.0}, "'trajectory.frequency' belongs to kind = \"circle\""),
    ({"kind": "table", "dwell": 0.1}, "'trajectory.dwell' belongs to kind = \"point_to_point\""),
    ({"kind": "table"}, "'trajectory.file' is required with kind = \"table\""),
    ({"kind": "point_to_point", "waypoints": PICK["waypoints"]}, "'trajectory.segment_times' is required"),
    ({**PICK, "segment_times": [0.3]}, "'trajectory.segment_times' has 1 entries; 3 waypoints need 2"),
    ({**PICK, "waypoints": [[0.0, 0.15]]}, "'trajectory.waypoints'"),
    ({**PICK, "segment_times": [0.3, 0.0]}, "'trajectory.segment_times'"),
    # a continuous path out of the workspace crosses its boundary, where a chain's links align: on
    # the default integration grid (1e-3 s) the first instant beyond it is out of reach (on a 2.5e-4
    # s grid an instant in the narrow band of the serial singularity is met first)
    ({**PICK, "waypoints": [[0.0, 0.15, 0.0], [0.0, 0.5, 0.0], [0.0, 0.15, 0.0]]}, "trajectory unreachable at t = "),
]


@pytest.mark.parametrize("trajectory, message", KIND_KEYS)
def test_the_keys_of_another_kind_are_refused(trajectory, message):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"trajectory": trajectory})
    assert message in str(err.value)
