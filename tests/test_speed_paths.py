"""What keeps the cheap model cheap where users meet it (issue 17), as behaviour: a `run` process
loads only what its model needs, the batch API reuses the process, a sweep runs a key once.
(The figures themselves are in benchmarks/bench_end_to_end.py, never asserted as times.)"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flex3rrr as fx
import studies.runner as runner
from planar_robot.scenario import ScenarioError
from studies.study import study_from_dict

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pandas", "scipy", "matplotlib", "numba", "exudyn", "distributed", "tqdm",
         "numpy.ma", "importlib.metadata")  # np.unique imports numpy.ma; provenance reads versions itself


def heavy_packages_loaded(argv: list[str]) -> tuple[int, list[str]]:
    """Run the command line in a fresh process: its exit code and the heavy packages it loaded."""
    code = ("import sys; from studies.cli import main; "
            f"rc = main({argv!r}); print(rc, *sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    rc, *loaded = out.stdout.strip().splitlines()[-1].split()
    return int(rc), loaded


@pytest.mark.parametrize("model", ["ked", "ked2", "rigid"])
def test_a_run_process_loads_none_of_the_heavy_packages(tmp_path, model):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[trajectory]\nduration = 0.2\n")
    assert heavy_packages_loaded(["run", str(scenario), "--model", model, "--out", str(tmp_path)]) == (0, [])
    assert (tmp_path / "response.csv").exists()


def test_a_ked_run_process_on_the_paper_case_loads_none_of_them(tmp_path):
    """The paper case's trajectory check refines around its margins' minima (`kinematics._extra_instants`)."""
    scenario = tmp_path / "s.toml"
    scenario.write_text("")
    assert heavy_packages_loaded(["run", str(scenario), "--model", "ked", "--out", str(tmp_path)]) == (0, [])


@pytest.mark.slow
def test_the_inverse_command_loads_none_of_the_heavy_packages(tmp_path):
    """The Newton inverse with ked2 (B-splines, Cholesky, GMRES in numpy; the frequencies of its
    spacing check too) loads neither scipy nor pandas."""
    scenario = tmp_path / "s.toml"
    scenario.write_text("[trajectory]\nduration = 0.5\n")
    assert heavy_packages_loaded(["inverse", str(scenario), "--out", str(tmp_path / "inv")]) == (0, [])


def test_the_response_file_has_the_bytes_pandas_wrote():
    """Writing response.csv without pandas must not change a committed byte."""
    import pandas as pd

    from planar_robot.response import COLUMNS, csv_text

    rng = np.random.default_rng(7)
    values = rng.normal(size=(40, 7)) * 10.0 ** rng.integers(-25, 5, size=(40, 7))
    values[0, 0], values[1, 1] = 0.0, -0.0
    frame = pd.DataFrame(dict(zip(COLUMNS, values.T)))
    assert csv_text(COLUMNS, values) == frame.to_csv(index=False, float_format="%.10e")


def short(**values):
    return fx.paper_case().with_values({"trajectory.duration": 0.3, **values})


def test_simulate_many_gives_what_run_gives_in_and_out_of_process():
    scenarios = [short(**{"links.width": w, "trajectory.frequency": f}) for w in (0.003, 0.004) for f in (1.0, 2.0)]
    one = [fx.run(s, "ked") for s in scenarios]
    for jobs in (1, 2):
        many = fx.simulate_many(scenarios, "ked", jobs=jobs)
        assert all(np.array_equal(a.errors, b.errors) and np.array_equal(a.tau, b.tau) for a, b in zip(one, many))


def test_simulate_many_names_the_bad_scenario_first_and_can_return_failures():
    good = short()
    with pytest.raises(ScenarioError, match="scenario 1: "):
        fx.simulate_many([good, short(**{"discretization.elements_per_link": 100000})], "ked")
    exploded = short(**{"links.width": 0.0005, "links.height": 0.0005, "trajectory.duration": 1.5})
    results = fx.simulate_many([good, exploded], "ked", on_error="return")
    assert isinstance(results[0], fx.Response) and isinstance(results[1], RuntimeError)
    with pytest.raises(RuntimeError, match="physically meaningful range"):
        fx.simulate_many([good, exploded], "ked")


def test_a_sweep_runs_a_key_once_for_cases_a_model_cannot_tell_apart(tmp_path, monkeypatch):
    """Exudyn does not read the KED step: a study that varies it runs Exudyn once per frequency."""
    calls = []
    original = runner.run_task
    monkeypatch.setattr(runner, "run_task", lambda t, c, r: calls.append(t.key) or original(t, c, r))
    study = study_from_dict({"name": "steps", "models": ["rigid"], "base": {"trajectory": {"duration": 0.2}},
                             "sweep": {"grid": {"discretization.time_step": [1e-3, 5e-4, 2.5e-4]}}})
    records = runner.run_study(study, tmp_path, jobs=1, progress=False)
    assert len(records) == 3 and all(r.status == "ok" for r in records) and len(calls) == 1
    assert [r.case for r in records] == [0, 1, 2] and len({r.label for r in records}) == 3


def test_the_written_out_small_products_give_the_bits_of_the_general_forms():
    """The hot paths' 2-vector products written out (kinematics.dot, constraints.turned,
    dynamics.leg_sum: bit for bit, a zero's sign included; kinematics.perpendicular and
    rotation_transpose's R^T J: the same values) equal the einsum, np.sum and matmul they replace
    on values spread over 20 decades, and kinematics.directions gives unit's and normal's bits:
    an index or sign slip in one of them fails here before it moves a result."""
    from ked_method.constraints import J as J_frame, rotation_transpose, transposed_rotation, turned
    from planar_robot.dynamics import leg_sum
    from planar_robot.kinematics import J, directions, dot, normal, perpendicular, unit

    rng = np.random.default_rng(7)
    a, b = (rng.standard_normal((500, 3, 2)) * 10.0 ** rng.uniform(-10, 10, (500, 3, 2)) for _ in range(2))
    a[0] = 0.0
    a[1] = -0.0
    same = lambda x, y: np.array_equal(x, y) and np.array_equal(np.signbit(x), np.signbit(y))  # noqa: E731
    assert same(dot(a, b), np.einsum("nbk,nbk->nb", a, b))
    assert np.array_equal(perpendicular(a), a @ J.T)
    assert same(leg_sum(a[..., 0]), np.sum(a[..., 0], axis=1))
    angle = rng.uniform(-7, 7, 500)
    R = transposed_rotation(angle)
    assert same(turned(R, a[:, 0]), np.einsum("nab,nb->na", R, a[:, 0]))
    assert np.array_equal(rotation_transpose(angle, angle, angle)[1], -angle[:, None, None] * (R @ J_frame))
    assert all(same(x, y) for x, y in zip(directions(angle), (unit(angle), normal(angle))))
