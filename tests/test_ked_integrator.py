"""KED's time integrators (`ked.integrator`): Newmark, its Richardson extrapolation
(`ked_method.extrapolation`) and the sixth-order extrapolation from three runs
(`ked_method.harmonic_extrapolation`, its algebra in tests/test_harmonic_extrapolation.py). The
extrapolation's algebra on a history with a known error expansion; on the paper case, the order of
each integrator (self-convergence), the integrators agreeing at fine steps, an odd number of steps;
the scenario key and its default steps."""

from __future__ import annotations

import numpy as np
import pytest

import ked_method
from ked_method.extrapolation import RICHARDSON_FACTOR, coarse_indices, extrapolate, reference_extrapolate, smooth
from planar_robot import paper_case
from planar_robot.errors import ScenarioError
from planar_robot.scenario import KED_TIME_STEPS

SHORT = {"trajectory.duration": 0.4}  # the start and a turn of the paper case: both integrators' errors visible


def expansion(t: np.ndarray, h: float) -> np.ndarray:
    """A history with a second-order method's error expansion X + e2 h^2 + e4 h^4 (two columns)."""
    exact = np.column_stack([np.sin(3 * t), np.cos(2 * t)])
    e2 = np.column_stack([np.cos(5 * t), t ** 2])
    e4 = np.column_stack([np.sin(t), np.ones_like(t)])
    return exact + e2 * h ** 2 + e4 * h ** 4


@pytest.mark.parametrize("shape, axis", [((3, 1501, 21), 1), ((1501, 3), 0), ((1500, 3), 0), ((2, 7, 5), 1),
                                         ((1,), 0), ((2,), 0), ((3,), 0), ((4, 2), 0), ((6,), 0), ((3, 4, 2, 10), 3)])
def test_the_compiled_extrapolation_is_numpys_bit_for_bit(shape, axis):
    """The compiled `extrapolate` (one pass, time_loop.richardson) against `reference_extrapolate`
    (the numpy definition) on histories over 40 decades with signed zeros, odd and even numbers of
    instants (the last one extrapolated; the second instant's correction from m > 2 on), any axis:
    the same bits, a zero's sign included (a sum taken in another order, or the last instant's
    0 + w_0 s lost, fails it)."""
    rng = np.random.default_rng(sum(shape) + axis)
    fine = rng.standard_normal(shape) * 10.0 ** rng.integers(-20, 20, shape)
    fine[rng.random(shape) < 0.1] = -0.0
    coarse_shape = list(shape)
    coarse_shape[axis] = len(coarse_indices(shape[axis]))
    coarse = rng.standard_normal(coarse_shape) * 10.0 ** rng.integers(-20, 20, coarse_shape)
    coarse[rng.random(coarse_shape) < 0.1] = -0.0
    got, want = extrapolate(fine, coarse, axis), reference_extrapolate(fine, coarse, axis)
    assert got.shape == want.shape
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    owned = fine.copy()   # into the fine history itself: the same bits (the instant before kept aside)
    into = extrapolate(owned, coarse, axis, overwrite=True)
    assert into is owned and np.array_equal(into, want) and np.array_equal(np.signbit(into), np.signbit(want))
    with pytest.raises(ValueError, match="does not match"):
        extrapolate(fine, np.take(coarse, np.arange(coarse_shape[axis] - 1), axis=axis), axis)


@pytest.mark.parametrize("n_steps", [40, 41])   # the last instant on the coarse run, or after it
def test_extrapolation_removes_the_second_order_error(n_steps):
    """A history with an h^2 + h^4 error expansion: the fine history alone is second order, the
    extrapolated one fourth order and far closer, at every instant (the odd ones and the last
    included)."""
    def error(h):
        t = np.arange(n_steps + 1) * h
        fine, coarse = expansion(t, h), expansion(t[coarse_indices(len(t))], 2 * h)
        exact = expansion(t, 0.0)
        gap = np.abs(extrapolate(fine, coarse) - exact)
        return gap.max(), gap[:-3].max(), np.abs(fine - exact).max()   # the last three: extrapolated ends

    (e1, _, n1), (e2, inside, n2) = error(0.02), error(0.01)
    assert n1 / n2 == pytest.approx(4.0, rel=0.05)     # the fine history alone: second order
    assert 12.0 < e1 / e2 < 30.0                         # extrapolated: fourth order, the last instants too
    assert inside < 0.01 * n2 and e2 < 0.1 * n2         # and far below it at h = 0.01


def test_smoothing_removes_the_alternating_part_of_unresolved_stiff_modes():
    """The trapezoidal rule's amplification of a stiff mode it does not resolve tends to -1: its
    transient alternates from step to step, differently in the runs at h and 2 h, and has no h^2
    expansion. Lindberg's smoothing removes (-1)^i exactly inside (and keeps a quadratic's
    second-order term h^2 x'' / 4); with it the extrapolation stays as close as without the
    transient, without it the transient's size is left."""
    h, n = 0.01, 41
    t = np.arange(n) * h
    sign = (-1.0) ** np.arange(n)
    assert np.abs(smooth(sign)[1:-1]).max() == 0.0
    assert smooth(t ** 2)[1:-1] == pytest.approx(t[1:-1] ** 2 + h ** 2 / 2, abs=1e-15)
    idx = coarse_indices(n)
    smooth_fine, smooth_coarse = expansion(t, h), expansion(t[idx], 2 * h)
    stiff = 1e-3 * (t * np.exp(-t))[:, None]   # from the exact initial state: an alternating transient,
    coarse_sign = (-1.0) ** np.arange(len(idx))   # on each run's own grid, different in the two runs
    fine, coarse = smooth_fine + stiff * sign[:, None], smooth_coarse - 0.5 * stiff[idx] * coarse_sign[:, None]
    exact = expansion(t, 0.0)
    clean = np.abs(extrapolate(smooth_fine, smooth_coarse) - exact).max()
    with_transient = np.abs(extrapolate(fine, coarse) - exact)
    assert with_transient[:-1].max() < 2 * clean + 1e-12    # inside: the transient is gone
    unsmoothed = fine + RICHARDSON_FACTOR * np.repeat(fine[::2] - coarse, 2, axis=0)[:n]
    assert np.abs(unsmoothed - exact).max() > 100 * clean   # what it would leave otherwise


def test_extrapolation_along_an_axis_and_shape_check():
    t = np.arange(11) * 0.01
    fine, coarse = expansion(t, 0.01), expansion(t[::2], 0.02)
    X = extrapolate(np.stack([fine, 2 * fine]), np.stack([coarse, 2 * coarse]), axis=1)
    assert np.allclose(X[1], 2 * extrapolate(fine, coarse), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="every other instant"):
        extrapolate(fine, coarse[:-1])


def _worst(model, reference, rigid) -> float:
    from studies.metrics import discrepancies

    d = discrepancies(model, reference, rigid)
    return max(v for k, v in d.items() if k.startswith(("peak_", "l2_")))


STEPS = (1e-3, 5e-4, 2.5e-4)
FINEST = 6.25e-5


@pytest.fixture(scope="module")
def short_runs():
    """ked on the short paper case, both integrators, h = 1e-3 s halved twice and at 6.25e-5 s
    (each integrator's own converged answer there: its error 16 (Newmark) or 256 times below the
    coarsest's)."""
    from planar_robot.dynamics import simulate_rigid

    sc = paper_case().with_values(SHORT)
    runs = {(name, h): ked_method.simulate(sc.with_values({"ked.integrator": name, "discretization.time_step": h}))
            for name in ("newmark", "richardson") for h in (*STEPS, FINEST)}
    return runs, simulate_rigid(sc)


@pytest.mark.parametrize("name, order", [("newmark", 2), ("richardson", 4)])
def test_each_integrator_converges_at_its_order(short_runs, name, order):
    runs, rigid = short_runs
    errors = [_worst(runs[name, h], runs[name, FINEST], rigid) for h in STEPS]
    print(name, errors)
    for coarse, fine in zip(errors, errors[1:]):
        assert 2 ** order * 0.7 < coarse / fine < 2 ** order * 1.3


def test_the_integrators_agree_at_fine_steps(short_runs):
    """At 6.25e-5 s Newmark and the extrapolation differ by Newmark's own error there (its error at
    1e-3 s / 256), and the extrapolation at 1e-3 s is closer to either than Newmark at 2.5e-4 s:
    the default is the more accurate at a third of the steps."""
    runs, rigid = short_runs
    gap = _worst(runs["newmark", FINEST], runs["richardson", FINEST], rigid)
    newmark_error = _worst(runs["newmark", 1e-3], runs["richardson", FINEST], rigid)
    assert newmark_error / 400 < gap < newmark_error / 150
    default = _worst(runs["richardson", 1e-3], runs["richardson", FINEST], rigid)
    old_default = _worst(runs["newmark", 2.5e-4], runs["richardson", FINEST], rigid)
    assert default < 0.5 * old_default and default < 1e-4


def test_an_odd_number_of_steps():
    """0.401 s at 1e-3 s: 401 steps, the last instant after the coarse run's last; it stays as
    close to the converged answer as the instants before it."""
    sc = paper_case().with_values({"trajectory.duration": 0.401})
    run = ked_method.simulate(sc)
    converged = ked_method.simulate(sc.with_values({"discretization.time_step": 1.25e-4}))
    scale = np.abs(converged.errors).max(axis=0)
    gap = np.abs(run.errors - converged.errors) / scale
    assert gap[-1].max() < 1e-4 and gap.max() < 1e-4


def test_the_integrator_key_and_its_default_steps():
    assert paper_case().ked.integrator == "richardson"
    assert paper_case().discretization.time_step == KED_TIME_STEPS["richardson"] == 1e-3
    newmark = paper_case().with_values({"ked.integrator": "newmark"})
    assert newmark.discretization.time_step == KED_TIME_STEPS["newmark"] == 2.5e-4
    given = paper_case().with_values({"ked.integrator": "newmark", "discretization.time_step": 5e-4})
    assert given.discretization.time_step == 5e-4
    three = paper_case().with_values({"ked.integrator": "richardson3"})
    assert three.discretization.time_step == KED_TIME_STEPS["richardson3"] == 1e-3
    with pytest.raises(ScenarioError, match=r"'ked.integrator' = 'rk4': must be one of 'richardson', 'newmark', "
                                            r"'richardson3'"):
        paper_case().with_values({"ked.integrator": "rk4"})
    with pytest.raises(ScenarioError, match=r"'richardson3' needs trajectory.duration = 0.011 s to last at least 12 "
                                            r"steps of discretization.time_step = 0.001 s"):
        paper_case().with_values({"ked.integrator": "richardson3", "trajectory.duration": 0.011})
    assert paper_case().with_values({"ked.integrator": "richardson3", "trajectory.duration": 0.012})


@pytest.fixture(scope="module")
def paper_runs():
    """ked on the paper case by the three-run extrapolation at 1e-3 and 5e-4 s, and the converged
    answer (the two-run extrapolation at 6.25e-5 s: its error there 1e-6 of the default's)."""
    from planar_robot.dynamics import simulate_rigid

    sc = paper_case()
    runs = {h: ked_method.simulate(sc.with_values({"ked.integrator": "richardson3", "discretization.time_step": h}))
            for h in (1e-3, 5e-4)}
    return runs, ked_method.simulate(sc.with_values({"discretization.time_step": FINEST})), simulate_rigid(sc)


def test_the_three_run_extrapolation_is_sixth_order(paper_runs):
    """Halving its step divides its worst channel's error by about 2^6 (measured 63): the weights,
    the smoothing's end and the dense output all at sixth order; and at its default 1e-3 s (runs at
    2, 4 and 6 ms, 1375 steps against the two-run default's 2250) within a fifth of the 0.1 % bar
    (measured 0.007 %)."""
    runs, converged, rigid = paper_runs
    errors = [_worst(runs[h], converged, rigid) for h in (1e-3, 5e-4)]
    assert 64 * 0.7 < errors[0] / errors[1] < 64 * 1.3
    assert errors[0] < 2e-4


def test_the_three_run_extrapolation_with_an_odd_number_of_steps():
    """0.401 s at 1e-3 s: the finest run (2 ms) ends before the last instant, which its last step's
    interpolant gives; it stays as close to the converged answer as the instants before it."""
    sc = paper_case().with_values({"trajectory.duration": 0.401, "ked.integrator": "richardson3"})
    run = ked_method.simulate(sc)
    converged = ked_method.simulate(sc.with_values({"ked.integrator": "richardson", "discretization.time_step": 1.25e-4}))
    scale = np.abs(converged.errors).max(axis=0)
    gap = np.abs(run.errors - converged.errors) / scale
    assert gap[-1].max() < 1e-4 and gap.max() < 1e-4
    assert np.abs(run.tau - converged.tau).max() < 1e-4 * np.abs(converged.tau).max()


def test_the_three_run_extrapolation_combines_the_runs_moments():
    """On a PRR leg the rail force reads the slider link's stiff axial mode, which has no h^2
    expansion at these steps: the moments of the combined states are 20 % off in its oscillating
    part, the combination of each run's own moments (which satisfy its equations of motion) 0.14 %
    (`simulation.harmonic_runs`)."""
    from planar_robot.dynamics import simulate_rigid
    from planar_robot.scenario import scenario_from_dict

    from legs_toml import example  # tests/ helper

    sc = scenario_from_dict(example("mixed")).with_values(SHORT)
    run = ked_method.simulate(sc.with_values({"ked.integrator": "richardson3"}))
    converged = ked_method.simulate(sc.with_values({"discretization.time_step": 1.25e-4}))
    assert _worst(run, converged, simulate_rigid(sc)) < 5e-3


def test_the_three_run_extrapolation_runs_no_second_pass_alongside():
    """ked's estimate at the run's step shares the Newmark run at h (`shared_pass`): the three-run
    extrapolation has none, so the estimate runs its own and a shared pass is refused."""
    from ked_method.shared_pass import estimate_shares_step
    from ked_method.simulation import simulate_motion
    from planar_robot.kinematics import commanded_motion

    sc = paper_case().with_values({**SHORT, "ked.integrator": "richardson3"})
    assert not estimate_shares_step(sc) and estimate_shares_step(sc.with_values({"ked.integrator": "richardson"}))
    motion = commanded_motion(sc, sc.integration_times())
    with pytest.raises(ValueError, match="no Newmark run at h"):
        simulate_motion(sc, motion, alongside=True)
    estimate = ked_method.simulate(sc, estimate=True).estimate
    same = ked_method.simulate(sc.with_values({"ked.integrator": "richardson"}), estimate=True).estimate
    assert estimate.peak == pytest.approx(same.peak, rel=1e-3)


@pytest.mark.parametrize("robot", ["3rrr_paper", "3prr", "3rrr_rigid_passive", "mixed"])
def test_the_coarse_runs_inputs_are_the_fine_runs_at_its_instants(robot):
    """Richardson's coarse run reads the fine run's rigid-motion inputs at its instants
    (`simulation.integrate_sharing`): they are those of the sampled motion and joint forces, bit
    for bit, and the extrapolated run from them is the one whose coarse run computes its own."""
    from ked_method import kernel
    from ked_method.axial_force import rigid_joint_forces
    from ked_method.layout import build_robot, modes_of
    from ked_method.simulation import elastic_bounds, integrate_sharing
    from ked_method.terms import terms_from_section
    from planar_robot.kinematics import commanded_motion
    from planar_robot.scenario import scenario_from_dict
    from planar_robot.shapes import sample_motion

    from legs_toml import example  # tests/ helper

    s = scenario_from_dict(example(robot)).with_values(SHORT)
    model = build_robot(s, terms_from_section(s.ked), modes_of(s))
    motion = commanded_motion(s, s.integration_times())
    idx = coarse_indices(len(motion.t))
    forces = rigid_joint_forces(model, motion)
    fine = kernel.rigid_motion_inputs(model, motion, forces)
    own = kernel.rigid_motion_inputs(model, sample_motion(motion, idx), tuple(f[idx] for f in forces))
    assert fine.keys() == own.keys()
    for name in fine:
        assert np.array_equal(fine[name][idx], own[name]), name
    # the extrapolated run is the one whose coarse run computes its own inputs
    from ked_method.constraints import dependent_columns
    from ked_method.simulation import initial_state, newmark_run

    h, bound, dependent = s.discretization.time_step, elastic_bounds(s, model), dependent_columns(model, motion)
    x0 = initial_state(model, motion, dependent)
    runs = [newmark_run(model, motion, h, x0, bound, forces, None, dependent),
            newmark_run(model, sample_motion(motion, idx), 2 * h, x0, bound, tuple(f[idx] for f in forces), None,
                        dependent)]
    X, tau, _ = integrate_sharing(model, motion, h, bound, None, "richardson")[0]
    assert np.array_equal(X, extrapolate(runs[0][0], runs[1][0], axis=1))
    assert np.array_equal(tau, extrapolate(runs[0][1], runs[1][1]))
