"""Servo drives (SPEC section 13) in the shared package and the Exudyn reference: the [drive] keys
and their refusals, the command and its feedforwards, the e_1..e_3 columns, the time-step check,
and the physics of exudyn's servo (its limit as k_p grows, its frequencies against the rigid
robot's closed form, its power balance)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.linalg import eigh

from planar_robot.drive import (
    SERVO_STEP_ERROR, SERVO_STEP_WARNING, check_servo_step, prescribed_twin, servo_command, servo_frequencies,
    servo_gains, servo_inertia, servo_of,
)
from planar_robot.dynamics import driving_moments, kinetic_energy, potential_energy
from planar_robot.kinematics import commanded_motion, motion_from_joints
from planar_robot.resolved import resolved_values
from planar_robot.response import Response, read_response
from planar_robot.scenario import ScenarioError, load_scenario, paper_case, scenario_from_dict

SERVO = {"drive.kind": "servo", "drive.stiffness": 30.0}


def servo_at(scenario, bandwidth_hz: float, zeta: float = 0.7, feedforward: str = "rigid", J: float = 0.0):
    """The scenario with servos of the given bandwidth (`servo_gains`)."""
    return scenario.with_values({**servo_gains(scenario, bandwidth_hz, zeta, J), "drive.feedforward": feedforward})


def test_servo_gains_give_the_bandwidth_and_the_damping_ratio():
    """k_p = J_tot (2 pi f)^2, k_d = 2 zeta sqrt(k_p J_tot): the servo alone (J_tot on k_p, k_d) has
    the natural frequency f and the damping ratio zeta; bad values are refused."""
    s = paper_case().with_values(servo_gains(paper_case(), 20.0, 0.7, 1e-4))
    J_tot = servo_inertia(s)
    assert J_tot[0] == pytest.approx(1e-4 + 0.0140 * 0.2**2 / 3 + 0.04 * 0.2**2, rel=1e-3)  # rotor, rod, elbow mass
    np.testing.assert_allclose(servo_frequencies(s) / (2 * np.pi), 20.0)
    np.testing.assert_allclose(np.array(s.drive.damping) / (2 * np.sqrt(np.array(s.drive.stiffness) * J_tot)), 0.7)
    for bad in ((0.0, 0.7), (float("nan"), 0.7), (20.0, -0.1)):
        with pytest.raises(ScenarioError, match="bandwidth"):
            servo_gains(paper_case(), *bad)


# --- keys ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("drive, key", [
    ({"kind": "servo"}, "drive.stiffness"),                                   # required
    ({"kind": "servo", "stiffness": -1.0}, "drive.stiffness"),
    ({"kind": "servo", "stiffness": 0.0}, "drive.stiffness"),
    ({"kind": "servo", "stiffness": [1.0, 2.0]}, "drive.stiffness"),          # neither one nor three
    ({"kind": "servo", "stiffness": [1.0, float("inf"), 2.0]}, "drive.stiffness"),
    ({"kind": "servo", "stiffness": 1.0, "damping": float("nan")}, "drive.damping"),
    ({"kind": "servo", "stiffness": 1.0, "damping": -0.1}, "drive.damping"),
    ({"kind": "servo", "stiffness": 1.0, "rotor_inertia": [0.0, -1e-4, 0.0]}, "drive.rotor_inertia"),
    ({"kind": "servo", "stiffness": 1.0, "feedforward": "ked3"}, "drive.feedforward"),
    ({"kind": "servo", "stiffness": 1.0, "feedforward": "missing.csv"}, "missing.csv"),
    ({"kind": "stiff"}, "drive.kind"),
    ({"stiffness": 30.0}, "drive.stiffness"),                                 # a servo key, prescribed drive
    ({"kind": "prescribed", "feedforward": "none"}, "drive.feedforward"),
])
def test_bad_drive_values_are_refused_naming_the_key(drive, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        scenario_from_dict({"drive": drive})


def test_one_number_means_every_leg_and_a_list_one_per_leg():
    s = scenario_from_dict({"drive": {"kind": "servo", "stiffness": 30.0, "damping": [0.1, 0.2, 0.3]}})
    servo = servo_of(s)
    assert servo.k_p.tolist() == [30.0] * 3 and servo.k_d.tolist() == [0.1, 0.2, 0.3]
    assert servo.J.tolist() == [0.0] * 3 and servo.feedforward == "rigid"  # the defaults


def test_the_prescribed_drive_adds_nothing_to_a_run_identity_or_its_files():
    """The default drive: no content key, no [drive] in the resolved scenario, no e_ columns."""
    p = paper_case()
    assert servo_of(p) is None and "drive" not in p.to_dict() and "drive" not in resolved_values(p)
    s = p.with_values(SERVO)
    assert s.to_dict()["drive"]["stiffness"] == [30.0] * 3 and s != p
    assert prescribed_twin(s) == p


def test_a_feedforward_file_is_relative_to_the_scenario_and_used_as_given(tmp_path):
    (tmp_path / "ff.csv").write_text("t,tau_1,tau_2,tau_3\n0,0,0,0\n2,1,-2,4\n")
    (tmp_path / "s.toml").write_text('[drive]\nkind = "servo"\nstiffness = 30.0\nrotor_inertia = 0.1\n'
                                     'feedforward = "ff.csv"\n')
    s = load_scenario(tmp_path / "s.toml")
    assert s.to_dict()["drive"]["feedforward"].startswith("sha256:")  # the samples, not the path
    c = servo_command(s, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(c.tau_ff[2], [0.5, -1.0, 2.0])  # linear, no J q'' added
    with pytest.raises(ScenarioError, match=r"ff\.csv covers t = 0\.0 \.\. 2\.0 s"):
        s.with_values({"trajectory.duration": 3.0})  # refused at validation, before any run


def test_the_rigid_feedforward_is_the_rigid_inverse_dynamics_plus_the_rotor():
    s = paper_case().with_values({**SERVO, "drive.rotor_inertia": [1e-4, 2e-4, 3e-4]})
    t = s.output_times()
    c = servo_command(s, t)
    motion = commanded_motion(paper_case(), t)
    np.testing.assert_array_equal(c.q, motion.joint)
    np.testing.assert_allclose(c.tau_ff, driving_moments(paper_case(), motion) + [1e-4, 2e-4, 3e-4] * motion.joint_dd,
                               rtol=1e-12, atol=1e-14)
    none = servo_command(s.with_values({"drive.feedforward": "none"}), t)
    assert not np.any(none.tau_ff)


def test_the_ked2_feedforward_needs_its_source_registered(monkeypatch):
    from planar_robot import drive

    monkeypatch.setattr(drive, "FEEDFORWARD_SOURCES", {})
    s = paper_case().with_values({**SERVO, "drive.feedforward": "ked2"})
    with pytest.raises(ScenarioError, match="ked_method"):
        servo_command(s, s.output_times())


def test_a_servo_response_writes_e_after_tau3_and_reads_back(tmp_path):
    n = 4
    gauges = {"w_1_1": np.full(n, 1e-4), "eps_1_1": np.full(n, 1e-5)}
    r = Response.from_errors(np.arange(n) * 1e-3, np.ones((n, 3)) * 1e-3, np.ones((n, 3)), gauges,
                             deviation=np.arange(3 * n, dtype=float).reshape(n, 3) * 1e-3)
    r.write_csv(tmp_path / "response.csv")
    header = (tmp_path / "response.csv").read_text().splitlines()[0]
    assert header == "t,dx,dy,dphi,tau1,tau2,tau3,e_1,e_2,e_3,w_1_1,eps_1_1"
    back = read_response(tmp_path / "response.csv")
    np.testing.assert_allclose(back.deviation, r.deviation)
    assert list(back.gauges) == list(gauges) and back.channel("e_2")[1] == pytest.approx(4e-3)
    prescribed = Response.from_errors(r.t, r.errors, r.tau, gauges)
    assert prescribed.names == ["t", "dx", "dy", "dphi", "tau1", "tau2", "tau3", "w_1_1", "eps_1_1"]


# --- the time-step check -------------------------------------------------------------------------

def test_a_servo_beyond_the_step_is_refused_and_one_near_it_warned(capsys):
    p = paper_case()
    J = servo_inertia(p.with_values(SERVO))[0]
    h = 1e-3
    stiff = p.with_values({**SERVO, "drive.stiffness": J * (1.2 * SERVO_STEP_ERROR / h) ** 2})
    with pytest.raises(ScenarioError, match=r"'drive\.stiffness' = .*'exudyn\.time_step' = 0\.001"):
        check_servo_step(stiff, h, "exudyn.time_step")
    near = p.with_values({**SERVO, "drive.stiffness": J * (0.9 * SERVO_STEP_ERROR / h) ** 2})
    assert check_servo_step(near, h, "exudyn.time_step") and "drive.stiffness" in capsys.readouterr().err
    soft = p.with_values({**SERVO, "drive.stiffness": J * (0.9 * SERVO_STEP_WARNING / h) ** 2})
    assert check_servo_step(soft, h, "exudyn.time_step") == []
    assert servo_frequencies(near)[0] * h == pytest.approx(0.9 * SERVO_STEP_ERROR)


def test_exudyn_refuses_a_servo_its_step_cannot_resolve_before_running():
    from reference_exudyn.solver import run

    p = paper_case().with_values({"trajectory.duration": 0.1})
    with pytest.raises(ScenarioError, match="drive.stiffness"):
        run(servo_at(p, 400.0), links="ancf")  # omega h = 2.5 at the default 1 ms step


# --- physics of exudyn's servo -------------------------------------------------------------------

SHORT = {"trajectory.duration": 0.4, "exudyn.time_step": 2.5e-4}


def test_exudyn_servo_tends_to_the_prescribed_drive_as_one_over_k_p():
    """Rigid feedforward on flexible links: the servo's remaining error is the links' part of the
    driving moments over k_p. Over 50, 100, 200 Hz (k_p x 4 each, the damping ratio kept) the
    platform's and the torques' differences from the prescribed run fall as k_p^-1 (measured:
    slopes -0.94 and -1.00). A wrong velocity term (k_d (-q_cmd' - q')) leaves an error k_d q' / k_p
    ~ k_p^-1/2; a servo that ignored the command would not converge at all."""
    from reference_exudyn.solver import simulate

    p = paper_case().with_values(SHORT)
    ref = simulate(p, links="ancf")
    k, pos, tau = [], [], []
    for f in (50.0, 100.0, 200.0):
        s = servo_at(p, f)
        r = simulate(s, links="ancf")
        k.append(s.drive.stiffness[0])
        pos.append(np.max(np.abs(r.errors[:, :2] - ref.errors[:, :2])))
        tau.append(np.max(np.abs(r.tau - ref.tau)))
    assert np.polyfit(np.log(k), np.log(pos), 1)[0] == pytest.approx(-1.0, abs=0.1)
    assert np.polyfit(np.log(k), np.log(tau), 1)[0] == pytest.approx(-1.0, abs=0.1)
    assert pos[-1] < 0.05 * np.max(np.abs(ref.errors[:, :2]))


@pytest.mark.parametrize("robot", ["paper", "mixed"])
def test_exudyn_servo_on_rigid_links_with_rigid_feedforward_follows_exactly_and_lags_without(robot):
    """Rigid links, rotor inertia J: the rigid feedforward (rigid inverse dynamics + J q_cmd'') is the
    exact torque, so q follows q_cmd to solver precision and the servo's torque is that feedforward;
    without feedforward a 100 Hz servo lags by e = -tau / k_p (quasi-static against the 2.5 Hz
    circle: within 10 %; the damper's phase lag is 2 zeta f / f_s = 3.5 %). A flipped feedforward
    sign, a missing J q_cmd'' or a flipped spring torque fails it; on the mixed robot the PRR leg's
    slider servo too (its spring's effort along the rail, its feedforward load)."""
    from reference_exudyn.solver import simulate
    from studies.study import ROBOTS

    p = (paper_case() if robot == "paper" else load_scenario(ROBOTS / "mixed.toml")).with_values(
        {"trajectory.duration": 0.4})
    J = [2e-4 if not leg.prismatic else 0.05 for leg in p.robot.legs]  # a PRR leg's J: kg on the slider
    s = servo_at(p, 20.0, J=J)
    r = simulate(s, links="rigid")
    command = servo_command(s, r.t)
    assert np.max(np.abs(r.deviation)) < 1e-6
    np.testing.assert_allclose(r.tau, command.tau_ff, atol=1e-4 * np.max(np.abs(command.tau_ff)))
    fast = servo_at(p, 100.0, feedforward="none", J=J)
    lag = simulate(fast, links="rigid")
    quasi_static = -command.tau_ff / np.array(fast.drive.stiffness)
    assert np.max(np.abs(lag.deviation - quasi_static)) < 0.1 * np.max(np.abs(quasi_static))


def rigid_joint_mass_matrix(scenario, J) -> np.ndarray:
    """The rigid robot's mass matrix in the actuated coordinates at t = 0, M_q (T = q'^T M_q q' / 2),
    from planar_robot.dynamics' kinetic energy by polarisation, plus the rotors' diag(J)."""
    m = commanded_motion(scenario, np.array([0.0]))

    def T(rate):
        return kinetic_energy(scenario, motion_from_joints(scenario.robot, m.t, m.joint, rate[None],
                                                           np.zeros((1, 3)), m.pose))[0]

    E = np.eye(3)
    M = np.array([[(T(E[i] + E[j]) - T(E[i] - E[j])) / 2.0 for j in range(3)] for i in range(3)])
    return M + np.diag(J)


@pytest.mark.parametrize("robot", ["paper", "mixed"])
def test_exudyn_servo_frequencies_are_the_rigid_robots_closed_form(robot):
    """Rigid links on servos: three modes, the generalized eigenvalues of diag(k_p) against the rigid
    robot's joint mass matrix (planar_robot.dynamics, an independent code path) with the rotors;
    exudyn's eigenvalues agree to 1e-6. A rotor inertia not added (or on the wrong joint), a wrong
    stiffness, a PRR slider without its J fail it. The flexible links' lowest modes lie below."""
    from reference_exudyn.modes import natural_frequencies
    from studies.study import ROBOTS

    p = paper_case() if robot == "paper" else load_scenario(ROBOTS / "mixed.toml")
    k_p = np.array([20.0, 30.0, 40.0]) * [1.0 if not leg.prismatic else 500.0 for leg in p.robot.legs]
    J = np.array([1e-4, 2e-4, 3e-4]) * [1.0 if not leg.prismatic else 300.0 for leg in p.robot.legs]
    s = p.with_values({**SERVO, "drive.stiffness": k_p.tolist(), "drive.rotor_inertia": J.tolist(),
                       "drive.damping": 0.1})
    closed = np.sqrt(eigh(np.diag(k_p), rigid_joint_mass_matrix(p, J), eigvals_only=True)) / (2 * np.pi)
    found = natural_frequencies(s, links="rigid", count=5)
    np.testing.assert_allclose(found, closed, rtol=1e-6)
    flexible = natural_frequencies(s, links="ancf", count=3)
    assert np.all(flexible < closed)  # the links' compliance in series with the servos
    locked = natural_frequencies(p, links="ancf", count=1)
    assert flexible[0] < locked[0]    # a servo is softer than a locked motor
    from studies.commands import frequencies  # flex3rrr frequencies: the same for exudyn-rigid on servos

    np.testing.assert_allclose(frequencies(s, "exudyn-rigid", count=3), closed, rtol=1e-6)


def test_exudyn_servo_power_balance_on_rigid_links():
    """Rigid links (no strain energy, no link damping), gravity on, no feedforward so the servo
    lags and works: the servo's work int tau q' dt equals the change of the robot's kinetic and
    potential energy (planar_robot.dynamics along the model's own joint motion) plus the rotors'
    kinetic energy J q'^2 / 2, within 0.1 % of the peak kinetic energy (measured: 3e-6; without the rotor in the model: 2 %). A servo torque of the wrong sign,
    a rotor inertia left out of the model or the energy fail it."""
    from reference_exudyn.solver import run

    p = paper_case().with_values({"trajectory.duration": 0.4, "gravity.vector": [0.0, -9.81]})
    J = np.array([2e-4, 2e-4, 2e-4])
    s = servo_at(p, 15.0, feedforward="none", J=2e-4)
    r = run(s, links="rigid")
    spline = CubicSpline(r.t, r.root_angle)
    q, q_d, q_dd = spline(r.t), spline(r.t, 1), spline(r.t, 2)
    motion = motion_from_joints(p.robot, r.t, q, q_d, q_dd, commanded_motion(p, r.t).pose)
    kinetic = kinetic_energy(p, motion) + 0.5 * np.sum(J * q_d**2, axis=1)
    energy = kinetic + potential_energy(p, motion)
    power = np.sum(r.tau * q_d, axis=1)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(r.t))])
    assert np.max(kinetic) > 1e-4  # the run does move the robot
    assert np.max(np.abs(work - (energy - energy[0]))) < 1e-3 * np.max(kinetic)


def test_the_ked2_feedforward_cuts_exudyns_platform_error_far_below_the_rigid_ones():
    """The paper case on 20 Hz servos: with the rigid feedforward the servo follows the rigid
    command and the links' compliance and the servo's add up (measured: 6.45 mm peak); the ked2
    Newton inverse's command and forces leave only the ked2-exudyn model difference (measured:
    0.004 mm). The issue's criterion is a tenfold cut."""
    import ked_method  # noqa: F401 (registers the ked2 feedforward)
    from reference_exudyn.solver import simulate

    s = servo_at(paper_case(), 20.0, J=1e-4)
    rigid = simulate(s, links="ancf")
    ked2 = simulate(s.with_values({"drive.feedforward": "ked2"}), links="ancf")
    peak_rigid, peak_ked2 = (np.max(np.hypot(r.dx, r.dy)) for r in (rigid, ked2))
    assert peak_ked2 < 0.1 * peak_rigid
    assert np.max(np.abs(ked2.deviation)) < 0.1 * np.max(np.abs(rigid.deviation))


# --- the studies layer ---------------------------------------------------------------------------

def test_a_model_without_a_servo_refuses_a_servo_scenario_naming_the_ones_with_one():
    from studies.models import SERVO_MODELS, check_input

    with pytest.raises(ScenarioError, match="exudyn-ancf"):
        check_input("rigid", paper_case().with_values(SERVO))
    assert "rigid" not in SERVO_MODELS
    check_input("rigid", paper_case())  # the prescribed drive: every model


def test_a_ked2_feedforwards_case_key_holds_what_the_feedforward_reads():
    """An Exudyn run with the ked2 feedforward reads the KED keys and code (the Newton inverse):
    its case content keeps them; with the rigid feedforward, as with the prescribed drive, they are
    left out (a change of a KED key reuses the Exudyn run)."""
    from studies.runner import case_content

    ked2 = paper_case().with_values({**SERVO, "drive.feedforward": "ked2"})
    content = case_content(ked2.to_dict(), "exudyn-ancf", "v")
    assert "ked" in content["scenario"] and "time_step" in content["scenario"]["discretization"]
    assert content["feedforward_code"]
    for scenario in (paper_case(), paper_case().with_values(SERVO)):
        content = case_content(scenario.to_dict(), "exudyn-ancf", "v")
        assert "ked" not in content["scenario"] and "feedforward_code" not in content
    assert case_content(ked2.to_dict(), "exudyn-ancf", "v") != case_content(
        ked2.with_values({"ked.coriolis": False}).to_dict(), "exudyn-ancf", "v")


def test_flex3rrr_run_takes_a_servo_scenario_and_writes_the_deviations(tmp_path):
    from studies.cli import main

    (tmp_path / "servo.toml").write_text('[trajectory]\nduration = 0.2\n[drive]\nkind = "servo"\n'
                                         'stiffness = 30.0\ndamping = 0.3\nfeedforward = "none"\n')
    assert main(["run", str(tmp_path / "servo.toml"), "--model", "exudyn-rigid", "--out", str(tmp_path / "out")]) == 0
    r = read_response(tmp_path / "out" / "response.csv")
    assert r.names[7:10] == ["e_1", "e_2", "e_3"] and np.max(np.abs(r.deviation)) > 1e-4  # no feedforward: a lag
    assert main(["run", str(tmp_path / "servo.toml"), "--model", "rigid", "--out", str(tmp_path / "r")]) == 2


def test_the_servo_study_takes_its_gains_from_the_bandwidth():
    """studies/definitions/21_servo.toml: per bandwidth f (the case label) k_p = J_tot (2 pi f)^2 and
    k_d = 2 zeta sqrt(k_p J_tot), zeta = 0.7, to the 6 digits written; each with the three feedforwards."""
    from studies.study import DEFINITIONS, load_study

    study = load_study(DEFINITIONS / "21_servo.toml")
    seen = {}
    for case in study.cases:
        f = float(case.label.split(" Hz")[0])
        s = study.scenario(case)
        J_tot = servo_inertia(s)[0]
        k_p = J_tot * (2 * np.pi * f) ** 2
        assert s.drive.stiffness[0] == pytest.approx(k_p, rel=1e-5)
        assert s.drive.damping[0] == pytest.approx(2 * 0.7 * np.sqrt(k_p * J_tot), rel=1e-5)
        seen.setdefault(f, set()).add(s.drive.feedforward)
    assert min(seen) <= 5 and max(seen) >= 100 and all(v == {"none", "rigid", "ked2"} for v in seen.values())


def test_a_servo_sweep_records_the_servo_outputs_and_refuses_a_model_without_one(tmp_path):
    """A small servo study (exudyn-rigid and rigid, two bandwidths, two feedforwards): cases.csv
    gains servo_hz (the bandwidth the gains were made for), max_position, max_e_i, max_drive_tau_i;
    the rigid model is recorded as invalid with its reason; servo_errors.png is drawn."""
    from studies.report import write_study
    from studies.runner import run_study
    from studies.study import study_from_dict

    base = paper_case().with_values({"trajectory.duration": 0.3})
    cases = [{"label": f"{f} Hz, {ff}", "values": {**{k: v for k, v in servo_gains(base, f).items()
                                                     if k != "drive.rotor_inertia"}, "drive.feedforward": ff}}
             for f in (20.0, 40.0) for ff in ("none", "rigid")]
    study = study_from_dict({"name": "servo_demo", "models": ["exudyn-rigid", "rigid"],
                             "base": {"trajectory": {"duration": 0.3}, "drive": {"kind": "servo", "stiffness": 1.0}},
                             "sweep": {"case": cases}})
    records = run_study(study, tmp_path / "cache", jobs=1, progress=False)
    table = write_study(study, records, tmp_path / "out")
    rigid = table[table.model == "rigid"]
    assert set(rigid.status) == {"invalid"} and rigid.reason.str.contains("has no servo drive").all()
    ok = table[table.model == "exudyn-rigid"].set_index("case")
    assert set(ok.status) == {"ok"}
    assert ok.loc["20.0 Hz, none", "servo_hz"] == pytest.approx(20.0, rel=1e-9)
    assert ok.loc["40.0 Hz, rigid", "servo_hz"] == pytest.approx(40.0, rel=1e-9)
    # no feedforward: a lag falling as 1/k_p (k_p x 4 from 20 to 40 Hz); rigid feedforward on rigid links: none
    assert ok.loc["20.0 Hz, none", "max_e_1"] / ok.loc["40.0 Hz, none", "max_e_1"] == pytest.approx(4.0, rel=0.2)
    assert ok.loc["40.0 Hz, rigid", "max_e_1"] < 1e-3 * ok.loc["40.0 Hz, none", "max_e_1"]
    assert (tmp_path / "out" / "servo_errors.png").exists()


@pytest.mark.slow
def test_a_case_fed_forward_by_the_inverse_carries_no_relative_discrepancy(tmp_path):
    """Both models leave only the Newton inverse's residual there (resolved to its tolerance, which
    another CPU moves by 1 %): the case table leaves that case's peak_/l2_ discrepancies out, with
    the run's estimates of them (est_*), and keeps its max_position; a case with the rigid
    feedforward keeps both, the estimate beside the measured."""
    from studies.report import case_table
    from studies.runner import run_study
    from studies.servo_report import inverse_residual_only
    from studies.study import study_from_dict

    base = paper_case().with_values({"trajectory.duration": 0.8})
    gains = {k: v for k, v in servo_gains(base, 20.0).items() if k != "drive.rotor_inertia"}
    study = study_from_dict({"name": "servo_ff", "models": ["ked", "ked2"], "reference": "ked2",
                             "base": {"trajectory": {"duration": 0.8}, "drive": {"kind": "servo", "stiffness": 1.0}},
                             "sweep": {"case": [{"label": ff, "values": {**gains, "drive.feedforward": ff}}
                                                for ff in ("rigid", "ked2")]}})
    assert [inverse_residual_only(study.scenario(c)) for c in study.cases] == [False, True]
    table = case_table(study, run_study(study, tmp_path / "cache", jobs=1, progress=False)).set_index(["case", "model"])
    assert set(table.status) == {"ok"}
    assert table.loc[("rigid", "ked"), "peak_dx"] > 0 and table.loc[("ked2", "ked"), "max_position"] > 0
    assert np.isnan(table.loc[("ked2", "ked"), "peak_dx"]) and np.isnan(table.loc[("ked2", "ked"), "l2_dphi"])
    assert table.loc[("rigid", "ked"), "est_l2_dphi"] > 0 and table.loc[("rigid", "ked2"), "est_peak_tau1"] > 0
    assert np.isnan(table.loc[("ked2", "ked"), "est_l2_dphi"]) and np.isnan(table.loc[("ked2", "ked2"), "est_peak_dx"])
