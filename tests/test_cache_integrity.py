"""Regression tests of issue 20's cache items: an interrupt, an edited input or the environment
never poisons the cache (`studies.runner`)."""
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import studies.models as models
import studies.runner as runner
from planar_robot.dynamics import simulate_rigid
from planar_robot.errors import SolverError
from studies.runner import run_study, run_tasks
from studies.study import study_from_dict

ROOT = Path(__file__).resolve().parent.parent
SPLINE_PATH = ROOT / "studies" / "definitions" / "12_spline_path.csv"


def register(monkeypatch, name, simulate):
    monkeypatch.setitem(models.MODELS, name, simulate)
    monkeypatch.setitem(models.MODEL_PACKAGES, name, [])
    monkeypatch.setitem(models.MODEL_IGNORES, name, [])


def demo(model, frequencies=(0.5, 1.0)):
    return study_from_dict({"name": "demo", "models": [model], "base": {"trajectory": {"duration": 0.3}},
                            "sweep": {"grid": {"trajectory.frequency": list(frequencies)}}})


# a model that finishes its first case and, for the others, waits for a release file; when ended by
# SIGTERM it raises what C code turns the exit into (Exudyn, a compiled loop): a SystemError
WRAPPING = """
import os, sys, time
from pathlib import Path
import studies.models as models
from planar_robot.dynamics import simulate_rigid
def wrapping(scenario, joint_motion):
    if scenario.trajectory.frequency > 0.5:
        try:
            while not Path(os.environ["RELEASE"]).exists():
                time.sleep(0.01)
        except BaseException:
            raise SystemError("<built-in method> returned a result with an exception set") from None
    return simulate_rigid(scenario, joint_motion)
models.MODELS["wrapping"] = wrapping
models.MODEL_PACKAGES["wrapping"] = []
models.MODEL_IGNORES["wrapping"] = []
"""


@pytest.mark.slow
def test_ending_the_workers_of_an_interrupted_sweep_caches_nothing_whatever_the_exit_becomes(tmp_path):
    cache, release = tmp_path / "cache", tmp_path / "release"
    script = WRAPPING + textwrap.dedent(f"""
        from pathlib import Path
        from studies.runner import run_study
        from tests.test_cache_integrity import demo
        try:
            run_study(demo("wrapping", [0.5, 1.0, 1.5, 2.0]), Path({str(cache)!r}), jobs=2, progress=False)
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env={**os.environ, "RELEASE": str(release)},
                            start_new_session=True)
    try:
        deadline = time.time() + 120
        while not list(cache.glob("*/meta.json")) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)  # let the second worker enter the waiting case
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        release.touch()   # whatever happened, nothing is left waiting
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        release.unlink()
    assert not list(cache.glob("*/failure.json")), "a task ended by the interrupt was cached as a failure"
    assert len(list(cache.glob("*/meta.json"))) == 1
    # a plain rerun runs what is missing and gives every case
    release.touch()
    rerun = subprocess.run([sys.executable, "-c", WRAPPING + textwrap.dedent(f"""
        from pathlib import Path
        from studies.runner import run_study
        from tests.test_cache_integrity import demo
        records = run_study(demo("wrapping", [0.5, 1.0, 1.5, 2.0]), Path({str(cache)!r}), jobs=2, progress=False)
        print([(r.status, r.cached) for r in records])
    """)], cwd=ROOT, env={**os.environ, "RELEASE": str(release)}, capture_output=True, text=True, check=True)
    assert rerun.stdout.strip() == str([("ok", True)] + [("ok", False)] * 3)


def test_a_failure_of_the_environment_is_reported_but_not_cached(tmp_path, monkeypatch):
    calls = []

    def full_disk(scenario, joint_motion):
        calls.append(1)
        raise OSError(28, "No space left on device")

    register(monkeypatch, "full-disk", full_disk)
    first = run_study(demo("full-disk", [1.0]), tmp_path, jobs=1, progress=False)
    assert first[0].status == "failed" and "No space left" in first[0].reason and "not cached" in first[0].reason
    assert not list(tmp_path.rglob("failure.json"))
    run_study(demo("full-disk", [1.0]), tmp_path, jobs=1, progress=False)
    assert len(calls) == 2   # tried again


def test_a_failure_of_the_case_is_cached(tmp_path, monkeypatch):
    calls = []

    def diverging(scenario, joint_motion):
        calls.append(1)
        raise SolverError("diverged at t = 0.1 s", 0.1)

    register(monkeypatch, "diverging", diverging)
    for _ in range(2):
        records = run_study(demo("diverging", [1.0]), tmp_path, jobs=1, progress=False)
    assert records[0].status == "failed" and records[0].cached and len(calls) == 1
    assert len(list(tmp_path.rglob("failure.json"))) == 1


def test_a_pose_table_edited_after_planning_does_not_change_what_runs(tmp_path):
    """The key holds the table's numbers: the task carries them, the worker never reads the file."""
    table = tmp_path / "poses.csv"
    shutil.copy(SPLINE_PATH, table)
    study = study_from_dict({"name": "table", "models": ["rigid"],
                             "base": {"trajectory": {"kind": "table", "file": str(table)}},
                             "sweep": {"grid": {"links.height": [0.003, 0.004]}}})
    tasks, invalid = runner.plan(study)
    assert not invalid
    expected = [simulate_rigid(t.scenario) for t in tasks]
    table.write_text("t,X,Y,phi\n0,0,0,0\n")   # edited (here: broken) while the sweep runs
    records = run_tasks(tasks, tmp_path / "cache", jobs=2, progress=False)
    assert [r.status for r in records] == ["ok", "ok"]
    for r, e in zip(records, expected):
        assert np.allclose(r.response().errors, e.errors, rtol=0, atol=1e-12)
        assert np.allclose(r.response().tau, e.tau, rtol=1e-10, atol=0)


@pytest.mark.parametrize("tamper", ["model", "scenario", "another entry"])
def test_a_cache_entry_whose_meta_names_another_task_is_recomputed(tmp_path, capsys, tamper):
    study = demo("rigid", [1.0, 2.0])
    first = run_study(study, tmp_path, jobs=1, progress=False)
    meta_file = Path(first[0].response_path).parent / "meta.json"
    meta = json.loads(meta_file.read_text())
    if tamper == "model":
        meta["model"] = "ked"
    elif tamper == "scenario":
        meta["content"]["scenario"]["links"]["height"] = 0.004
    else:   # the other case's meta.json and response.csv put under this key
        other = Path(first[1].response_path).parent
        meta = json.loads((other / "meta.json").read_text())
        shutil.copy(other / "response.csv", meta_file.parent / "response.csv")
    meta_file.write_text(json.dumps(meta))
    again = run_study(study, tmp_path, jobs=1, progress=False)
    assert not again[0].cached and again[0].status == "ok" and again[1].cached
    assert "another model or scenario" in capsys.readouterr().err
    assert np.array_equal(again[0].response().errors, first[0].response().errors)


def test_cases_of_two_studies_with_the_same_values_share_an_entry(tmp_path, capsys):
    """The key stands for the values a model reads, not how a study wrote them: a default given
    explicitly and the default left out are one entry, read back without complaint."""
    implicit = demo("rigid", [1.0])
    explicit = study_from_dict({"name": "demo", "models": ["rigid"],
                                "base": {"trajectory": {"duration": 0.3}, "robot": {"lumped_mass": 0.04}},
                                "sweep": {"grid": {"trajectory.frequency": [1.0]}}})
    run_study(implicit, tmp_path, jobs=1, progress=False)
    again = run_study(explicit, tmp_path, jobs=1, progress=False)
    assert again[0].cached and "damaged" not in capsys.readouterr().err


@pytest.mark.slow
def test_deleting_the_cache_mid_sweep_records_the_lost_case_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from studies.report import write_study

    cache = tmp_path / "cache"
    original = runner.run_task
    calls = []

    def deleting(task, folder, retry=False):
        calls.append(task.key)
        if len(calls) == 2:
            shutil.rmtree(cache)   # removed by hand while the sweep runs
        return original(task, folder, retry)

    monkeypatch.setattr(runner, "run_task", deleting)
    study = demo("rigid", [0.5, 1.0, 1.5])
    records = run_study(study, cache, jobs=1, progress=False)
    assert [r.status for r in records] == ["failed", "ok", "ok"]
    assert "removed while the sweep ran" in records[0].reason
    table = write_study(study, records, tmp_path / "out" / "demo")
    assert list(table.status) == ["failed", "ok", "ok"]


def test_a_stale_compiled_loop_is_a_clear_error_not_a_traceback(tmp_path, monkeypatch, capsys):
    from ked_method import kernel
    from studies.cli import main

    monkeypatch.setattr(kernel, "source_digest", lambda: "0" * 64)
    scenario = tmp_path / "s.toml"
    scenario.write_text("[trajectory]\nduration = 0.1\n")
    assert main(["run", str(scenario), "--model", "ked", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "out of date" in err and "Traceback" not in err and not (tmp_path / "out" / "response.csv").exists()
