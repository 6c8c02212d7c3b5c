"""Regression tests of issue 12 (hardening), one group per numbered defect: no silent garbage, no
poisoned cache, every bad input a clear error with its exit code."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

import studies.models as models
import studies.runner as runner
from planar_robot import limits
from planar_robot.dynamics import simulate_rigid
from planar_robot.errors import InputError, SolverError
from planar_robot.kinematics import inverse_kinematics
from planar_robot.response import UMASK, Response
from planar_robot.scenario import ScenarioError, paper_case
from planar_robot.trajectory import nominal_pose
from studies.cli import main
from studies.report import write_study
from studies.runner import run_study, run_task
from studies.study import StudyError, load_study, study_from_dict

ROOT = Path(__file__).resolve().parent.parent


def scenario_file(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent(text))
    return f


def register(monkeypatch, name, simulate):
    monkeypatch.setitem(models.MODELS, name, simulate)
    monkeypatch.setitem(models.MODEL_PACKAGES, name, [])
    monkeypatch.setitem(models.MODEL_IGNORES, name, [])


def demo(model, frequencies=(0.5, 1.0, 1.5, 2.0)):
    return study_from_dict({"name": "demo", "models": [model], "base": {"trajectory": {"duration": 0.3}},
                            "sweep": {"grid": {"trajectory.frequency": list(frequencies)}}})


# --- 1: no non-finite or exploded result is returned as a success ------------------------------

@pytest.mark.parametrize("text", [
    "[links]\nwidth = 0.0005\nheight = 0.0005\n",
    "[trajectory]\nfrequency = 1000\n",
    "[links]\nyoungs_modulus = 1e6\n",
    "[robot]\nplatform_mass = 1000\n",
    "[gravity]\nvector = [0, -1000]\n",
])
def test_ked_outside_the_elastic_range_is_a_model_failure(tmp_path, capsys, text):
    # 0.5 s: the thin section's deflection grows past a quarter of the link at t = 0.37 s
    f = scenario_file(tmp_path, text + ("" if "[trajectory]" in text else "[trajectory]\n") + "duration = 0.5\n")
    out = tmp_path / "o"
    assert main(["run", str(f), "--model", "ked", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "SolverError" in err and " at t = " in err and not out.exists()


def test_both_models_raise_the_same_solver_error():
    import reference_exudyn

    assert reference_exudyn.SolverError is SolverError


def response_with(paper, dx_at: dict[int, float]) -> Response:
    t = paper.output_times()
    errors = np.zeros((len(t), 3))
    for k, v in dx_at.items():
        errors[k, 0] = v
    return Response.from_errors(t, errors, np.zeros((len(t), 3)))


def test_the_response_check_names_the_first_instant(paper):
    bound = limits.elastic_range(paper).max_joint_displacement
    assert bound == pytest.approx(limits.ELASTIC_FRACTION * 0.2)
    limits.check_response(paper, response_with(paper, {100: 0.9 * bound}), "m")  # inside: accepted
    with pytest.raises(SolverError, match=r"range at t = 0\.2 s") as info:
        limits.check_response(paper, response_with(paper, {200: 1.1 * bound, 300: np.nan}), "m")
    assert info.value.time_reached == pytest.approx(0.2)
    with pytest.raises(SolverError, match=r"non-finite result at t = 0\.05 s"):
        limits.check_response(paper, response_with(paper, {50: np.inf}), "m")
    # the orientation error counts through the lever arm of the platform joints
    big_turn = response_with(paper, {})
    big_turn.dphi[10] = 1.2 * bound / paper.robot.circumradius
    with pytest.raises(SolverError, match=r"t = 0\.01 s"):
        limits.check_response(paper, big_turn, "m")


def test_a_sweep_records_an_exploded_case_as_failed_not_ok(tmp_path, monkeypatch):
    def explodes(scenario, joint_motion):
        r = simulate_rigid(scenario, joint_motion)
        if scenario.trajectory.frequency == 1.0:
            r.dx[120:] = 1e96
        return r

    register(monkeypatch, "explodes", explodes)
    records = run_study(demo("explodes"), tmp_path / "cache", jobs=1, progress=False)
    status = {r.label: r for r in records}
    assert status["frequency=1.0"].status == "failed" and "t = 0.12 s" in status["frequency=1.0"].reason
    assert sum(r.status == "ok" for r in records) == 3
    assert not list((tmp_path / "cache").glob("*/response.csv.bad"))


# --- 2: reachability and singularity on the integration grid; IK raises, never clips -----------

def test_a_singular_path_between_output_instants_is_refused(tmp_path, capsys):
    f = scenario_file(tmp_path, """\
        [robot]
        active_length = 0.16
        passive_length = 0.16
        [discretization]
        output_step = 0.5
        """)
    for model in ("rigid", "exudyn-ancf", "ked"):
        assert main(["run", str(f), "--model", model, "--out", str(tmp_path / "o")]) == 2
        assert "singularity at t = " in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_inverse_kinematics_refuses_a_pose_out_of_reach(paper):
    t = np.array([0.0, 0.1])
    pose, vel, acc = nominal_pose(paper.trajectory, t)
    pose[1, 1] += 0.5  # 0.5 m up: out of reach of every chain
    with pytest.raises(ScenarioError, match=r"out of reach at t = 0\.1 s"):
        inverse_kinematics(paper.robot, t, pose, vel, acc)


# --- 3: interrupts are never cached, the sweep stops, a rerun resumes ---------------------------

def test_an_interrupt_wrapped_by_a_library_is_not_cached(tmp_path, monkeypatch):
    def wrapped(scenario, joint_motion):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C inside a solver ...
            time.sleep(1.0)
        except KeyboardInterrupt as err:  # ... which the solver turns into its own error (as Exudyn does)
            raise RuntimeError("Exudyn solver error: python function failed") from None
        return simulate_rigid(scenario, joint_motion)

    register(monkeypatch, "wrapped", wrapped)
    task = runner.plan(demo("wrapped", [1.0]))[0][0]
    with pytest.raises(KeyboardInterrupt):
        run_task(task, str(tmp_path))
    assert not list(tmp_path.rglob("*.json"))


# the first case is quick, the others wait for a release file (or, without one, half a second):
# the sweep cannot finish before the test's signal, however loaded the machine
SLOW = """
import os, time, sys
from pathlib import Path
import studies.models as models
from planar_robot.dynamics import simulate_rigid
def slow(scenario, joint_motion):
    release = os.environ.get("SLOW_RELEASE")
    if release and scenario.trajectory.frequency > 0.5:
        while not Path(release).exists():
            time.sleep(0.01)
    elif not release:
        time.sleep(0.5)
    return simulate_rigid(scenario, joint_motion)
models.MODELS["slow"] = slow
models.MODEL_PACKAGES["slow"] = []
models.MODEL_IGNORES["slow"] = []
"""


def sweep_script(cache: Path, jobs: int) -> str:
    return SLOW + textwrap.dedent(f"""
        from pathlib import Path
        from studies.runner import run_study
        from tests.test_hardening import demo
        try:
            run_study(demo("slow", [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]), Path({str(cache)!r}), jobs={jobs}, progress=False)
        except KeyboardInterrupt:
            sys.exit(130)
    """)


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_stops_a_sweep_at_once_and_a_rerun_resumes(tmp_path, jobs, monkeypatch):
    cache, release = tmp_path / "cache", tmp_path / "release"
    monkeypatch.setenv("SLOW_RELEASE", str(release))
    proc = subprocess.Popen([sys.executable, "-c", sweep_script(cache, jobs)], cwd=ROOT)
    deadline = time.time() + 60
    while not list(cache.glob("*/meta.json")) and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    start = time.time()
    assert proc.wait(timeout=20) == 130 and time.time() - start < 5  # stops promptly
    assert not list(cache.glob("*/failure.json")) and not list(cache.glob("*/.*.tmp"))
    done = len(list(cache.glob("*/meta.json")))
    assert done < 8
    release.touch()
    exec(SLOW, {})
    records = run_study(demo("slow", [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]), cache, jobs=1, progress=False)
    assert all(r.status == "ok" for r in records) and sum(not r.cached for r in records) == 8 - done


# --- 4: the cache verifies every entry it reads -------------------------------------------------

def test_a_damaged_cache_entry_is_named_and_recomputed(tmp_path, capsys):
    study = demo("rigid")
    first = run_study(study, tmp_path / "cache", jobs=1, progress=False)
    truncated, garbage = Path(first[0].response_path), Path(first[1].response_path).parent / "meta.json"
    truncated.write_text(truncated.read_text()[:200])
    garbage.write_text("{not json")
    capsys.readouterr()
    again = run_study(study, tmp_path / "cache", jobs=1, progress=False)
    err = capsys.readouterr().err
    assert truncated.parent.name in err and garbage.parent.name in err and "recomputing" in err
    assert [r.cached for r in again] == [False, False, True, True] and all(r.status == "ok" for r in again)
    table = write_study(study, again, tmp_path / "results" / "demo")
    assert len(pd.read_csv(tmp_path / "results" / "demo" / "cases.csv")) == len(table) == 4
    meta = json.loads(garbage.read_text())
    assert meta["digest"] == runner.file_digest(garbage.parent / "response.csv")


# --- 5, 6: paths resolved before they leave the process; usual permissions ----------------------

def test_a_relative_cache_is_resolved_before_the_tasks_get_it(tmp_path, monkeypatch):
    seen = []
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runner, "run_task", lambda t, cache, retry: seen.append(cache) or
                        runner.Record(t.case, t.label, t.model, t.key, "failed", "x", 0.0, False, None))
    run_study(demo("rigid", [1.0]), Path("relative/cache"), jobs=1, progress=False)
    assert seen == [str(tmp_path / "relative" / "cache")]


def test_written_files_get_the_umask_permissions(tmp_path):
    records = run_study(demo("rigid", [1.0]), tmp_path / "cache", jobs=1, progress=False)
    entry = Path(records[0].response_path).parent
    write_study(demo("rigid", [1.0]), records, tmp_path / "results")
    files = [entry / "response.csv", entry / "meta.json", tmp_path / "results" / "cases.csv",
             tmp_path / "results" / "peak_errors.png"]
    for f in files:
        assert f.stat().st_mode & 0o777 == 0o666 & ~UMASK, f


# --- 7: clear errors before anything runs or is written ----------------------------------------

def test_a_folder_as_scenario_and_a_file_as_out_are_input_errors(tmp_path, capsys):
    assert main(["run", str(tmp_path), "--model", "rigid", "--out", str(tmp_path / "o")]) == 2
    assert "is a folder" in capsys.readouterr().err
    f = scenario_file(tmp_path, "")
    (tmp_path / "taken").write_text("x")
    assert main(["run", str(f), "--model", "rigid", "--out", str(tmp_path / "taken")]) == 2
    assert "--out" in capsys.readouterr().err and (tmp_path / "taken").read_text() == "x"


@pytest.mark.parametrize("text, model", [
    ("[discretization]\nelements_per_link = 1000\n", "ked"),
    ("[trajectory]\nduration = 1e6\n", "rigid"),
    ("[trajectory]\nduration = 4e3\n", "ked"),   # 4e6 steps at the default 1e-3 s (as 1e3 s at 2.5e-4 s before)
    ("[exudyn]\ntime_step = 1e-6\n[trajectory]\nduration = 100.0\n", "exudyn-ancf"),
])
def test_sizes_beyond_the_memory_limit_are_refused_up_front(tmp_path, capsys, text, model):
    f = scenario_file(tmp_path, text)
    start = time.perf_counter()
    assert main(["run", str(f), "--model", model, "--out", str(tmp_path / "o")]) == 2
    assert "GiB" in capsys.readouterr().err and time.perf_counter() - start < 5
    assert not (tmp_path / "o").exists()


def test_an_unreachable_scheduler_is_an_input_error(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(InputError, match="--scheduler tcp://127.0.0.1:9"):
        run_study(demo("rigid", [1.0]), tmp_path / "cache", scheduler="tcp://127.0.0.1:9", progress=False)


@pytest.mark.parametrize("raw, message", [
    ({"sweep": {"grid": {"trajectory.frequency": 1.0}}}, "sweep.grid.trajectory.frequency"),
    ({"sweep": {"case": [{"values": 3}]}}, "values"),
    ({"sweep": {"grid": {}}}, "sweep.grid is empty"),
    ({"models": []}, "models"),
    ({"models": "ked"}, "models"),
    ({"name": 5}, "name"),
    ({"name": "../../x"}, "name"),
    ({"name": ".hidden"}, "name"),
    ({"title": ["t"]}, "title"),
    ({"kind": "frequencies", "options": {"count": 0}}, "options.count"),
    ({"kind": "frequencies", "options": {"times": 0.5}}, "options.times"),
    ({"base": 3}, "base"),
])
def test_a_malformed_study_is_refused_by_key(raw, message):
    with pytest.raises(StudyError, match=message.replace(".", r"\.")):
        study_from_dict(raw)


def test_a_malformed_study_writes_nothing(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('name = "bad"\nmodels = []\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "results"), "--cache", str(tmp_path / "c")]) == 2
    assert "models" in capsys.readouterr().err and not (tmp_path / "results" / "bad").exists()


# --- 8: input errors exit 2 and name their source ----------------------------------------------

def test_a_file_that_is_not_utf8_is_named(tmp_path, capsys):
    f = tmp_path / "latin.toml"
    f.write_bytes(b"# caf\xe9\n")
    assert main(["run", str(f), "--model", "rigid", "--out", str(tmp_path / "o")]) == 2
    assert str(f) in capsys.readouterr().err
    with pytest.raises(StudyError, match="latin.toml"):
        load_study(f)


def test_an_unsupported_value_is_an_invalid_case_of_that_model_only(tmp_path):
    study = study_from_dict({"name": "d", "models": ["rigid", "exudyn-ancf"],
                             "base": {"trajectory": {"duration": 0.2}, "damping": {"mass_proportional": 1.0}}})
    tasks, invalid = runner.plan(study)
    assert [t.model for t in tasks] == ["rigid"]
    assert [(r.model, r.status) for r in invalid] == [("exudyn-ancf", "invalid")]
    assert "damping.mass_proportional" in invalid[0].reason


@pytest.mark.parametrize("argv, named", [
    (["inverse", "{f}", "--out", "{o}", "--tolerance", "0"], "--tolerance"),
    (["inverse", "{f}", "--out", "{o}", "--max-iterations", "0"], "--max-iterations"),
    (["inverse", "{f}", "--out", "{o}", "--cutoff-ratio", "nan"], "--cutoff-ratio"),
    (["frequencies", "{f}", "--model", "ked", "--count", "0"], "--count"),
    (["frequencies", "{f}", "--model", "ked", "--time", "nan"], "--time"),
    (["sweep", "{f}", "--jobs", "0"], "--jobs"),
])
def test_bad_options_exit_2_naming_the_option(tmp_path, capsys, argv, named):
    f = scenario_file(tmp_path, "")
    args = [a.format(f=f, o=tmp_path / "o") for a in argv]
    assert main(args) == 2
    assert named in capsys.readouterr().err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("content, named", [
    ("t,theta1,theta2,theta3\n0,1,2,3\n0.1,1,x,3\n0.2,1,2,3\n0.3,1,2,3\n", "row 2, column theta2"),
    ("", "not a readable CSV"),
])
def test_a_bad_joint_motion_file_is_named(tmp_path, capsys, content, named):
    jm = tmp_path / "jm.csv"
    jm.write_text(content)
    f = scenario_file(tmp_path, "")
    assert main(["run", str(f), "--model", "rigid", "--out", str(tmp_path / "o"), "--joint-motion", str(jm)]) == 2
    err = capsys.readouterr().err
    assert str(jm) in err and named in err


# --- 9: workers die with their parent; Dask without workers fails -------------------------------

@pytest.mark.slow
def test_pool_workers_end_when_the_sweep_is_killed(tmp_path):
    cache = tmp_path / "cache"
    proc = subprocess.Popen([sys.executable, "-c", sweep_script(cache, 2)], cwd=ROOT)
    deadline = time.time() + 60
    while not list(cache.glob("*/meta.json")) and time.time() < deadline:
        time.sleep(0.02)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers
    proc.kill()
    proc.wait()
    gone, alive = psutil.wait_procs(workers, timeout=5)
    assert not alive


@pytest.mark.slow
def test_a_dask_cluster_without_workers_warns_and_fails(tmp_path, monkeypatch, capsys):
    from distributed import LocalCluster

    monkeypatch.setattr(runner, "NO_WORKER_TIMEOUT", 2.0)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        with pytest.raises(runner.ClusterError, match="no workers"):
            run_study(demo("rigid", [1.0]), tmp_path / "cache", scheduler=cluster.scheduler_address,
                      progress=False)
    assert "has no workers" in capsys.readouterr().err


# --- 10: near orientation_amplitude = 1 --------------------------------------------------------

def test_the_reference_leaving_the_elastic_range_is_a_failure_not_a_result(tmp_path, capsys):
    """At orientation_amplitude = 1 the path is far from any singularity (the check passes rightly),
    but the Exudyn links leave the elastic range (the platform turns by radians): exit 1."""
    from planar_robot.kinematics import PARALLEL_TOLERANCE, SERIAL_TOLERANCE, check_times, singularity_margins

    sc = paper_case().with_values({"trajectory.orientation_amplitude": 1.0})
    pose, _, _ = nominal_pose(sc.trajectory, check_times(sc))
    _, serial, inv_cond, _ = singularity_margins(sc.robot, pose)
    assert serial.min() > 10 * SERIAL_TOLERANCE and inv_cond.min() > 10 * PARALLEL_TOLERANCE
    f = scenario_file(tmp_path, "[trajectory]\norientation_amplitude = 1.0\n")
    assert main(["run", str(f), "--model", "exudyn-ancf", "--out", str(tmp_path / "o")]) == 1
    assert "physically meaningful range at t = " in capsys.readouterr().err
