"""Inverse dynamics: the Newton-Krylov, filtered and plain modified driving force methods; the
corrected joint motion validated by driving the Exudyn reference with it; option checks; the
non-converging and the refused cases are reported as such."""
import json
import tomllib

import numpy as np
import pytest

from planar_robot import paper_case
from planar_robot.scenario import load_scenario
from studies.cli import main



def newton(model, tmp_path_factory):
    from studies.inverse import run_inverse

    out = tmp_path_factory.mktemp(f"newton-{model}")
    return run_inverse(paper_case(), out, method="newton", model=model), out


@pytest.fixture(scope="module")
def newton_ked(tmp_path_factory):
    return newton("ked", tmp_path_factory)


@pytest.fixture(scope="module")
def newton_ked2(tmp_path_factory):
    return newton("ked2", tmp_path_factory)


@pytest.fixture(scope="module")
def rigid_ik_errors():
    import reference_exudyn

    return np.max(np.abs(reference_exudyn.simulate(paper_case()).errors), axis=0)


def reference_reduction(out, before):
    import reference_exudyn
    from planar_robot.joint_motion import read_joint_motion

    after = reference_exudyn.simulate(paper_case(), read_joint_motion(out / "joint_motion.csv")).errors
    return before / np.max(np.abs(after), axis=0)


@pytest.mark.slow
def test_newton_converges_on_the_paper_case(newton_ked):
    """The KED-predicted peak errors drop at least 500x in every channel (measured: 1400x, 1200x,
    660x after two Newton steps), with the history written."""
    result, out = newton_ked
    assert result.converged and result.method == "newton"
    first, last = result.history[0], result.history[-1]
    assert np.all(np.array([last.max_dx, last.max_dy, last.max_dphi])
                  < np.array([first.max_dx, first.max_dy, first.max_dphi]) / 500)
    assert last.model_runs == sum(h.krylov_iterations for h in result.history) + len(result.history)
    for name in ("joint_motion.csv", "moments.csv", "history.csv", "inverse.json"):
        assert (out / name).exists()
    summary = json.loads((out / "inverse.json").read_text())
    assert summary["status"] == "converged" and summary["model_runs"] == last.model_runs


@pytest.mark.slow
def test_the_newton_correction_starts_from_rest_and_is_smooth(newton_ked):
    """The correction is zero with its rates at t = 0 (the robot starts undeformed at rest), peaks
    like the filtered method's (about 18 mrad), within the bound of 10 % of the joint stroke."""
    from planar_robot.kinematics import commanded_motion

    result, _ = newton_ked
    scenario = paper_case()
    rigid = commanded_motion(scenario, result.t)
    corrected = commanded_motion(scenario, result.t, result.joint_motion())
    assert np.max(np.abs(corrected.theta[:3] - rigid.theta[:3])) < 1e-9
    s = result.smoothness
    assert np.all(s.peak_correction <= s.bound) and np.all(s.peak_correction > 5e-3)
    assert np.all(s.peak_correction_acceleration < 100.0)  # rad/s^2: measured 8-20


@pytest.mark.slow
def test_newton_ked_command_cuts_the_reference_error(newton_ked, rigid_ik_errors):
    """exudyn-ancf driven by the Newton + ked command: at least 50x, 50x, 10x smaller peak errors
    than under the rigid-IK command (measured 94x, 80x, 12x: the floor is the reference-minus-KED
    mismatch at that command)."""
    _, out = newton_ked
    reduction = reference_reduction(out, rigid_ik_errors)
    assert np.all(reduction >= np.array([50.0, 50.0, 10.0])), reduction


@pytest.mark.slow
def test_newton_ked2_converges_on_the_paper_case(newton_ked2):
    result, _ = newton_ked2
    assert result.converged and result.model == "ked2"


@pytest.mark.slow
def test_newton_ked2_command_cuts_the_reference_error(newton_ked2, rigid_ik_errors):
    _, out = newton_ked2
    reduction = reference_reduction(out, rigid_ik_errors)
    assert np.all(reduction >= np.array([200.0, 200.0, 50.0])), reduction


@pytest.fixture(scope="module")
def filtered_inverse(tmp_path_factory):
    from studies.inverse import run_inverse

    out = tmp_path_factory.mktemp("filtered")
    return run_inverse(paper_case(), out, method="filtered", model="ked"), out


@pytest.mark.slow
def test_the_filtered_iteration_converges_on_the_paper_case(filtered_inverse):
    result, out = filtered_inverse
    assert result.converged
    first, last = result.history[0], result.history[-1]
    assert last.band_dx <= 0.01 * first.band_dx and last.band_dy <= 0.01 * first.band_dy
    assert (out / "joint_motion.csv").exists() and (out / "moments.csv").exists()


@pytest.mark.slow
def test_the_filtered_command_shrinks_the_reference_error(filtered_inverse, rigid_ik_errors):
    """At least 5x in x and y (measured: 14x, 9x; what stays is above the correction's cutoff)."""
    _, out = filtered_inverse
    reduction = reference_reduction(out, rigid_ik_errors)
    assert np.all(reduction[:2] > 5.0) and reduction[2] > 1.0, reduction


def test_the_oscillating_moment_of_chain_1_agrees_with_the_reference():
    import ked_method
    import reference_exudyn
    from planar_robot.dynamics import simulate_rigid
    from studies.metrics import relative_l2

    scenario = paper_case()
    rigid = simulate_rigid(scenario).tau[:, 0]
    ked = ked_method.simulate(scenario).tau[:, 0] - rigid
    ref = reference_exudyn.simulate(scenario).tau[:, 0] - rigid
    assert relative_l2(ked, ref) < 0.10


def test_the_plain_iteration_diverges_on_the_paper_case(tmp_path):
    """Without the low-pass filter the paper's literal iteration grows the error in the band of the
    robot's modes; the method must say so rather than return a result."""
    out = tmp_path / "plain"
    (tmp_path / "paper.toml").write_text("")
    assert main(["inverse", str(tmp_path / "paper.toml"), "--out", str(out), "--method", "plain", "--model", "ked",
                 "--max-iterations", "4"]) == 3
    assert json.loads((out / "inverse.json").read_text())["status"] == "diverged"
    assert not (out / "joint_motion.csv").exists()
    # what made the history is written beside it, as after a converged run
    run = tomllib.loads((out / "provenance.toml").read_text())["run"]
    assert run == {"command": "inverse", "method": "plain", "model": "ked", "max_iterations": 4,
                   "scenario": "scenario.toml"}
    assert load_scenario(out / "scenario.toml") == paper_case()


@pytest.mark.slow
def test_a_correction_beyond_the_bound_is_refused_with_the_reason(tmp_path, capsys):
    out = tmp_path / "out"
    (tmp_path / "paper.toml").write_text("")
    assert main(["inverse", str(tmp_path / "paper.toml"), "--out", str(out), "--method", "filtered", "--model", "ked",
                 "--max-correction", "0.01"]) == 3
    assert "exceeds the bound" in capsys.readouterr().err
    assert (out / "history.csv").exists() and not (out / "joint_motion.csv").exists()
    assert json.loads((out / "inverse.json").read_text())["status"] == "correction too large"


def test_far_above_the_first_natural_frequency_the_model_fails_and_nothing_is_written(tmp_path, capsys):
    """At 8 Hz the driving force method's own KED run leaves the physically meaningful range
    (platform rotation beyond 0.2 rad): a model failure (exit 1) naming the time, no result."""
    scenario = tmp_path / "fast.toml"
    scenario.write_text("[trajectory]\nfrequency = 8.0\nduration = 1.0\n")
    out = tmp_path / "out"
    assert main(["inverse", str(scenario), "--out", str(out)]) == 1
    assert "t = " in capsys.readouterr().err
    assert not (out / "joint_motion.csv").exists()


def test_a_newton_step_that_drives_the_model_out_of_range_is_shortened_not_fatal(tmp_path, capsys):
    """A 0.3 s trajectory, shorter than its 0.5 s ramp: the full Newton step of the correction makes
    ked2 leave its physically meaningful range after the scenario's end (on the extended horizon);
    the backtracking halves it as it does a step into a singular pose. The method then ends with
    its own verdict (exit 0 or 3, history written), not a model failure (exit 1)."""
    scenario = tmp_path / "short.toml"
    scenario.write_text("[trajectory]\nduration = 0.3\n")
    out = tmp_path / "out"
    code = main(["inverse", str(scenario), "--out", str(out)])
    assert code in (0, 3), capsys.readouterr().err
    history = (out / "history.csv").read_text().splitlines()
    assert len(history) >= 3  # the header, the driving force method, at least one accepted step
    assert json.loads((out / "inverse.json").read_text())["status"] in ("converged", "stalled", "iteration limit")


@pytest.mark.parametrize("options, named", [
    (["--tolerance=-1"], "--tolerance"),
    (["--tolerance", "nan"], "--tolerance"),
    (["--max-iterations", "0"], "--max-iterations"),
    (["--method", "filtered", "--cutoff-ratio", "1.5"], "--cutoff-ratio"),
    (["--method", "filtered", "--cutoff-ratio", "0"], "--cutoff-ratio"),
    (["--cutoff-ratio", "0.5"], "--cutoff-ratio"),          # not an option of the newton method
    (["--method", "filtered", "--spacing", "0.01"], "--spacing"),
    (["--method", "secant"], "--method"),
    (["--model", "exudyn-ancf"], "--model"),
    (["--max-correction", "0"], "--max-correction"),
    (["--time-step=-1e-3"], "--time-step"),
])
def test_a_bad_option_exits_2_naming_it_before_anything_runs(tmp_path, capsys, options, named):
    out = tmp_path / "out"
    assert main(["inverse", str(tmp_path / "missing.toml"), "--out", str(out), *options]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("options, named", [
    ('methods = ["newton", "secant"]', "options.methods"),
    ('inverse_models = ["exudyn-ancf"]', "options.inverse_models"),
    ("cutoff_ratio = 2.0", "cutoff_ratio"),
    ("spacing = 0.5", "options: spacing 0.5: too coarse"),  # needs the scenario: checked before anything runs too
    ("time_step = 3e-4", "options: time_step 0.0003"),
])
def test_a_bad_inverse_study_option_exits_2_before_anything_runs(tmp_path, capsys, options, named):
    study = tmp_path / "inv.toml"
    study.write_text(f'name = "inv"\nkind = "inverse"\nmodels = ["ked", "exudyn-ancf"]\n[options]\n{options}\n')
    out = tmp_path / "results"
    assert main(["sweep", str(study), "--out", str(out), "--cache", str(tmp_path / "cache"), "--quiet"]) == 2
    assert named in capsys.readouterr().err
    assert not (out / "inv").exists()


@pytest.mark.parametrize("spacing", ["1e-9", "0.05", "0.5", "2.0", "100"])
def test_a_spacing_that_cannot_represent_a_correction_exits_2_before_anything_runs(tmp_path, capsys, spacing):
    """Issue 20, items 4 and 12: --spacing 1e-9 exited 1 (a ValueError); 0.5 reported "converged"
    with the error grown 4.10 -> 4.39 mm, 1.0, 2.0, 100 "converged" after zero iterations. Finer than
    two KED steps or coarser than a quarter period of the first natural frequency (6.9 Hz: 36 ms)
    is refused, naming the option."""
    (tmp_path / "paper.toml").write_text("")
    out = tmp_path / "out"
    assert main(["inverse", str(tmp_path / "paper.toml"), "--out", str(out), "--model", "ked",
                 "--spacing", spacing]) == 2
    err = capsys.readouterr().err
    assert f"--spacing {float(spacing)!r}" in err and ("at least two" in err or "too coarse" in err), err
    assert not out.exists()


@pytest.mark.parametrize("time_step", ["3e-4", "1e-5", "7e-4", "3.3e10"])  # 3.3e10: found by the fuzz test
def test_a_time_step_the_inverse_would_replace_exits_2_naming_it(tmp_path, capsys, time_step):
    """Issue 20, item 12: --time-step 3e-4 ran at 2e-4, 1e-5 at 1e-4 (the scenario's step), silently."""
    (tmp_path / "paper.toml").write_text("[discretization]\ntime_step = 1e-4\n")
    out = tmp_path / "out"
    assert main(["inverse", str(tmp_path / "paper.toml"), "--out", str(out), "--model", "ked",
                 "--time-step", time_step]) == 2
    err = capsys.readouterr().err
    assert f"--time-step {float(time_step)!r}" in err and "whole multiple of discretization.time_step" in err, err
    assert not out.exists()


def test_a_given_time_step_is_the_one_used(tmp_path):
    from ked_method.inverse import inverse_scenario
    from studies.inverse import check_scenario_options

    scenario = paper_case().with_values({"discretization.time_step": 1e-4})  # not the default: it may change
    check_scenario_options(scenario, "newton", {"time_step": 5e-4})
    assert inverse_scenario(scenario, 5e-4).discretization.time_step == pytest.approx(5e-4, rel=1e-12)


def test_newton_is_converged_only_when_the_models_actual_error_is(tmp_path):
    """Issue 20, item 4: on splines of 0.5 s spacing (through the API, past the option check) the
    Galerkin residual drops 1400x while the model's peak dx grows 4.07 -> 4.35 mm; that is 'not
    corrected', never 'converged'. An empty basis is refused, not 'converged after zero steps'."""
    from ked_method.newton_krylov import newton_krylov_method
    from studies.inverse import write_inverse

    result = newton_krylov_method(paper_case(), spacing=0.5, model="ked")
    first, last = result.history[0], result.history[-1]
    assert last.residual_norm < 1e-2 * first.residual_norm  # its projection is solved
    assert not result.converged and result.status == "not corrected"
    assert result.settings["error_ratio"] > 0.5 and "cannot carry it" in result.reason
    write_inverse(result, tmp_path)
    assert not (tmp_path / "joint_motion.csv").exists()
    with pytest.raises(ValueError, match="no spline"):
        newton_krylov_method(paper_case(), spacing=2.0, model="ked")


@pytest.mark.slow
def test_newton_reports_its_actual_error_ratio(newton_ked):
    result, _ = newton_ked
    assert result.settings["error_ratio"] <= result.settings["tolerance"]


def test_the_correction_basis_is_scipys_b_splines():
    """The Newton method's quintic B-splines and their first three derivatives (own Cox-de Boor, so
    that the command does not import scipy.interpolate) against scipy's BSpline."""
    from scipy.interpolate import BSpline

    from ked_method.newton_krylov import DEGREE, bspline_basis

    knots = 0.01 * np.arange(-DEGREE, 60)
    t = np.linspace(0.0, 0.5, 777)
    splines = BSpline(knots, np.eye(len(knots) - DEGREE - 1), DEGREE)
    for k, basis in enumerate(bspline_basis(knots, DEGREE, t, 3)):
        expected = splines(t, k)
        assert np.abs(basis - expected).max() < 1e-12 * np.abs(expected).max()
