"""A servo run's estimate of its own discrepancy (ked_method/servo_estimate.py): the prescribed
drive's perturbation-series estimate on the servo model, with the joint deviations e_1..e_3 as
channels, and the truncation part holding the servo's root rotation (ked_method/truncation.py).

Each check fails when its part is wrong: ked's estimate against the one built by hand from
independent ked and ked2 servo runs (the second-order part's sign, the series' tail, which order
is the run's); the truncation part against the full FE model (the servo's e held by the discarded
modes, not taken as one of them); the estimate against exudyn-ancf where the servo deviates by
0.09 rad; and that `run` writes estimate.csv and a sweep carries est_* for a servo case.
"""
from __future__ import annotations

import numpy as np
import pytest

import ked_method
from ked_method import truncation
from ked_method.layout import build_robot, modes_of
from ked_method.servo_estimate import servo_channels, servo_coarse_factor
from ked_method.servo_run import servo_run
from ked_method.simulation import simulate_motion
from ked_method.terms import terms_from_section
from planar_robot.discrepancy import ESTIMATE_FILE, read_estimate, relative_l2
from planar_robot.drive import SERVO_STEP_WARNING, servo_frequencies, servo_gains
from planar_robot.dynamics import simulate_rigid
from planar_robot.response import DEVIATIONS
from planar_robot.scenario import paper_case


def servo_case(bandwidth_hz: float, feedforward: str = "rigid", **values) -> object:
    """The paper case on servos of the given bandwidth (zeta 0.7, rotor 1e-4 kg m^2), h = 0.25 ms."""
    base = paper_case().with_values({"discretization.time_step": 2.5e-4, **values})
    return base.with_values({**servo_gains(base, bandwidth_hz, 0.7, 1e-4), "drive.feedforward": feedforward})


@pytest.mark.parametrize("order", [1, 2])
def test_a_servo_runs_estimate_is_finite_and_leaves_its_response_unchanged(order):
    """Every channel of the response gets a finite estimate, e_1..e_3 after tau3; the run's own
    response is the one without the estimate, bit for bit; the series converges (0 < rho < 1)."""
    s = servo_case(20.0, "none", **{"trajectory.duration": 0.4})
    plain, found = ked_method.simulate(s, order=order), ked_method.simulate(s, order=order, estimate=True)
    assert plain.estimate is None and np.array_equal(plain.columns, found.columns)
    e = found.estimate
    assert e.channels == ["dx", "dy", "dphi", "tau1", "tau2", "tau3", *DEVIATIONS, *plain.gauges]
    assert all(np.isfinite(v) and v > 0 for table in (e.peak, e.l2) for v in table.values())
    assert 0.0 < e.ratio < 1.0


def test_keds_servo_estimate_is_its_second_order_part():
    """ked's estimate is c1 against c1 + c2 / (1 - rho), c2 the second-order part: built here from
    an independent ked and ked2 servo run on the estimate's own step (Newmark, the full FE model:
    no truncation part), it is the estimate to 1e-6 in every channel; ked2's run on that step
    against the same sum is ked2's estimate there. c2's sign flipped, or the tail summed once
    (1 + rho), the L2 estimates move by more than 1e-3 of themselves."""
    s = servo_case(20.0, "none", **{"trajectory.duration": 0.4, "ked.modes_per_link": -1})
    k = servo_coarse_factor(s)
    assert k > 1
    found = ked_method.simulate(s, order=1, estimate=True).estimate
    coarse = s.with_values({"discretization.time_step": k * s.discretization.time_step, "ked.integrator": "newmark"})
    rigid = simulate_rigid(s)
    c1 = servo_channels(ked_method.simulate(coarse, order=1), rigid)
    c12 = servo_channels(ked_method.simulate(coarse, order=2), rigid)
    rho = found.ratio
    assert 0.01 < rho < 1.0
    tail = 1.0 / (1.0 - rho)
    for c in found.channels:
        c2 = c12[c] - c1[c]
        assert found.l2[c] == pytest.approx(relative_l2(c1[c], c1[c] + tail * c2), rel=1e-6), c
        for wrong in (c1[c] - tail * c2, c1[c] + (1 + rho) * c2):
            assert abs(relative_l2(c1[c], wrong) / found.l2[c] - 1) > 1e-3, c
    # ked2 at that step: its own estimate reads its two passes (the same series' sum)
    ked2 = ked_method.simulate(coarse, order=2, estimate=True).estimate
    assert ked2.ratio == pytest.approx(rho, rel=1e-9)
    for c in found.channels:
        c2 = c12[c] - c1[c]
        assert ked2.l2[c] == pytest.approx(relative_l2(c12[c], c1[c] + tail * c2), rel=1e-6), c


def test_keds_estimate_step_resolves_the_servo():
    """ked's estimate runs on k h with omega k h within the run's own step check (1 % on the servo's
    frequency): a 20 Hz servo takes k = 4 at 0.25 ms, a 100 Hz one only what keeps omega k h <= 0.35."""
    for bandwidth, expected in ((20.0, 4), (100.0, 2)):
        s = servo_case(bandwidth)
        k = servo_coarse_factor(s)
        assert k == expected
        assert servo_frequencies(s).max() * k * s.discretization.time_step <= SERVO_STEP_WARNING
    assert servo_coarse_factor(servo_case(20.0).with_values({"discretization.output_step": 7.5e-4,
                                                                   "exudyn.time_step": 2.5e-4})) == 3


def test_the_servo_truncation_holds_the_root_rotation():
    """ked2 on 30 Hz servos with 2 modes against the full FE model: the active links' gauge strains
    differ by about 0.02 % (L2); the truncation part predicts that within 15 % and, added to the
    run, leaves under a fifth of it. Taken as a discarded coordinate instead of held (the
    boundary alone), the servo's e would move those strains by orders of magnitude more. The
    servo's moment, of e, gets nothing."""
    s = servo_case(30.0, **{"trajectory.duration": 0.5})
    rigid = simulate_rigid(s)
    terms = terms_from_section(s.ked)
    motion, run = servo_run(s)
    sol = simulate_motion(s, motion, terms, order=2, servo=run, with_first=True)
    model = build_robot(s, terms, modes_of(s), run.gains)
    idx = np.rint(s.output_times() / (motion.t[1] - motion.t[0])).astype(int)
    reduced = servo_channels(ked_method.simulate(s, order=2), rigid)
    full = servo_channels(ked_method.simulate(s.with_values({"ked.modes_per_link": -1}), order=2), rigid)
    d = truncation.truncation_channels(s, model, motion, sol.X1, sol.X, idx)
    assert all(not np.any(d[c]) for c in ("dx", "dy", "dphi", "tau1", "tau2", "tau3"))
    active = [f"eps_{i}_1" for i in (1, 2, 3)]
    for c in active:
        measured = relative_l2(reduced[c], full[c])
        assert measured > 1e-4
        assert relative_l2(reduced[c], reduced[c] + d[c]) == pytest.approx(measured, rel=0.15)
        assert relative_l2(reduced[c] + d[c], full[c]) < 0.2 * measured
    lm = next(lm for lm in model.links if lm.active)
    assert truncation.held_coordinates(model, lm) == lm.n_boundary + 1
    held = truncation.held_coordinates
    try:  # e among the discarded coordinates: its quasi-static "response" swamps the strains
        truncation.held_coordinates = lambda model, lm: lm.n_boundary
        wrong = truncation.truncation_channels(s, model, motion, sol.X1, sol.X, idx)
    finally:
        truncation.held_coordinates = held
    for c in active:
        assert relative_l2(reduced[c], reduced[c] + wrong[c]) > 10 * relative_l2(reduced[c], full[c])


@pytest.mark.slow
def test_ked2s_estimate_sees_its_large_deviation_discrepancy():
    """10 Hz servos without feedforward: the joints deviate by 0.09 rad and ked2's dphi is 4.9 % (L2)
    off exudyn-ancf (21_servo); ked2's estimate says so, within the criterion of issue 29 (1/2 to 3
    times the measured), as it does at 100 Hz with the rigid feedforward (0.5 %), and above the
    run's 2 % warning only in the first. Measured: 4.81 % against 4.94 %, 0.42 % against 0.39 %."""
    from studies.metrics import discrepancies
    from studies.models import run_model

    for bandwidth, feedforward, warns in ((10.0, "none", True), (100.0, "rigid", False)):
        s = servo_case(bandwidth, feedforward)
        ked2, reference = run_model("ked2", s), run_model("exudyn-ancf", s)
        measured = discrepancies(ked2, reference, simulate_rigid(s))["l2_dphi"]
        assert measured > 0.003
        assert 0.5 <= ked2.estimate.l2["dphi"] / measured <= 3.0, (ked2.estimate.l2["dphi"], measured)
        assert (ked2.estimate.l2["dphi"] > 0.02) == warns


def test_flex3rrr_run_of_a_servo_scenario_writes_its_estimate(tmp_path):
    """`run` of a ked servo scenario writes estimate.csv beside response.csv, e_1..e_3 among its
    channels, as the run's own estimate gives it (to the file's 10 digits)."""
    from studies.cli import main

    (tmp_path / "servo.toml").write_text('[trajectory]\nduration = 0.3\n[discretization]\ntime_step = 2.5e-4\n'
                                         '[drive]\nkind = "servo"\nstiffness = 30.0\ndamping = 0.3\n'
                                         'rotor_inertia = 1e-4\nfeedforward = "rigid"\n')
    assert main(["run", str(tmp_path / "servo.toml"), "--model", "ked", "--out", str(tmp_path / "out")]) == 0
    written = read_estimate(tmp_path / "out" / ESTIMATE_FILE)
    from planar_robot.scenario import load_scenario

    own = ked_method.simulate(load_scenario(tmp_path / "servo.toml"), order=1, estimate=True).estimate
    assert written.channels == own.channels and set(DEVIATIONS) <= set(written.channels)
    for c in own.channels:
        assert written.l2[c] == pytest.approx(own.l2[c], rel=1e-9)


def test_the_estimate_study_takes_the_servo_cases_with_a_relative_discrepancy():
    """The standard estimate study (20_estimate.toml) takes the servo study's cases but those fed
    forward by ked2's inverse, whose relative discrepancies measure no model error
    (`inverse_residual_only`): 10 of its 15, every one a servo drive."""
    from studies.estimate_study import study_cases
    from studies.servo_report import inverse_residual_only
    from studies.study import DEFINITIONS, load_study

    servo = load_study(DEFINITIONS / "21_servo.toml")
    cases = [(label, s) for source, label, s in study_cases(load_study(DEFINITIONS / "20_estimate.toml"))
             if source == servo.name]
    assert len(servo.cases) == 15
    assert sorted(label for label, _ in cases) == sorted(c.label for c in servo.cases
                                                         if not inverse_residual_only(servo.scenario(c)))
    assert len(cases) == 10 and all(s.drive.servo and s.drive.feedforward != "ked2" for _, s in cases)


@pytest.mark.slow
def test_keds_estimate_on_servo_sliders_is_its_discrepancy():
    """The 3-PRR on 30 Hz servo sliders without feedforward (e_i along the rails, after z): ked's
    estimate of its discrepancy against exudyn-ancf in the platform errors and the slider forces
    lies within 0.8-1.25 of the measured (measured 0.97-1.02: dphi 0.563 % against 0.564 %)."""
    import reference_exudyn
    from studies.metrics import discrepancies
    from test_ked_servo import prr_servo

    s = prr_servo(30.0)
    ked = ked_method.simulate(s, order=1, estimate=True)
    measured = discrepancies(ked, reference_exudyn.simulate(s, links="ancf"), simulate_rigid(s))
    for c in ("dx", "dy", "dphi", "tau1", "tau2", "tau3"):
        assert measured[f"l2_{c}"] > 1e-4
        assert 0.8 <= ked.estimate.l2[c] / measured[f"l2_{c}"] <= 1.25, (c, ked.estimate.l2[c], measured[f"l2_{c}"])
