"""Servo drives in KED (`ked_method.servo`, docs/howto/servo.md): the joint deviation e_i as the active
link's root rotation, with the servo's k_p, k_d, rotor inertia J and feedforward.

Each check fails when its term is wrong: the compiled loop's servo terms against the numpy system
(both passes); the stiff-servo limit (the prescribed drive, the difference as 1/k_p); the link on
its servo against the closed-form frequencies of a beam on a torsional spring with a rotor; the
robot's frequencies with servo stiffness between the free and the locked actuators; the power
balance of a servo run at a frozen pose (servo work = kinetic + strain energy + dissipation).
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

import ked_method
from ked_method import link as lk
from ked_method.assembly import system_equations
from ked_method.layout import build_robot, section_of
from ked_method.modes import natural_frequencies
from ked_method.servo import ROOT_ROTATION, ServoGains, ServoRun, servo_link, servo_torque
from ked_method.simulation import reference_time_loop, simulate_motion, time_loop
from ked_method.terms import SECOND_ORDER_TERMS, Terms
from planar_robot import paper_case
from planar_robot.drive import prescribed_twin, servo_inertia
from planar_robot.kinematics import commanded_motion
from planar_robot.shapes import sample_motion

ROTOR = 1e-5  # kg m^2


def servo_values(bandwidth_hz: float, zeta: float = 0.7, feedforward: str = "rigid", J: float = ROTOR) -> dict:
    """[drive] keys of a servo of the given bandwidth sqrt(k_p / J_tot) and damping ratio zeta."""
    base = paper_case().with_values({"drive.kind": "servo", "drive.stiffness": 1.0, "drive.damping": 0.0,
                                     "drive.rotor_inertia": J, "drive.feedforward": "none"})
    J_tot = float(servo_inertia(base)[0])
    w = 2 * np.pi * bandwidth_hz
    return {"drive.kind": "servo", "drive.stiffness": J_tot * w**2, "drive.damping": 2 * zeta * J_tot * w,
            "drive.rotor_inertia": J, "drive.feedforward": feedforward}


@pytest.mark.parametrize("order", [1, 2])
def test_the_loops_servo_terms_equal_the_numpy_system(order):
    """The compiled loop's k_p, k_d and tau_ff on e (and the second pass) against `system_equations`
    integrated by `newmark`: the same solution to round-off (a sign of a servo term flipped in either
    fails it)."""
    scenario = paper_case().with_values({"discretization.time_step": 2e-3, "discretization.output_step": 2e-3,
                                         "discretization.elements_per_link": 2, "trajectory.duration": 0.6})
    gains = ServoGains((40.0, 60.0, 80.0), (0.2, 0.1, 0.3), (1e-4, 2e-4, 0.0))
    model = build_robot(scenario, Terms(), 2, gains)
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t)
    load = 0.05 * np.column_stack([np.sin(9 * t), np.cos(5 * t) - 1, t])
    switches = np.array([getattr(model.terms, n) for n in SECOND_ORDER_TERMS]) if order == 2 else None
    X, tau = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf), switches, load=load)
    Q, V, _ = reference_time_loop(model, motion, t[1] - t[0], order=order, load=load)
    e = model.servo.columns
    assert np.abs(Q[:, e]).max(axis=0).min() > 1e-4   # every servo deflected
    assert np.abs(X[0] - Q).max() < 1e-9 * np.abs(Q).max()
    assert np.abs(X[1] - V).max() < 1e-9 * np.abs(V).max()
    assert np.allclose(tau, load - np.array(gains.stiffness) * Q[:, e] - np.array(gains.damping) * V[:, e],
                       rtol=0, atol=1e-9 * np.abs(tau).max())


@pytest.mark.parametrize("order", [1, 2])
def test_a_stiff_servo_tends_to_the_prescribed_drive_as_one_over_kp(order):
    """Rigid feedforward, damping ratio 0.7: doubling the bandwidth (k_p x 4) shrinks the difference
    from the prescribed drive fourfold in every platform error and in the moments. Measured
    (h = 0.25 ms, 100 -> 200 Hz): ratios 4.00-4.10 (ked and ked2); 50 -> 100 Hz 3.3-4.2 (not yet
    asymptotic). The step keeps omega h <= 0.31 at 200 Hz."""
    scenario = paper_case().with_values({"discretization.time_step": 2.5e-4})
    prescribed = ked_method.simulate(scenario, order=order)
    diffs = []
    for bandwidth in (100.0, 200.0):
        servo = ked_method.simulate(scenario.with_values(servo_values(bandwidth)), order=order)
        diffs.append(np.r_[np.abs(servo.errors - prescribed.errors).max(axis=0),
                           np.abs(servo.tau - prescribed.tau).max()])
        assert np.abs(servo.deviation).max() > 0
    ratio = diffs[0] / diffs[1]
    assert np.all((ratio > 3.7) & (ratio < 4.4)), ratio
    # and the stiff servo is close: within 3 % of the prescribed peak error at 200 Hz
    assert np.all(diffs[1][:3] < 0.03 * np.abs(prescribed.errors).max(axis=0))


def spring_hinged_beam_frequencies(EI: float, rho_a: float, L: float, k: float, J: float, count: int) -> np.ndarray:
    """The lowest `count` frequencies (Hz) of an Euler-Bernoulli beam pinned at x = 0 on a torsional
    spring k with a rotor J there, free at x = L: w = A ch + B sh + C cos + D sin (beta x), with
    w(0) = 0, EI w''(0) = (k - J omega^2) w'(0), w''(L) = w'''(L) = 0, omega^2 = EI beta^4 / rho A."""
    def det(b):
        k_eff = k - J * EI * b**4 / rho_a
        ch, sh, c, s = np.cosh(b * L), np.sinh(b * L), np.cos(b * L), np.sin(b * L)
        return np.linalg.det(np.array([[1, 0, 1, 0], [EI * b**2, -k_eff * b, -EI * b**2, -k_eff * b],
                                       [ch, sh, -c, -s], [sh, ch, s, -c]]))
    grid = np.linspace(1e-3, 12.0 / L, 6000)
    d = np.array([det(b) for b in grid])
    roots = [brentq(det, grid[i], grid[i + 1]) for i in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
    return np.sqrt(EI * np.array(roots[:count])**4 / rho_a) / (2 * np.pi)


@pytest.mark.parametrize("k_p, J", [(5.0, 0.0), (20.0, 2e-4), (200.0, 1e-3)])
def test_a_link_on_its_servo_has_the_closed_form_frequencies(k_p, J):
    """The active link of a servo (`servo_link`: root pinned, its rotation e free with the rotor J,
    k_p on e) with a free tip: its three lowest frequencies against the spring-hinged beam's
    (Euler-Bernoulli: shear, rotary inertia and end masses off; 16 elements, full FE). Measured:
    agreement to 1e-7 relative; the bound 1e-5. J left out of the mass or k_p of the stiffness
    moves the first frequency by percents."""
    links = paper_case().robot.legs[0].links[0]
    L = paper_case().robot.legs[0].link_lengths[0]
    link = lk.assemble_link(section_of(links), L, 16, Terms(shear=False, rotary_inertia=False, lumped_mass=False))
    rl = servo_link(link, None, J)
    K = rl.K.copy()
    K[ROOT_ROTATION, ROOT_ROTATION] += k_p
    mu, _ = lk.largest_modes(rl.M, K, 3)
    ked = np.sort(1.0 / np.sqrt(mu)) / (2 * np.pi)
    exact = spring_hinged_beam_frequencies(links.bending_stiffness, links.mass_per_length, L, k_p, J, 3)
    assert np.allclose(ked, exact, rtol=1e-5, atol=0), (ked, exact)


def test_the_robots_frequencies_with_servo_stiffness_lie_below_the_locked_ones():
    """`natural_frequencies` of a servo scenario: each frequency at most the locked one (a servo only
    relaxes a constraint), and the lowest ones approach the locked ones as k_p grows (within 0.5 %
    at a 2 kHz servo; a 20 Hz servo (on J_tot, the rotor and the active link) brings the lowest, 6.9 Hz, down to 5.2 Hz)."""
    scenario = paper_case()
    locked = natural_frequencies(scenario, count=6)
    soft = natural_frequencies(scenario.with_values(servo_values(20.0)), count=6)
    stiff = natural_frequencies(scenario.with_values(servo_values(2000.0)), count=6)
    assert np.all(soft <= locked * (1 + 1e-9)) and np.all(stiff <= locked * (1 + 1e-9))
    assert soft[0] < 0.85 * locked[0]   # measured 0.76
    assert np.allclose(stiff, locked, rtol=5e-3)


def frozen_motion(scenario, t: np.ndarray):
    """The commanded motion's first pose held still at times t (no rigid motion)."""
    motion = sample_motion(commanded_motion(scenario, np.zeros(1)), np.zeros(len(t), int))
    still = {k: np.zeros_like(v) for k, v in motion.__dict__.items() if k.endswith("_d") or k.endswith("_dd")}
    return replace(motion, t=t, **still)


def test_a_servo_runs_power_balance_at_a_frozen_pose():
    """At a pose held still (no frame motion), a torque pulse on the servos: the servo's work
    int tau . q' dt (tau = tau_ff - k_p e - k_d e', q' = e') equals the kinetic energy, the links'
    strain energy and the structure's Rayleigh dissipation. Newmark's average acceleration conserves
    a linear system's energy; measured: balance to 2e-5 of the work (h = 0.1 ms); the bound 1e-3.
    The servo moment's k_p or k_d sign flipped, or the loop's load on e, breaks it by far more."""
    scenario = paper_case().with_values({"discretization.time_step": 1e-4, "discretization.elements_per_link": 2,
                                         "trajectory.duration": 0.1})
    t = scenario.integration_times()
    gains = ServoGains((30.0, 50.0, 70.0), (0.05, 0.08, 0.1), (1e-4, 2e-4, 3e-4))
    pulse = np.where(t < 0.02, np.sin(np.pi * t / 0.02) ** 2, 0.0)[:, None] * np.array([0.3, -0.2, 0.25])
    motion = frozen_motion(scenario, t)
    model = build_robot(scenario, Terms(), 2, gains)
    X, tau = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf), load=pulse)
    Q, V = X[0], X[1]
    e_d = V[:, model.servo.columns]
    work = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * ((tau * e_d)[1:] + (tau * e_d)[:-1]).sum(1))])
    M, C, K, _ = system_equations(model, motion, np.array([0]))
    M, C, K = M[0], C[0], K[0]
    e = model.servo.columns
    C_s, K_s = C.copy(), K.copy()    # the structure's own: the servo's k_d and k_p taken out
    C_s[e, e] -= np.array(gains.damping)
    K_s[e, e] -= np.array(gains.stiffness)
    kinetic = 0.5 * np.einsum("ni,ij,nj->n", V, M, V)
    strain = 0.5 * np.einsum("ni,ij,nj->n", Q, K_s, Q)
    power = np.einsum("ni,ij,nj->n", V, C_s, V)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (power[1:] + power[:-1]))])
    balance = work - kinetic - strain - dissipated
    assert work.max() > 0 and dissipated[-1] > 0.01 * work.max() and strain.max() > 0.1 * work.max()
    assert np.abs(balance).max() < 1e-3 * np.abs(work).max(), np.abs(balance).max() / np.abs(work).max()
    # the same run through the API: its moments and deviations
    sol = simulate_motion(scenario, motion, Terms(), modes=2, integrator="newmark", servo=ServoRun(gains, pulse))
    assert np.array_equal(sol.tau, tau) and np.array_equal(sol.e, Q[:, e])
    assert np.allclose(tau, servo_torque(model, X, pulse), rtol=0, atol=0)


def test_ked2_within_two_percent_of_exudyn_ancf_at_a_moderate_servo():
    """The paper case on 30 Hz servos (zeta 0.7, rigid feedforward): ked2 against exudyn-ancf in the
    platform errors and the joint deviations, peak and relative L2 within 2 % (the studies'
    measures). Measured: dx 0.10 / 0.07 %, dy 0.02 / 0.06 %, dphi 1.42 / 0.95 %, e_i at most
    0.17 / 0.53 % (peak / L2); the prescribed drive's dphi: 0.58 / 0.46 %."""
    from planar_robot.discrepancy import peak, relative_l2
    import reference_exudyn

    scenario = paper_case().with_values(servo_values(30.0))
    ked2 = ked_method.simulate(scenario, order=2)
    ancf = reference_exudyn.simulate(scenario, links="ancf")
    assert np.array_equal(ked2.t, ancf.t)
    pairs = [(ked2.errors[:, j], ancf.errors[:, j]) for j in range(3)]
    pairs += [(ked2.deviation[:, i], ancf.deviation[:, i]) for i in range(3)]
    for k, r in pairs:
        assert np.abs(r).max() > 0
        assert peak(k, r) < 0.02 and relative_l2(k, r) < 0.02, (peak(k, r), relative_l2(k, r))


def test_a_servo_on_a_leg_ked_does_not_build_is_refused_by_name(tmp_path):
    """A servo on a PRR leg with a rigid link (a constraint on z in KED) is refused before any run,
    naming the drive and the leg."""
    from pathlib import Path

    from planar_robot.errors import ScenarioError
    from planar_robot.scenario import load_scenario

    text = (Path(__file__).parents[1] / "studies" / "robots" / "3prr.toml").read_text()
    (tmp_path / "rigid.toml").write_text(text.replace("flexible = [true]", "flexible = [false]", 1))
    prr = load_scenario(tmp_path / "rigid.toml")
    servo = {"drive.kind": "servo", "drive.stiffness": 2e4, "drive.damping": 50.0, "drive.rotor_inertia": 0.0,
             "drive.feedforward": "none"}
    with pytest.raises(ScenarioError, match=r"'drive.kind' = 'servo': leg 1 \(PRR, flexible = \[False\]"):
        ked_method.simulate(prr.with_values(servo))


@pytest.mark.parametrize("bandwidth", [10.0, 30.0])
def test_the_servo_frequencies_agree_with_exudyn_ancf(bandwidth):
    """The paper case's eight lowest frequencies on servos against exudyn-ancf's eigenvalues (its
    servo stiffness, `reference_exudyn.modes`): within 0.2 %. Measured at most 0.094 % (the
    locked robot's: 0.15 %, the two meshes' difference at the 7th and 8th); the lowest three, the
    servo-dominated ones (10 Hz servos halve them), within 0.01 %."""
    import reference_exudyn

    scenario = paper_case().with_values(servo_values(bandwidth))
    ked = natural_frequencies(scenario, count=8)
    ancf = reference_exudyn.natural_frequencies(scenario, count=8)
    assert np.allclose(ked, ancf, rtol=2e-3, atol=0), ked / ancf - 1
    assert np.allclose(ked[:3], ancf[:3], rtol=1e-4, atol=0), ked[:3] / ancf[:3] - 1
    assert np.all(ked[:3] < 0.9 * natural_frequencies(paper_case(), count=3))


def test_the_strain_gauges_of_a_servo_run_read_its_own_layout():
    """A servo run's gauges (the active links' Q has e first) against exudyn-ancf at 30 Hz servos:
    the mid-span deflections within 1 % peak and 2.5 % L2 (measured 0.84 % / 2.03 %, the prescribed
    drive's 0.50 % / 1.93 %); read on the prescribed layout they would be off by far more."""
    from planar_robot.discrepancy import peak, relative_l2
    import reference_exudyn

    scenario = paper_case().with_values(servo_values(30.0))
    ked2 = ked_method.simulate(scenario, order=2)
    ancf = reference_exudyn.simulate(scenario, links="ancf")
    for name in (n for n in ked2.gauges if n.startswith("w_")):
        assert peak(ked2.gauges[name], ancf.gauges[name]) < 0.01
        assert relative_l2(ked2.gauges[name], ancf.gauges[name]) < 0.025


def prr_servo(bandwidth_hz: float, feedforward: str = "none", zeta: float = 0.7, J: float = 0.05):
    """The 3-PRR of docs/howto/robot.md (studies/robots/3prr.toml) on servo sliders of the given bandwidth
    sqrt(k_p / m_tot) (m_tot: slider, its joint's lumped mass and J, kg)."""
    from pathlib import Path

    from planar_robot.scenario import load_scenario

    prr = load_scenario(Path(__file__).parents[1] / "studies" / "robots" / "3prr.toml")
    base = prr.with_values({"drive.kind": "servo", "drive.stiffness": 1.0, "drive.damping": 0.0,
                            "drive.rotor_inertia": J, "drive.feedforward": feedforward})
    m_tot = float(servo_inertia(base)[0])
    w = 2 * np.pi * bandwidth_hz
    return base.with_values({"drive.stiffness": m_tot * w**2, "drive.damping": 2 * zeta * m_tot * w})


@pytest.mark.parametrize("order", [1, 2])
def test_the_loops_slider_servo_equals_the_numpy_system(order):
    """A PRR leg's servo (e after z, the link's root moving along the rail, the slider's mass at its
    root, the servo on its root rows, e condensed with the leg): the compiled loop against
    `system_equations` integrated by `newmark`, both passes, to round-off."""
    scenario = prr_servo(30.0).with_values({"discretization.time_step": 2e-3, "discretization.output_step": 2e-3,
                                            "discretization.elements_per_link": 2, "trajectory.duration": 0.6})
    model = build_robot(scenario, Terms(), 2)
    t = scenario.integration_times()
    motion = commanded_motion(prescribed_twin(scenario), t)
    load = 2.0 * np.column_stack([np.sin(9 * t), np.cos(5 * t) - 1, t])
    switches = np.array([getattr(model.terms, n) for n in SECOND_ORDER_TERMS]) if order == 2 else None
    X, tau = time_loop(model, motion, t[1] - t[0], np.full(model.size, np.inf), switches, load=load)
    Q, V, _ = reference_time_loop(model, motion, t[1] - t[0], order=order, load=load)
    e = model.servo.columns
    assert np.abs(Q[:, e]).max(axis=0).min() > 1e-6
    assert np.abs(X[0] - Q).max() < 1e-9 * np.abs(Q).max()
    assert np.abs(X[1] - V).max() < 1e-9 * np.abs(V).max()


def test_ked2_on_servo_sliders_matches_exudyn_ancf():
    """The 3-PRR on 30 Hz servo sliders without feedforward (the platform error is the servos'
    compliance, 0.30 mm against 0.14 um with the sliders prescribed): ked2 against exudyn-ancf in
    the platform errors, the joint deviations and the servo forces, peak and L2 within 0.05 %.
    Measured at most 0.002 %; a slider mass left out of e (or J) moves them by percents."""
    from planar_robot.discrepancy import peak, relative_l2
    import reference_exudyn

    scenario = prr_servo(30.0)
    ked2 = ked_method.simulate(scenario, order=2)
    ancf = reference_exudyn.simulate(scenario, links="ancf")
    pairs = [(ked2.errors[:, j], ancf.errors[:, j]) for j in range(3)]
    pairs += [(ked2.deviation[:, i], ancf.deviation[:, i]) for i in range(3)]
    pairs += [(ked2.tau[:, i], ancf.tau[:, i]) for i in range(3)]
    for k, r in pairs:
        assert np.abs(r).max() > 0
        assert peak(k, r) < 5e-4 and relative_l2(k, r) < 5e-4, (peak(k, r), relative_l2(k, r))


def test_ked2_on_servos_with_its_own_newton_feedforward_stays_on_the_trajectory():
    """The paper case on 30 Hz servos with the ked2 feedforward (the Newton inverse of the prescribed
    ked2: its joint motion the command, its driving moments + J q_cmd'' the feedforward): the servo
    model run along that command with that load must reproduce the inverse, the servos barely
    working. Measured: peak position error 3.9 um against 5.8 mm with the rigid feedforward (0.07 %),
    joint deviations 3.8 urad against 2.1 mrad (0.19 %); bounds 1 % for both. A servo load
    inconsistent with the prescribed model's driving moment (its sign, its point of action) would
    leave deviations of the rigid feedforward's size."""
    scenario = paper_case()
    rigid = ked_method.simulate(scenario.with_values(servo_values(30.0, feedforward="rigid")), order=2)
    newton = ked_method.simulate(scenario.with_values(servo_values(30.0, feedforward="ked2")), order=2)
    position = lambda r: np.hypot(r.dx, r.dy).max()  # noqa: E731
    assert position(newton) < 0.01 * position(rigid), (position(newton), position(rigid))
    assert np.abs(newton.deviation).max() < 0.01 * np.abs(rigid.deviation).max()
