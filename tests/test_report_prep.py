"""The report's preparation while a sweep's cases run (studies.report_prep): the rigid responses,
one rigid motion per distinct motion, the same numbers as simulate_rigid; the runner's `meanwhile`
work; the report taking what was prepared and computing what was not."""
import os

import numpy as np
import pytest

import studies.report as report
import studies.report_prep as report_prep
from planar_robot import paper_case
from planar_robot.dynamics import simulate_rigid
from studies.report import case_table
from studies.report_prep import Preparation, rigid_responses
from studies.runner import plan, run_study, run_tasks
from studies.study import study_from_dict

SHORT = {"trajectory.duration": 0.3}


def scenarios():
    base = paper_case().with_values(SHORT)
    return {0: base,
            1: base.with_values({"links.width": 0.005}),               # masses: the same motion
            2: base.with_values({"robot.platform_mass": 0.2}),
            3: base.with_values({"trajectory.frequency": 3.0}),         # another trajectory
            4: base.with_values({"robot.active_length": 0.21, "robot.passive_length": 0.21}),  # another geometry
            5: base.with_values({"discretization.output_step": 2e-3})}  # other instants


def test_the_rigid_responses_are_simulate_rigid_s_each_motion_computed_once(monkeypatch):
    calls = []
    motion = report_prep.commanded_motion
    monkeypatch.setattr(report_prep, "commanded_motion", lambda s, t: calls.append(1) or motion(s, t))
    given = scenarios()
    found = rigid_responses(given)
    assert len(calls) == 4  # 0, 1 and 2 share a motion; the trajectory, the geometry, the instants each differ
    for i, scenario in given.items():
        expected = simulate_rigid(scenario)
        for name in ("t", "dx", "dy", "dphi", "tau"):
            assert np.array_equal(getattr(found[i], name), getattr(expected, name)), (i, name)
    # the masses are the moments' own: sharing the motion does not share them
    assert not np.array_equal(found[0].tau, found[1].tau) and not np.array_equal(found[0].tau, found[2].tau)


def demo():
    return study_from_dict({"name": "demo", "models": ["rigid", "ked"], "reference": "ked",
                            "base": {"trajectory": {"duration": 0.3}},
                            "sweep": {"grid": {"links.width": [0.003, 0.004], "trajectory.frequency": [1.0, 2.5]}}})


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_runner_runs_the_meanwhile_work_in_this_process_and_finishes_it(tmp_path, jobs):
    seen = []
    tasks, _ = plan(demo())
    records = run_tasks(tasks, tmp_path / "cache", jobs=jobs, progress=False,
                        meanwhile=lambda: seen.append(os.getpid()))
    assert seen == [os.getpid()] and all(r.status == "ok" for r in records)


def test_the_report_takes_the_prepared_rigid_responses_and_computes_only_the_rest(tmp_path, monkeypatch):
    study = demo()
    prepared = Preparation(study)
    records = run_study(study, tmp_path / "cache", jobs=2, progress=False, meanwhile=prepared.run)
    assert sorted(prepared.rigid) == [0, 1, 2, 3]
    plain = case_table(study, records)
    asked = []
    computed = report.rigid_responses
    monkeypatch.setattr(report, "rigid_responses", lambda given: asked.append(sorted(given)) or computed(given))
    assert case_table(study, records, prepared.rigid).equals(plain)
    partly = {i: prepared.rigid[i] for i in (0, 3)}
    assert case_table(study, records, partly).equals(plain)
    assert asked == [[], [1, 2]]


def test_a_preparation_that_fails_leaves_the_report_to_compute_everything(tmp_path, monkeypatch):
    study = demo()
    records = run_study(study, tmp_path / "cache", jobs=1, progress=False)
    prepared = Preparation(study)
    monkeypatch.setattr(report_prep, "rigid_response", lambda *a: (_ for _ in ()).throw(MemoryError("no room")))
    prepared.run()  # best effort: never raises
    assert prepared.rigid == {}
    monkeypatch.undo()
    assert case_table(study, records, prepared.rigid).equals(case_table(study, records))


def test_an_invalid_case_is_left_out_of_the_preparation():
    study = study_from_dict({"name": "reach", "models": ["rigid"], "base": {"trajectory": {"duration": 0.3}},
                             "sweep": {"grid": {"trajectory.radius": [0.01, 0.5]}}})
    prepared = Preparation(study)
    prepared.run()
    assert sorted(prepared.rigid) == [0]


def test_a_sweep_reports_with_the_rigid_responses_prepared_while_its_cases_ran(tmp_path, monkeypatch):
    from studies.sweep import sweep

    asked = []
    computed = report.rigid_responses
    monkeypatch.setattr(report, "rigid_responses", lambda given: asked.append(sorted(given)) or computed(given))
    records = sweep(demo(), tmp_path / "results", jobs=2, cache=tmp_path / "cache", progress=False)
    assert all(r.status == "ok" for r in records) and asked == [[]]
    assert (tmp_path / "results" / "demo" / "cases.csv").is_file()


def test_a_sweep_forks_its_workers_without_pandas_or_matplotlib():
    """What the parent imports before the pool forks: the sweep's modules load neither (the
    preparation loads both in the parent while the workers run)."""
    import subprocess
    import sys

    code = ("import sys, studies.cli, studies.sweep, studies.runner, studies.report, ked_method; "
            "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('pandas', 'matplotlib')); "
            "assert not loaded, loaded")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=report.__file__.rsplit("/studies/", 1)[0])
