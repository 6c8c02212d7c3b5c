"""Tests of the Exudyn reference model (reference_exudyn, SPEC section 6 and issue 3).

The `paper` fixture (the paper case) comes from conftest.py."""
from __future__ import annotations

import numpy as np
import pytest

from planar_robot.dynamics import driving_moments, simulate_rigid
from planar_robot.joint_motion import JointMotion
from planar_robot.kinematics import commanded_motion
from planar_robot.response import pose_errors
from planar_robot.scenario import ScenarioError

import reference_exudyn as rx
from reference_exudyn.checks import axial_creep, cantilever_frequencies, static_cantilever
from reference_exudyn.drive import circle_drive_angles
from reference_exudyn.solver import resample


@pytest.fixture(scope="module")
def ancf_run(paper):
    """The paper case on the default ANCF model (raw histories on the integration grid)."""
    return rx.run(paper, links="ancf")


def rel_l2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=0) / np.linalg.norm(b, axis=0)


# --- drive ------------------------------------------------------------------------------------

def test_symbolic_drive_expression_is_the_rigid_inverse_kinematics(paper):
    t = np.linspace(0.0, paper.trajectory.duration, 3001)
    theta = commanded_motion(paper, t).theta
    assert np.max(np.abs(circle_drive_angles(paper, t) - (theta - theta[0]))) < 1e-12


@pytest.mark.slow
def test_active_links_follow_the_commanded_angles(paper, ancf_run):
    theta = commanded_motion(paper, ancf_run.t).theta
    assert ancf_run.drive == "step"
    assert np.max(np.abs(ancf_run.root_angle - theta)) < 1e-8


@pytest.mark.slow
def test_all_drives_give_the_same_response(paper):
    short = paper.with_values({"trajectory.duration": 0.6})
    ref = rx.simulate(short, links="ancf", drive="symbolic")
    scale = np.max(np.abs(ref.errors), axis=0)
    for drive in ("step", "python", "python-ik"):
        other = rx.simulate(short, links="ancf", drive=drive)
        assert np.max(np.abs(other.errors - ref.errors) / scale) < 1e-6, drive
        assert np.max(np.abs(other.tau - ref.tau)) < 1e-6 * np.max(np.abs(ref.tau)), drive


@pytest.mark.slow
def test_joint_reaction_equals_the_root_bending_moment(ancf_run):
    # two independent measures of the driving moment: the motor joint's reaction and the bending
    # moment of the first ANCF element at the base (differ by the element's curvature interpolation)
    peak = np.max(np.abs(ancf_run.tau), axis=0)
    assert np.all(np.max(np.abs(ancf_run.root_moment - ancf_run.tau), axis=0) < 2e-3 * peak)


# --- rigid links against the analytic rigid-body dynamics ----------------------------------------

@pytest.mark.slow
def test_rigid_links_give_the_analytic_driving_moments(paper):
    response = rx.simulate(paper, links="rigid")
    motion = commanded_motion(paper, response.t)
    expected = driving_moments(paper, motion)
    peak = np.max(np.abs(expected))
    assert np.max(np.abs(response.tau - expected)) < 1e-4 * peak
    # rigid links follow the nominal pose exactly
    assert np.max(np.abs(response.errors[:, :2])) < 1e-9
    assert np.max(np.abs(response.errors[:, 2])) < 1e-8


@pytest.mark.slow
def test_joint_motion_of_the_rigid_ik_reproduces_the_default_run(paper):
    t = paper.output_times()
    jm = JointMotion(t, commanded_motion(paper, t).theta)
    driven = rx.simulate(paper, jm, links="ancf")  # through the file's spline
    default = rx.simulate(paper, links="ancf", drive="symbolic")  # closed-form rigid IK
    scale = np.max(np.abs(default.errors), axis=0)
    assert np.max(np.abs(driven.errors - default.errors) / scale) < 1e-6
    assert np.max(np.abs(driven.tau - default.tau)) < 1e-6 * np.max(np.abs(default.tau))


@pytest.mark.slow
def test_joint_motion_file_drives_the_motors(paper):
    # a joint motion that is not the rigid IK of the trajectory: a small extra swing of motor 1
    t = paper.output_times()  # sampled like the files the inverse-dynamics iteration writes
    theta = commanded_motion(paper, t).theta.copy()
    theta[:, 0] += 0.01 * np.sin(np.pi * t / paper.trajectory.duration) ** 4
    jm = JointMotion(t, theta)
    response = rx.simulate(paper, jm, links="rigid")
    expected = simulate_rigid(paper, jm)
    # errors are measured against the nominal trajectory: this motion leaves a pose error, exactly
    # the forward kinematics of the given joint motion
    assert np.max(np.abs(response.errors[:, :2])) > 1e-4
    assert np.max(np.abs(response.errors - expected.errors)) < 1e-8
    # the moments follow the spline's accelerations (a small step-to-step ripple of the
    # index-3 reactions of rigid links is excited by the spline's piecewise third derivative)
    assert np.max(np.abs(response.tau - expected.tau)) < 5e-3 * np.max(np.abs(expected.tau))


# --- single links under a static tip load ---------------------------------------------------------

def test_ancf_cantilever_matches_euler_bernoulli(paper):
    ln, L, P = paper.links, paper.robot.legs[0].link_lengths[0], 1e-3
    expected = P * L**3 / (3.0 * ln.bending_stiffness)
    for angle in (0.0, 2.0):  # also a link that is not along x
        assert static_cantilever(paper, "ancf", load=P, angle=angle) == pytest.approx(expected, rel=5e-3)


@pytest.mark.parametrize("length", [0.2, 0.015])  # slender (L/h = 67) and stubby (L/h = 5)
def test_geometrically_exact_cantilever_matches_timoshenko(paper, length):
    ln, P = paper.links, 1e-3
    bending = P * length**3 / (3.0 * ln.bending_stiffness)
    shear = P * length / ln.shear_stiffness
    tip = static_cantilever(paper, "ge", length=length, load=P)
    assert tip == pytest.approx(bending + shear, rel=5e-3)
    if length < 0.1:  # the shear term is resolved: without it the stubby beam is off by > 2 %
        assert abs(tip / bending - 1.0) > 0.02


def test_stubby_geometrically_exact_link_from_a_scenario_deflects_like_timoshenko(paper):
    """exudyn-ge's link of L/h = 5 (height 0.04 m in the plane, 0.2 m long) built from the scenario's
    keys against P L^3 / 3EI + P L / (kappa G A) with kappa, G, A, I computed here from E, nu, b, h
    (not the project's shear stiffness). The shear part is 3 % of the deflection: kappa dropped
    (G A) would be 0.45 % off. The linear elements' own error is O(h^2) (default 8 elements:
    -0.38 %), so a fine mesh: 32 elements, measured -0.024 %, tolerance 0.2 % (issue 20: the
    dropped kappa survived every test)."""
    E, nu, b, h, length, P = 2.1e11, 0.3, 0.003, 0.04, 0.2, 1e-1
    scenario = paper.with_values({"links.height": h})
    A, I = b * h, b * h**3 / 12
    G, kappa = E / (2 * (1 + nu)), 10 * (1 + nu) / (12 + 11 * nu)
    bending, shear = P * length**3 / (3 * E * I), P * length / (kappa * G * A)
    assert shear / (bending + shear) > 0.02
    tip = static_cantilever(scenario, "ge", length=length, load=P, elements=32)
    assert tip == pytest.approx(bending + shear, rel=2e-3)


@pytest.mark.parametrize("links", ["ancf", "ge"])
def test_the_axial_damping_makes_a_link_creep_like_a_kelvin_voigt_bar(paper, links):
    """An axial tip load ramped over T = 5 beta: with the damping force beta EA du'/dt every axial mode
    relaxes with time beta, so the tip lags the static F(t) L / EA by (beta / T)(1 - exp(-T / beta))
    = 19.9 % of its final value (measured 19.87 % in both link models, 2e-4 off); without the
    axial damping it lags 1 % (issue 20: the ANCF axial damping dropped survived every test)."""
    import math

    ln, L, F, beta = paper.links, paper.robot.legs[0].link_lengths[0], 100.0, paper.damping.stiffness_proportional
    T = 5 * beta
    lag = 1.0 - axial_creep(paper, links, load=F, ramp_time=T) / (F * L / ln.axial_stiffness)
    assert lag == pytest.approx(beta / T * (1.0 - math.exp(-T / beta)), rel=5e-3)


def test_clamped_link_frequencies_match_euler_bernoulli(paper):
    # the eigenvalue path (constraint projection) on one link: beta_k L = 1.8751, 4.6941
    ln, L = paper.links, paper.robot.legs[0].link_lengths[0]
    scale = np.sqrt(ln.bending_stiffness / (ln.mass_per_length * L**4)) / (2.0 * np.pi)
    expected = scale * np.array([1.8751040687, 4.6940911330]) ** 2
    np.testing.assert_allclose(cantilever_frequencies(paper, "ancf", count=2), expected, rtol=5e-3)
    # linear GE elements: the first mode at the default mesh (slender: shear and rotary inertia ~1e-4)
    assert cantilever_frequencies(paper, "ge", count=1)[0] == pytest.approx(expected[0], rel=5e-3)


# --- the two flexible link models agree ---------------------------------------------------------

@pytest.mark.slow
def test_ancf_and_geometrically_exact_models_agree_on_the_paper_case(paper, ancf_run):
    t = paper.output_times()
    ancf = rx.simulate(paper, links="ancf")
    ge_run = rx.run(paper, links="ge")
    # the geometrically exact links are driven by the same joint (root node rotation)
    assert np.max(np.abs(ge_run.root_angle - commanded_motion(paper, ge_run.t).theta)) < 1e-8
    pose, _ = resample(ge_run, t)
    ge_errors = pose_errors(paper, t, pose)
    assert np.all(rel_l2(ge_errors, ancf.errors) < 0.02)
    # and the response is a real elastic one (millimetres, not round-off)
    assert np.max(np.abs(ancf.errors[:, :2])) > 1e-3
    assert len(ancf.t) == len(t) and np.allclose(ancf.t, t)


def test_flexible_moments_oscillate_about_the_rigid_ones(paper):
    ancf = rx.simulate(paper, links="ancf")
    rigid = simulate_rigid(paper)
    peak = np.max(np.abs(rigid.tau))
    # same mean motion, so the flexible moments stay within the order of the rigid ones
    assert rel_l2(ancf.tau, rigid.tau).max() < 0.5
    assert np.max(np.abs(ancf.tau - rigid.tau)) > 1e-3 * peak


# --- failures are errors ------------------------------------------------------------------------

def test_failed_solve_raises_solver_error_naming_the_time(paper):
    # Exudyn's own default absolute tolerance cannot be met (round-off of the axial stiffness)
    impossible = paper.with_values({"exudyn.newton_absolute_tolerance": 1e-14,
                                    "exudyn.newton_relative_tolerance": 1e-14,
                                    "trajectory.duration": 0.1})
    with pytest.raises(rx.SolverError, match=r"failed at t = [0-9.e+-]+ s") as info:
        rx.simulate(impossible, links="ancf")
    assert info.value.time_reached is not None and info.value.time_reached < 0.1


def test_solver_failure_during_the_motion_names_the_time_reached(paper, monkeypatch):
    import reference_exudyn.solver as solver

    original = solver.simulation_settings

    def starved(*args, **kwargs):  # too few Newton iterations once the robot accelerates
        settings = original(*args, **kwargs)
        newton = settings.timeIntegration.newton
        newton.maxIterations = newton.maxModifiedNewtonIterations = newton.maxModifiedNewtonRestartIterations = 2
        return settings

    monkeypatch.setattr(solver, "simulation_settings", starved)
    short = paper.with_values({"trajectory.duration": 0.3})
    with pytest.raises(rx.SolverError) as info:
        rx.simulate(short, links="ancf")
    reached = info.value.time_reached
    assert 0.0 < reached < 0.3
    assert f"reached {reached:.6g} s of 0.3 s" in str(info.value)


# --- natural frequencies ---------------------------------------------------------------------

@pytest.mark.slow
def test_natural_frequencies_with_motors_locked(paper):
    f_ancf = rx.natural_frequencies(paper, t=0.5, links="ancf", count=6)
    f_ge = rx.natural_frequencies(paper, t=0.5, links="ge", count=6)
    assert len(f_ancf) == 6 and np.all(np.diff(f_ancf) >= 0)
    assert f_ancf[0] > 1.0  # motors locked: no mechanism (zero) mode
    np.testing.assert_allclose(f_ge[:3], f_ancf[:3], rtol=0.01)
    # refining the mesh barely moves the lowest modes
    f_fine = rx.natural_frequencies(paper, t=0.5, links="ancf", count=3, elements_per_link=8)
    np.testing.assert_allclose(f_fine, f_ancf[:3], rtol=1e-3)
    # a stiffer material raises them by the square root
    stiff = rx.natural_frequencies(paper.with_values({"links.youngs_modulus": 4.2e11}), t=0.5, count=1)
    assert stiff[0] == pytest.approx(np.sqrt(2.0) * f_ancf[0], rel=1e-6)  # K scales with E, M does not


def test_gravity_loads_match_the_analytic_rigid_dynamics(paper):
    heavy = paper.with_values({"gravity.vector": [0.0, -9.81], "trajectory.duration": 0.5})
    response = rx.simulate(heavy, links="rigid")
    expected = simulate_rigid(heavy)
    without = simulate_rigid(heavy.with_values({"gravity.vector": [0.0, 0.0]}))
    assert np.max(np.abs(expected.tau - without.tau)) > 0.1  # gravity matters here
    assert np.max(np.abs(response.tau - expected.tau)) < 1e-4 * np.max(np.abs(expected.tau))


def test_mass_proportional_damping_is_refused(paper):
    with pytest.raises(ScenarioError, match="damping.mass_proportional"):
        rx.simulate(paper.with_values({"damping.mass_proportional": 1.0}), links="ancf")


@pytest.mark.slow
@pytest.mark.parametrize("drive", ["step", "symbolic"])
def test_repeated_runs_in_one_process_do_not_grow_its_memory(paper, drive):
    """Issue 20, item 9: every Exudyn run driven by a symbolic user function stayed in memory (a
    cycle through C++: 200 short runs grew the process 129 -> 267 MB, 0.37 MB a run); each run now
    releases its system. 40 runs of 0.05 s after two to warm up: the resident memory grows by less
    than 3 MB (measured 0.0 MB; 15 MB before). Memory, not time: independent of the machine's speed."""
    import gc
    import os

    def resident() -> int:
        try:
            return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except OSError:  # not Linux
            import psutil

            return psutil.Process().memory_info().rss

    short = paper.with_values({"trajectory.duration": 0.05})
    for _ in range(2):
        rx.simulate(short, drive=drive)
    gc.collect()
    before = resident()
    for _ in range(40):
        response = rx.simulate(short, drive=drive)
    gc.collect()
    assert np.all(np.isfinite(response.tau)) and np.abs(response.dx).max() > 0  # the results outlive the system
    assert resident() - before < 3 * 2**20
