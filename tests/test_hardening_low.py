"""Regression tests of issue 27's low-severity findings: messages that name the leg, the key, the
file and the instant; inputs refused rather than guessed; no shared mutable state; no partial
output; the exit code of a failure of the environment."""
import copy
import os
import pickle
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from planar_robot.errors import ScenarioError, SolverError
from planar_robot.scenario import load_scenario, paper_case, scenario_from_dict
from studies.cli import main
from studies.study import ROBOTS

ROOT = Path(__file__).resolve().parent.parent


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


# --- messages name the leg as the README promises ("leg N (RRR)"), and the instant ----------------

@pytest.mark.parametrize("robot", [None, "3rrr_paper.toml"])
def test_an_rrr_leg_out_of_reach_is_named_as_a_leg(robot):
    base = {} if robot is None else copy.deepcopy(load_scenario(ROBOTS / robot).values)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({**base, "trajectory": {"start": [0.0, 0.5]}})
    message = str(err.value)
    assert "out of reach of leg 1 (RRR): 0." in message and "from its base point, more than its links' 0.2 + 0.2 = 0.4 m" in message
    assert "chain" not in message and "A1" not in message and "l1 + l2" not in message


def test_an_rrr_leg_at_a_serial_singularity_is_named_as_a_leg():
    from tests.test_scenario import serial_singular_start

    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"trajectory": {"start": serial_singular_start(), "radius": 0.0}})
    assert "links of leg 1 (RRR) nearly aligned" in str(err.value) and "chain" not in str(err.value)


@pytest.mark.parametrize("robot, leg", [("3prr.toml", 0), ("mixed.toml", 2), ("3rrr_paper.toml", 1)])
def test_a_leg_driven_out_of_reach_is_named_with_the_instant(robot, leg):
    from planar_robot.joint_motion import JointMotion, per_leg_columns
    from planar_robot.kinematics import commanded_motion

    s = load_scenario(ROBOTS / robot).with_values({"trajectory.duration": 0.5})
    t = s.output_times()
    joint = commanded_motion(s, t).joint.copy()
    joint[:, leg] += 2.0 * (t / t[-1]) ** 3  # this leg's actuator driven far from the trajectory's
    motion = JointMotion(t, joint, tuple(per_leg_columns(s.robot)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the diverging Newton iterates do not warn either
        with pytest.raises(ScenarioError) as err:
            commanded_motion(s, t, motion)
    kind = s.robot.legs[leg].kind
    coordinate = "s" if kind == "PRR" else "theta"
    assert (f"found no platform pose at t = 0." in str(err.value)
            and f"leg {leg + 1} ({kind}) at {coordinate}_{leg + 1} = " in str(err.value)), str(err.value)


# --- a length or position far beyond any robot is refused, without a numpy warning ---------------

@pytest.mark.parametrize("where, key, value", [
    (0, "link_lengths", [1e300, 0.2]), (0, "link_lengths", [0.2, 1e200]), (1, "base_point", [1e300, 0.0]),
    (None, "platform_side", 1e300), (None, "radius", 1e300), (None, "start", [0.0, 1e200])])
def test_a_huge_length_is_a_clean_validation_error(where, key, value):
    raw = copy.deepcopy(load_scenario(ROBOTS / "3rrr_paper.toml").values)
    if where is not None:
        raw["robot"]["legs"][where][key] = value
    else:
        raw.setdefault("trajectory" if key in ("radius", "start") else "robot", {})[key] = value
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning fails the test
        with pytest.raises(ScenarioError, match=rf"{key}' = .*must lie within \+-1e\+06 m"):
            scenario_from_dict(raw)


def test_a_huge_rail_point_is_refused_naming_the_leg():
    raw = copy.deepcopy(load_scenario(ROBOTS / "3prr.toml").values)
    raw["robot"]["legs"][2]["rail_point"] = [0.0, -1e300]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ScenarioError, match=r"'robot.legs' leg 3 \(PRR\): 'rail_point' .*within"):
            scenario_from_dict(raw)


# --- joint-motion files ------------------------------------------------------------------------

def motion_text(columns: list[str], rows: int = 5, cell=None) -> str:
    lines = [",".join(columns)]
    for k in range(rows):
        values = [f"{0.1 * k:g}"] + ["0.5"] * (len(columns) - 1)
        if cell is not None and k == 2:
            values[1] = cell
        lines.append(",".join(values))
    return "\n".join(lines) + "\n"


def test_a_joint_motion_with_two_column_sets_is_refused_naming_both(tmp_path):
    from planar_robot.joint_motion import read_joint_motion

    f = write(tmp_path / "both.csv", motion_text(["t", "theta1", "theta2", "theta3", "theta_1", "theta_2", "theta_3"]))
    with pytest.raises(ScenarioError, match=r"both.csv: ambiguous columns: both theta1, theta2, theta3 and "
                                            r"theta_1, theta_2, theta_3 are given"):
        read_joint_motion(f)
    g = write(tmp_path / "mixed.csv", motion_text(["t", "theta_1", "theta_2", "theta_3", "s_3"]))
    with pytest.raises(ScenarioError, match="ambiguous columns: both theta_1, theta_2, theta_3 and theta_1, theta_2, s_3"):
        read_joint_motion(g)
    assert read_joint_motion(write(tmp_path / "one.csv", motion_text(["t", "theta_1", "theta_2", "theta_3"]))).theta.shape == (5, 3)


@pytest.mark.parametrize("cell, shown", [("nan", "'nan'"), ("NaN", "'NaN'"), ("inf", "'inf'"), ("abc", "'abc'"),
                                         ("", "an empty cell")])
def test_a_joint_motion_cell_is_shown_as_written(tmp_path, cell, shown):
    from planar_robot.joint_motion import read_joint_motion

    f = write(tmp_path / "m.csv", motion_text(["t", "theta1", "theta2", "theta3"], cell=cell))
    with pytest.raises(ScenarioError) as err:
        read_joint_motion(f)
    assert f"row 3, column theta1: {shown} is not a finite number" in str(err.value)


def test_a_missing_joint_motion_column_is_named_among_the_robots_own_columns(tmp_path, capsys):
    f = write(tmp_path / "m.csv", motion_text(["t", "s_1", "s_2"]))
    scenario = ROBOTS / "3prr.toml"
    assert main(["run", str(scenario), "--model", "rigid", "--out", str(tmp_path / "o"), "--joint-motion", str(f)]) == 2
    err = capsys.readouterr().err
    assert "missing column(s) s_3; expected t, s_1, s_2, s_3 for this robot's legs" in err
    assert "theta1" not in err
    assert not (tmp_path / "o" / "response.csv").exists()


def test_a_joint_motion_of_another_robot_is_refused_when_read(tmp_path):
    from planar_robot.joint_motion import read_joint_motion

    f = write(tmp_path / "m.csv", motion_text(["t", "theta_1", "theta_2", "theta_3"]))
    with pytest.raises(ScenarioError, match=r"m.csv: joint motion: columns t, theta_1, theta_2, theta_3 do not match "
                                            r"this robot's legs; expected t, s_1, s_2, s_3"):
        read_joint_motion(f, load_scenario(ROBOTS / "3prr.toml").robot)


@pytest.mark.parametrize("given", [5, 0.1, ["a.csv"], np.zeros((4, 4))])
def test_run_names_a_joint_motion_of_the_wrong_type(given):
    import flex3rrr as fx

    with pytest.raises(TypeError, match=rf"joint_motion: expected a JointMotion or the path of a joint-motion CSV "
                                        rf"file, got {type(given).__name__}"):
        fx.run(paper_case(), "rigid", joint_motion=given)


# --- the Python API ----------------------------------------------------------------------------

def test_simulate_many_names_the_case_of_a_model_failure(monkeypatch):
    import flex3rrr as fx
    import studies.api as api

    real = api.run_model

    def failing_on_the_second(model, scenario, *rest, **kw):
        if scenario.links.height == 0.004:
            raise SolverError("left the physically meaningful range at t = 0.1 s", time_reached=0.1)
        return real(model, scenario, *rest, **kw)

    monkeypatch.setattr(api, "run_model", failing_on_the_second)
    base = paper_case().with_values({"trajectory.duration": 0.1})
    cases = [base, base.with_values({"links.height": 0.004})]
    with pytest.raises(SolverError) as err:
        fx.simulate_many(cases, "rigid")
    assert str(err.value) == "scenario 1: left the physically meaningful range at t = 0.1 s"
    assert err.value.time_reached == 0.1
    returned = fx.simulate_many(cases, "rigid", on_error="return")
    assert str(returned[1]) == "left the physically meaningful range at t = 0.1 s"  # as it came, in its place


def test_a_scenarios_values_are_read_only_and_never_shared():
    s = load_scenario(ROBOTS / "3rrr_paper.toml")
    for change in (lambda v: v["robot"].__setitem__("platform_mass", 1.0), lambda v: v.__setitem__("links", {}),
                   lambda v: v["robot"]["legs"].append({}), lambda v: v["robot"]["legs"][0].update(branch=-1),
                   lambda v: v["robot"]["legs"][0]["link_lengths"].__setitem__(0, 0.3),
                   lambda v: v.pop("robot"), lambda v: v["robot"]["legs"].sort()):
        with pytest.raises(TypeError, match="read-only.*with_values"):
            change(s.values)
    assert s.with_values({}).to_dict() == s.to_dict()
    # the mapping a scenario was built from is the caller's: changing it changes no scenario
    raw = {"links": {"width": 0.004}}
    built = scenario_from_dict(raw)
    raw["links"]["width"] = 0.01
    assert built.links.width == 0.004 and built.with_values({}).links.width == 0.004
    # copies are plain and mutable, and a copy is what with_values and a study take
    legs = copy.deepcopy(s.values["robot"]["legs"])
    legs[1]["flexible"] = [True, False]
    assert type(legs) is list and type(legs[1]) is dict
    assert s.with_values({"robot.legs": legs}).robot.legs[1].flexible == (True, False)
    assert s.robot.legs[1].flexible == (True, True)
    assert [{**leg} for leg in s.values["robot"]["legs"]][0]["kind"] == "RRR"
    back = pickle.loads(pickle.dumps(s))  # worker processes get the scenario by pickle
    assert back.values == s.values and back.with_values({}).to_dict() == s.to_dict()


# --- the command line: paths and the environment -----------------------------------------------

def test_out_inside_a_file_is_named_as_a_file(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("mine\n")
    assert main(["run", str(write(tmp_path / "empty.toml", "")), "--model", "rigid", "--out", str(a_file / "sub")]) == 2
    err = capsys.readouterr().err
    assert f"{a_file} is a file, not a folder" in err and "not writable" not in err
    assert a_file.read_text() == "mine\n"


@pytest.fixture
def full_disk(monkeypatch):
    """Every file written through a temporary file in `folder` lands on /dev/full (ENOSPC)."""
    real = os.fdopen

    def fdopen(fd, *args, **kwargs):
        target = os.readlink(f"/proc/self/fd/{fd}")
        if Path(target).name.startswith(".") and "full" in Path(target).parent.name:
            os.close(fd)
            return open("/dev/full", *args, **kwargs)
        return real(fd, *args, **kwargs)

    if not (os.path.exists("/dev/full") and os.path.isdir("/proc/self/fd")):
        pytest.skip("needs /dev/full and /proc (Linux)")
    monkeypatch.setattr(os, "fdopen", fdopen)


def test_a_full_disk_names_the_file_and_is_an_environment_failure(tmp_path, capsys, full_disk):
    scenario = write(tmp_path / "short.toml", "[trajectory]\nduration = 0.1\n")
    out = tmp_path / "full"
    assert main(["run", str(scenario), "--model", "rigid", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"No space left on device: '{out / 'response.csv'}'" in err and "the environment" in err
    assert not list(out.iterdir())  # neither the file nor its temporary


# --- modes and frequencies --------------------------------------------------------------------

def all_rigid(tmp_path: Path) -> Path:
    text = (ROBOTS / "3rrr_paper.toml").read_text()
    assert text.count("flexible = [true, true]") == 3
    return write(tmp_path / "rigid.toml", text.replace("flexible = [true, true]", "flexible = [false, false]"))


@pytest.mark.parametrize("command, model", [("frequencies", "ked"), ("frequencies", "ked2"), ("modes", "ked")])
def test_the_modes_of_an_all_rigid_robot_are_refused_naming_the_flexible_switch(tmp_path, capsys, command, model):
    out = tmp_path / "o"
    args = [command, str(all_rigid(tmp_path)), "--model", model] + (["--out", str(out)] if command == "modes" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "the robot has no flexible link" in err and "flexible = false" in err and "at most 0" not in err
    assert not out.exists() or not any(out.iterdir())


def test_modes_writes_its_table_and_figures_together_or_not_at_all(tmp_path, capsys, monkeypatch):
    scenario = write(tmp_path / "s.toml", "[trajectory]\nduration = 0.1\n")
    out = tmp_path / "modes"
    assert main(["modes", str(scenario), "--model", "ked", "--count", "2", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"modes.csv", "mode_1.png", "mode_2.png", "scenario.toml", "provenance.toml"}
    from matplotlib.figure import Figure

    real, saved = Figure.savefig, []

    def failing_second(fig, path, **kwargs):
        if saved:
            raise OSError(28, "No space left on device")  # the disk filled up after the first figure
        saved.append(path)
        real(fig, path, **kwargs)

    monkeypatch.setattr(Figure, "savefig", failing_second)
    assert main(["modes", str(scenario), "--model", "ked", "--count", "3", "--out", str(out)]) == 1
    assert f"No space left on device: '{out / 'mode_2.png'}'" in capsys.readouterr().err  # the file it could not write
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the earlier run's, untouched, nothing else


# --- optimisation variables ---------------------------------------------------------------------

@pytest.mark.parametrize("first, second, leg", [
    ("robot.legs.*.heights.1", "robot.legs.1.heights.1", 1), ("robot.legs.3.heights.2", "robot.legs.*.heights.2", 3),
    ("robot.legs.2.link_lengths.1", "robot.legs.2.link_lengths.01", 2)])
def test_two_variables_setting_one_value_are_refused_naming_both(first, second, leg):
    from planar_robot.scenario import read_toml
    from studies.design import DesignError, problem_from_table

    base = read_toml(ROBOTS / "3rrr_paper.toml")
    table = {"objective": "moving_mass", "variables": {first: [0.002, 0.006], second: [0.002, 0.006]}}
    with pytest.raises(DesignError, match=rf"'{first}' and '{second}' both set the same value \(leg {leg}'s"):
        problem_from_table(table, base)
    apart = {"objective": "moving_mass", "variables": {"robot.legs.*.heights.1": [0.002, 0.006],
                                                       "robot.legs.*.heights.2": [0.002, 0.006]}}
    assert len(problem_from_table(apart, base).variables) == 2  # two links: two values


# --- the inverse at its default spacing on the shipped 3-PRR ----------------------------------------

def test_the_default_spacing_follows_a_fast_first_mode():
    from studies.inverse import InverseOptionError, check_scenario_options

    prr = load_scenario(ROBOTS / "3prr.toml")
    assert check_scenario_options(paper_case(), "newton", {})["spacing"] == 0.01  # 6.9 Hz: the 10 ms default
    assert check_scenario_options(prr, "newton", {})["spacing"] == pytest.approx(0.004, rel=1e-12)  # 58.8 Hz
    assert check_scenario_options(prr, "newton", {"spacing": 0.002})["spacing"] == 0.002  # as asked
    with pytest.raises(InverseOptionError, match=r"--spacing 0.01: too coarse .* 58.8 Hz"):
        check_scenario_options(prr, "newton", {"spacing": 0.01})  # asked for: refused, not replaced


@pytest.mark.slow
def test_the_shipped_3prr_example_runs_the_inverse_at_its_defaults(tmp_path, capsys):
    scenario = write(tmp_path / "3prr.toml", (ROBOTS / "3prr.toml").read_text() + "\n[trajectory]\nduration = 0.6\n")
    out = tmp_path / "inverse"
    assert main(["inverse", str(scenario), "--out", str(out)]) == 0, capsys.readouterr().err
    assert "newton method with ked2: converged" in capsys.readouterr().out
    assert (out / "joint_motion.csv").exists()


# --- Ctrl-C during an Exudyn run --------------------------------------------------------------------

# Ctrl-C arrives at the 20th step of the reference (the run signals itself: no waiting on a clock)
INTERRUPTED_RUN = """
import os, signal, sys
import reference_exudyn.drive as drive
from studies.cli import main
real, steps = drive.StepDrive.__call__, []
def step(self, mbs, t):
    steps.append(t)
    if len(steps) == 20:
        os.kill(os.getpid(), signal.SIGINT)
    return real(self, mbs, t)
drive.StepDrive.__call__ = step
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_ends_an_exudyn_run_as_an_interrupt_without_exudyns_failure_banner(tmp_path):
    import subprocess
    import sys

    scenario = write(tmp_path / "s.toml", "[trajectory]\nduration = 0.5\n")
    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-c", INTERRUPTED_RUN, "run", str(scenario), "--model", "exudyn-ancf",
                           "--out", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 130, done.stderr
    assert "interrupted" in done.stderr
    assert "SOLVER FAILED" not in done.stdout + done.stderr and "KeyboardInterrupt" not in done.stderr
    assert not (out / "response.csv").exists()


# --- warnings above the progress bar, not inside its line ----------------------------------------

def bar_lines(err: str, text: str) -> list[str]:
    """What the terminal shows of each line holding `text`: the part after its last carriage return."""
    return [line.split("\r")[-1] for line in err.split("\n") if text in line]


def test_a_warning_while_a_bar_is_shown_is_written_above_it(capsys):
    from planar_robot.progress import note, progress_bar

    bar = progress_bar(total=3, desc="cases", enabled=True)
    bar.update()
    warnings.warn("a library's warning", RuntimeWarning)
    note("damaged cache entry X; recomputing it")
    bar.update()
    bar.close()
    err = capsys.readouterr().err
    shown = bar_lines(err, "RuntimeWarning: a library's warning")
    assert len(shown) == 1 and shown[0].startswith(__file__) and shown[0].endswith("RuntimeWarning: a library's warning"), err
    assert bar_lines(err, "damaged cache entry") == ["warning: damaged cache entry X; recomputing it"], err
    assert warnings.showwarning.__name__ != "_show"  # restored on close


def test_a_pool_workers_warnings_reach_the_parent_above_its_bar(tmp_path, monkeypatch, capsys):
    from planar_robot.dynamics import simulate_rigid
    from studies.runner import run_study
    from studies.study import study_from_dict
    import studies.models as models

    def warning_model(scenario, joint_motion):
        warnings.warn(f"a warning at f = {scenario.trajectory.frequency:g} Hz", RuntimeWarning)
        return simulate_rigid(scenario, joint_motion)

    monkeypatch.setitem(models.MODELS, "warning", warning_model)
    monkeypatch.setitem(models.MODEL_PACKAGES, "warning", [])
    monkeypatch.setitem(models.MODEL_IGNORES, "warning", [])
    study = study_from_dict({"name": "demo", "models": ["warning"], "base": {"trajectory": {"duration": 0.2}},
                             "sweep": {"grid": {"trajectory.frequency": [0.5, 1.0]}}})
    records = run_study(study, tmp_path / "cache", jobs=2, progress=True)
    assert [r.status for r in records] == ["ok", "ok"]
    err = capsys.readouterr().err
    for f in ("0.5", "1"):
        shown = bar_lines(err, f"a warning at f = {f} Hz")
        assert len(shown) == 1 and "RuntimeWarning" in shown[0] and "demo:" not in shown[0], err


# --- house: no import circle ----------------------------------------------------------------------

def test_no_module_of_the_project_imports_itself_through_others():
    """Every import of a project module, at the top or inside a function, follows one direction."""
    import ast

    packages = ("planar_robot", "ked_method", "reference_exudyn", "studies", "flex3rrr")
    files = {(f"{p}.{f.stem}" if f.stem != "__init__" else p): f for p in packages for f in (ROOT / p).glob("*.py")}
    graph = {m: set() for m in files}
    for module, f in files.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                name = node.module if node.level == 0 else module.rsplit(".", 1)[0] + "." + node.module
                graph[module] |= {name} & set(files)
            elif isinstance(node, ast.Import):
                graph[module] |= {a.name for a in node.names} & set(files)

    def reaches(start: str, target: str, seen: set) -> list[str] | None:
        for n in sorted(graph[start] - seen):
            if n == target:
                return [n]
            seen.add(n)
            if (path := reaches(n, target, seen)) is not None:
                return [n] + path
        return None

    circles = [[m] + path for m in sorted(graph) if (path := reaches(m, m, set())) is not None]
    assert not circles, circles
