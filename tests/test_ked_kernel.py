"""The compiled KED time loop against the plain numpy evaluation of the same equations.

`ked_method.kernel` assembles and solves the system step by step with its structure;
`reference_time_loop` assembles the full matrices (`system_equations`) and integrates them
with `newmark.integrate`. Both must give the same solution to round-off, for the reduced and the
full FE model, with every term on and with terms off, and under gravity (a load at rest); and
the same second pass of ked2.
"""

import numpy as np
import pytest

from ked_method.driving import driving_moments
from ked_method.layout import build_robot
from ked_method.simulation import reference_time_loop, time_loop
from ked_method.terms import Terms
from planar_robot import paper_case
from planar_robot.kinematics import commanded_motion


@pytest.mark.parametrize("modes, values, terms", [
    (2, {}, Terms()),
    (-1, {"discretization.elements_per_link": 2}, Terms()),
    (1, {"gravity.vector": [0.0, -9.81], "damping.mass_proportional": 2.0}, Terms().without("coriolis", "shear")),
    (3, {"trajectory.frequency": 3.0}, Terms().without("geometric_stiffness", "tangential", "lumped_mass")),
])
def test_kernel_equals_the_numpy_evaluation(modes, values, terms):
    scenario = paper_case().with_values({"discretization.time_step": 2e-3, "discretization.output_step": 2e-3,
                                      "trajectory.duration": 0.8, **values})
    model = build_robot(scenario, terms, modes)
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t)
    X, tau = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf))
    Q, V, A = reference_time_loop(model, motion, t[1] - t[0])
    z = model.z_columns
    assert np.abs(Q[:, z]).min(axis=0).max() >= 0 and np.abs(Q[:, z]).max(axis=0).min() > 0
    # the outputs per channel, every coordinate against the largest
    assert np.max(np.abs(X[0][:, z] - Q[:, z]).max(axis=0) / np.abs(Q[:, z]).max(axis=0)) < 1e-9
    assert np.max(np.abs(X[1][:, z] - V[:, z]).max(axis=0) / np.abs(V[:, z]).max(axis=0)) < 1e-9
    for computed, reference in zip(X[:2], (Q, V)):
        assert np.abs(computed - reference).max() < 1e-9 * np.abs(reference).max()
    # accelerations are the solve's direct output: the round-off of the stiff axial coordinates,
    # amplified by the effective matrix's condition (the reference inverts it explicitly), stays in
    # them, and average-acceleration Newmark keeps it as an undamped mode alternating from step to
    # step (the acceleration recursion's eigenvalue -1; measured: the raw difference's step-to-step
    # change is twice its size). Velocities and positions see only the mean of consecutive steps,
    # (a_n + a_{n+1}) / 2, which cancels that mode and keeps a smooth difference between the two
    # copies unchanged (at the robot's modes, h = 2 ms: to 1e-3). The platform's z'' (an output: the
    # inverse dynamics uses it), compared there per channel in relative L2 (scaled to that
    # channel's signal): measured at most 1.0e-9 (dphi, f = 3 Hz; 1.7e-10 at the paper case), the
    # bound 1e-8 leaves 10x to round-off; a difference of 1e-8 of the signal fails it as before (the
    # raw max-norm against the largest channel measured 7.3e-9 there: 1.4x).
    mean = lambda a: (a[:-1] + a[1:]) / 2  # noqa: E731
    diff = mean(X[2][:, z]) - mean(A[:, z])
    assert np.max(np.linalg.norm(diff, axis=0) / np.linalg.norm(mean(A[:, z]), axis=0)) < 1e-8
    tau_ref = driving_moments(model, motion, Q, V)
    assert np.abs(tau - tau_ref).max() < 1e-9 * np.abs(tau_ref).max()


@pytest.mark.parametrize("modes, terms", [
    (2, Terms()),
    (-1, Terms()),
    (2, Terms().without("foreshortening", "constraint_curvature")),
    (2, Terms().without("geometric_stiffness", "platform_kinematics")),
])
def test_second_pass_equals_the_numpy_evaluation(modes, terms):
    """ked2: the kernel's in-loop second pass (`ked_method.quadratic`) against the numpy forcing
    of the whole first-order history (`ked_method.second_order`) integrated by `newmark`."""
    scenario = paper_case().with_values({"discretization.time_step": 2e-3, "discretization.output_step": 2e-3,
                                         "discretization.elements_per_link": 2, "trajectory.duration": 0.8})
    model = build_robot(scenario, terms, modes)
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t)
    from ked_method.terms import SECOND_ORDER_TERMS

    switches = np.array([getattr(terms, name) for name in SECOND_ORDER_TERMS])
    X, tau = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf), switches)
    X1, _ = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf))
    Q, V, A = reference_time_loop(model, motion, t[1] - t[0], order=2)
    Q1, _, _ = reference_time_loop(model, motion, t[1] - t[0], order=1)
    z = model.z_columns
    second, second_ref = X[0][:, z] - X1[0][:, z], Q[:, z] - Q1[:, z]
    assert np.abs(second_ref).max(axis=0).min() > 1e-3 * np.abs(Q1[:, z]).max(axis=0).min()  # a real second pass
    assert np.max(np.abs(second - second_ref).max(axis=0) / np.abs(second_ref).max(axis=0)) < 1e-8
    assert np.abs(X[0] - Q).max() < 1e-9 * np.abs(Q).max()
    tau_ref = driving_moments(model, motion, Q, V)
    assert np.abs(tau - tau_ref).max() < 1e-9 * np.abs(tau_ref).max()


def test_a_solution_leaving_the_meaningful_range_raises_naming_the_time():
    from planar_robot.errors import SolverError

    scenario = paper_case().with_values({"links.width": 0.0005, "links.height": 0.0005})
    import ked_method

    with pytest.raises(SolverError, match=r"t = \d"):
        ked_method.simulate(scenario)


@pytest.mark.slow
def test_two_fresh_processes_give_the_same_bits(tmp_path):
    """Committed results must not depend on the process that computed them (a just-in-time kernel
    with fast-math once differed at 1e-12 between the process that compiled it and one that loaded
    it): the ahead-of-time loop, run in two fresh processes, gives the same bits."""
    import subprocess
    import sys

    code = ("import sys, numpy as np, ked_method; from planar_robot import paper_case; "
            "r = ked_method.simulate(paper_case().with_values({'trajectory.duration': 0.3, "
            "'discretization.time_step': 1e-3}), order=2); np.save(sys.argv[1], np.column_stack([r.errors, r.tau]))")
    for name in ("first", "second"):
        subprocess.run([sys.executable, "-c", code, str(tmp_path / f"{name}.npy")], check=True)
    first, second = np.load(tmp_path / "first.npy"), np.load(tmp_path / "second.npy")
    assert np.abs(first).max() > 0 and np.array_equal(first, second)


def test_a_stale_build_of_the_time_loop_is_refused(monkeypatch):
    """A checkout whose time_loop.pyx changed since it was compiled must not run the old loop (it
    would give another model's answers): the build carries its source's digest."""
    from ked_method import kernel

    loop = kernel.load_time_loop()
    assert loop.SOURCE_DIGEST == kernel.source_digest()   # this build is current
    monkeypatch.setattr(kernel, "source_digest", lambda: "0" * 64)
    with pytest.raises(ImportError, match="out of date"):
        ked_method_run_short()


def ked_method_run_short():
    import ked_method

    ked_method.simulate(paper_case().with_values({"trajectory.duration": 0.02, "discretization.time_step": 1e-3}))
