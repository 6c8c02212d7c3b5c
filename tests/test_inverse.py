"""Inverse dynamics: the modified driving force method, validated by driving the Exudyn reference
with the corrected joint motion; the non-converging case is reported as such."""
import numpy as np
import pytest

from planar3rrr import paper_case
from studies.cli import main


@pytest.fixture(scope="module")
def paper_inverse(tmp_path_factory):
    from studies.inverse import run_inverse

    out = tmp_path_factory.mktemp("inverse")
    return run_inverse(paper_case(), out), out


def test_the_iteration_converges_on_the_paper_case(paper_inverse):
    result, out = paper_inverse
    assert result.converged
    first, last = result.history[0], result.history[-1]
    assert last.band_dx <= 0.01 * first.band_dx and last.band_dy <= 0.01 * first.band_dy
    assert (out / "joint_motion.csv").exists() and (out / "moments.csv").exists()


def test_the_corrected_joint_motion_shrinks_the_reference_error(paper_inverse):
    """Exudyn driven by theta*(t): peak x and y errors at least 5 times smaller than under the
    rigid-IK command (measured: 13x in x, 9x in y; what stays is above the correction's cutoff)."""
    import reference_exudyn
    from planar3rrr.joint_motion import read_joint_motion

    result, out = paper_inverse
    scenario = paper_case()
    before = np.max(np.abs(reference_exudyn.simulate(scenario).errors), axis=0)
    after = np.max(np.abs(reference_exudyn.simulate(scenario, read_joint_motion(out / "joint_motion.csv")).errors), axis=0)
    assert np.all(before[:2] / after[:2] > 5.0), before / after
    assert after[2] < before[2]


def test_the_oscillating_moment_of_chain_1_agrees_with_the_reference():
    import ked_method
    import reference_exudyn
    from planar3rrr.dynamics import simulate_rigid
    from studies.metrics import relative_l2

    scenario = paper_case()
    rigid = simulate_rigid(scenario).tau[:, 0]
    ked = ked_method.simulate(scenario).tau[:, 0] - rigid
    ref = reference_exudyn.simulate(scenario).tau[:, 0] - rigid
    assert relative_l2(ked, ref) < 0.10


def test_the_plain_iteration_diverges_on_the_paper_case():
    """Without the low-pass filter the paper's literal iteration grows the error in the band of the
    robot's modes; the method must say so rather than return a result."""
    from ked_method.inverse import modified_driving_force_method

    result = modified_driving_force_method(
        paper_case().with_values({"discretization.time_step": 2e-4}), cutoff_ratio=np.inf, max_iterations=4)
    assert result.status == "diverged"


def test_far_above_the_first_natural_frequency_the_model_fails_and_nothing_is_written(tmp_path, capsys):
    """At 8 Hz the driving force method's own KED run leaves the physically meaningful range
    (platform rotation beyond 0.2 rad): a model failure (exit 1) naming the time, no result."""
    scenario = tmp_path / "fast.toml"
    scenario.write_text("[trajectory]\nfrequency = 8.0\nduration = 1.0\n[discretization]\ntime_step = 2e-4\n")
    out = tmp_path / "out"
    assert main(["inverse", str(scenario), "--out", str(out)]) == 1
    assert "t = " in capsys.readouterr().err
    assert not (out / "joint_motion.csv").exists()
