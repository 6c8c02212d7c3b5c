"""The study runner: failing cases recorded, resume after interruption, Dask path, study checks."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

import studies.models as models
from planar_robot.dynamics import simulate_rigid
from studies.runner import run_study
from studies.report import case_table
from studies.study import StudyError, study_from_dict

ROOT = Path(__file__).resolve().parent.parent

FREQUENCIES = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]


def demo(models_=("rigid",), frequencies=FREQUENCIES):
    return study_from_dict({
        "name": "demo", "models": list(models_),
        "base": {"trajectory": {"duration": 0.3}},
        "sweep": {"grid": {"trajectory.frequency": list(frequencies)}},
    })


def boom(scenario, joint_motion):
    if scenario.trajectory.frequency == 2.0:
        raise RuntimeError("solver diverged at t = 0.123 s")
    return simulate_rigid(scenario, joint_motion)


@pytest.fixture
def boom_model(monkeypatch):
    monkeypatch.setitem(models.MODELS, "boom", boom)
    monkeypatch.setitem(models.MODEL_PACKAGES, "boom", [])
    monkeypatch.setitem(models.MODEL_IGNORES, "boom", [])


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_case_is_recorded_and_the_others_finish(tmp_path, boom_model, jobs):
    records = run_study(demo(["boom"]), tmp_path / "cache", jobs=jobs, progress=False)
    status = {r.label: (r.status, r.reason) for r in records}
    assert status["frequency=2.0"] == ("failed", "RuntimeError: solver diverged at t = 0.123 s")
    assert sum(s == "ok" for s, _ in status.values()) == len(FREQUENCIES) - 1
    # the failure is remembered: a rerun does not run it again, nor anything else
    again = run_study(demo(["boom"]), tmp_path / "cache", jobs=jobs, progress=False)
    assert all(r.cached for r in again) and [r.status for r in again] == [r.status for r in records]


def test_an_invalid_case_is_recorded_before_anything_runs(tmp_path):
    study = study_from_dict({
        "name": "reach", "models": ["rigid"], "base": {"trajectory": {"duration": 0.3}},
        "sweep": {"grid": {"trajectory.radius": [0.01, 0.5]}},
    })
    records = run_study(study, tmp_path / "cache", jobs=1, progress=False)
    assert [r.status for r in records] == ["ok", "invalid"]
    assert records[1].reason.startswith("trajectory ") and " at t = " in records[1].reason


SLOW_SWEEP = """
import sys, time
import studies.models as models
from planar_robot.dynamics import simulate_rigid
def slow(scenario, joint_motion):
    time.sleep(0.4)
    return simulate_rigid(scenario, joint_motion)
models.MODELS["slow"] = slow
models.MODEL_PACKAGES["slow"] = []
models.MODEL_IGNORES["slow"] = []
"""


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_with_only_the_missing_cases(tmp_path):
    cache = tmp_path / "cache"
    script = SLOW_SWEEP + textwrap.dedent(f"""
        from tests.test_sweep import demo
        from studies.runner import run_study
        run_study(demo(["slow"]), __import__("pathlib").Path({str(cache)!r}), jobs=1, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT)
    deadline = time.time() + 60
    while len(list(cache.glob("*/meta.json"))) < 3 and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = len(list(cache.glob("*/meta.json")))
    assert 3 <= done_before < len(FREQUENCIES)
    assert not list(cache.glob("*/.*.tmp"))  # no partial file left behind
    exec(SLOW_SWEEP, {})  # the same model in this process
    records = run_study(demo(["slow"]), cache, jobs=1, progress=False)
    assert all(r.status == "ok" for r in records)
    assert sum(not r.cached for r in records) == len(FREQUENCIES) - done_before


def comparable(table):
    return table.reset_index(drop=True)


@pytest.mark.slow
def test_dask_gives_the_same_table_as_local_processes(tmp_path):
    from distributed import LocalCluster

    study = demo(frequencies=FREQUENCIES[:4])
    local = case_table(study, run_study(study, tmp_path / "local", jobs=2, progress=False))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        records = run_study(study, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert not any(r.cached for r in records)
    pd.testing.assert_frame_equal(comparable(local), comparable(case_table(study, records)))


@pytest.mark.parametrize("raw, message", [
    ({"modles": ["ked"]}, "modles"),
    ({"models": ["kde"]}, "kde"),
    ({"sweep": {"grid": {"links.colour": [1]}}}, "links.colour"),
    ({"sweep": {"zip": {"links.width": [1, 2], "links.height": [1]}}}, "different lengths"),
    ({"base": {"links": {"width": -1.0}}}, "links.width"),
    ({"models": ["ked"], "reference": "exudyn-ge"}, "exudyn-ge"),
    ({"kind": "inverse", "options": {"tolerence": 0.1}}, "tolerence"),
    ({"kind": "sideways"}, "sideways"),
])
def test_a_malformed_study_is_refused(raw, message):
    with pytest.raises(StudyError, match=message):
        study_from_dict(raw)


def test_a_study_may_take_its_base_from_a_scenario_file(tmp_path):
    """`scenario = FILE` (relative to the study file) is the base; [base] values are set over it."""
    from studies.study import ROBOTS as robots, StudyError, study_from_dict

    study = study_from_dict({"scenario": "3prr.toml", "models": ["rigid"], "base": {"links": {"width": 0.012}}},
                            folder=robots)
    scenario = study.scenario(study.cases[0])
    assert scenario.robot.prismatic.all() and [leg.slider_mass for leg in scenario.robot.legs] == [0.2] * 3
    assert scenario.links.width == 0.012 and scenario.robot.legs[0].links[0].width == 0.012
    assert scenario.links.height == 0.001  # from the file
    with pytest.raises(StudyError, match="scenario = 'nothere.toml'"):
        study_from_dict({"scenario": "nothere.toml", "models": ["rigid"]}, folder=robots)
