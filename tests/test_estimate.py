"""A KED run's estimate of its own discrepancy (ked_method/estimate.py, SPEC section 14) and the
links' stress against their yield strength (planar_robot/stress.py)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ked_method
from ked_method.estimate import estimate, series_ratio
from ked_method.layout import build_robot, modes_of
from ked_method.simulation import elastic_bounds, integrate
from ked_method.terms import SECOND_ORDER_TERMS, terms_from_section
from planar_robot.discrepancy import ESTIMATE_FILE, peak, read_estimate, relative_l2
from planar_robot.dynamics import simulate_rigid
from planar_robot.kinematics import commanded_motion
from planar_robot.scenario import ScenarioError, paper_case, scenario_from_dict
from planar_robot.stress import peak_stress, peak_stresses, warn_yield
from studies.cli import main
from planar_robot.discrepancy import Estimate
from planar_robot.response import Response
from studies.estimate_study import (APPLIES_ABOVE, CHANNELS, RATIO_RANGE, RESOLVED_BY, comparison_rows,
                                    reference_spread, spread_scenario, study_cases)
from studies.study import StudyError, study_from_dict
from studies.metrics import discrepancies
from studies.models import run_model
from studies.runner import Task, case_content, code_version, run_task

from legs_toml import example  # tests/ helper


def test_ked_response_is_unchanged_by_its_estimate():
    """ked runs the second pass for its estimate: its own response stays the first pass's, bit for bit."""
    s = paper_case()
    for order in (1, 2):
        plain, with_estimate = ked_method.simulate(s, order=order), ked_method.simulate(s, order=order, estimate=True)
        assert plain.estimate is None and with_estimate.estimate is not None
        assert np.array_equal(plain.columns, with_estimate.columns)
        assert with_estimate.estimate.channels == ["dx", "dy", "dphi", "tau1", "tau2", "tau3", *plain.gauges]


def test_estimate_is_the_discrepancy_against_the_series_summed():
    """c_ref ~ c1 + c2 / (1 - rho) (each order rho times the last, summed): ked's estimate is c1's
    discrepancy against it, ked2's c1 + c2's. Summed to the next term only, (1 + rho) c2, ked2's
    would be 1 - rho of this; with the tail's sign flipped, (1 + rho)^-1."""
    t = np.linspace(0, 1, 201)
    c1, c2, rho = {"a": np.sin(7 * t)}, {"a": 0.1 * np.sin(7 * t)}, 0.3
    ref = 1 + 0.1 / (1 - rho)
    ked, ked2 = estimate(1, c1, c2, rho), estimate(2, c1, c2, rho)
    assert ked.l2["a"] == pytest.approx(0.1 / (1 - rho) / ref, rel=1e-12)
    assert ked2.l2["a"] == pytest.approx(0.1 * rho / (1 - rho) / ref, rel=1e-12)
    assert ked2.peak["a"] == pytest.approx(0.1 * rho / (1 - rho) / ref, rel=1e-12)
    assert estimate(2, c1, c2, 0.0).l2["a"] == 0.0


def test_a_series_that_does_not_converge_estimates_the_whole_signal():
    """rho >= 1: no sum bounds the next terms; every channel's estimate is 100 % (finite, above the
    warning's 2 %), not the sum of a diverging series."""
    t = np.linspace(0, 1, 201)
    c1, c2 = {"a": np.sin(7 * t), "b": np.cos(3 * t)}, {"a": 0.1 * np.sin(7 * t), "b": 0.2 * np.cos(3 * t)}
    for rho in (1.0, 1.7):
        found = estimate(2, c1, c2, rho)
        assert found.l2 == {"a": 1.0, "b": 1.0} and found.peak == {"a": 1.0, "b": 1.0}
    assert estimate(2, c1, c2, 0.99).l2["a"] < 1.0


def _passes(scenario):
    terms = terms_from_section(scenario.ked)
    model = build_robot(scenario, terms, modes_of(scenario))
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t, None)
    second = np.array([getattr(terms, n) for n in SECOND_ORDER_TERMS])
    X, _, X1 = integrate(model, motion, t[1] - t[0], elastic_bounds(scenario, model), second)
    return model, motion, X1, X


def test_series_ratio_is_the_polarised_bilinear_forcing():
    """rho's numerator 2 B(Q1, Q2) + C(Q1) is affine in Q2 (the polarisation f(Q1+Q2) - f(Q1) - f(Q2)
    of a quadratic forcing, plus the quartic membrane term of Q1 alone): rho^2 along Q2 -> s Q2 is
    a quadratic in s exactly, its third difference zero; f(Q1+Q2) - f(Q1) alone (2 B(Q1, Q2) +
    B(Q2, Q2)) would make it quartic."""
    model, motion, X1, X = _passes(paper_case().with_values({"trajectory.frequency": 3.0}))
    rho = series_ratio(model, motion, X1, X)
    assert 0.01 < rho < 1.0
    r2 = [series_ratio(model, motion, X1, X1 + s * (X - X1)) ** 2 for s in (0, 1, 2, 3)]
    assert r2[1] == pytest.approx(rho**2, rel=1e-12)
    assert abs(r2[3] - 3 * r2[2] + 3 * r2[1] - r2[0]) < 1e-9 * max(r2)
    assert r2[2] - 2 * r2[1] + r2[0] > 0   # 2 ||2 B(Q1, Q2)||^2 / ||B(Q1, Q1)||^2


def test_series_ratio_is_taken_on_the_default_reduced_basis():
    """A run on the full FE model takes rho on the default 2-mode basis (`basis_ratio`): its own
    full-model forcing's mass-weighted norm is not converged in the mesh (paper case, 3 Hz: 0.28
    at 4 elements per link, 0.37 at 8, against the reduced basis's 0.092 at both). Fails if the
    full model's own rho is taken (more than twice the reduced one here)."""
    base = paper_case().with_values({"trajectory.frequency": 3.0})
    reduced = ked_method.simulate(base, order=2, estimate=True).estimate.ratio
    full_scenario = base.with_values({"ked.modes_per_link": -1})
    full = ked_method.simulate(full_scenario, order=2, estimate=True).estimate
    own = series_ratio(*_passes(full_scenario))
    assert own > 2 * reduced  # the full model's own rho: what the default basis replaces
    assert full.ratio == pytest.approx(reduced, rel=0.02)
    assert ked_method.simulate(full_scenario, order=1, estimate=True).estimate.ratio == pytest.approx(reduced, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("frequency", [2.5, 3.0])
def test_estimate_lies_within_the_criterion_of_the_measured_discrepancy(frequency):
    """The criterion of issue 29 on a cheap subset of the speed study: wherever ked's or ked2's
    discrepancy against exudyn-ancf exceeds 0.3 %, 1/2 <= estimate / measured <= 3 (every channel,
    both measures)."""
    s = paper_case().with_values({"trajectory.frequency": frequency})
    reference, rigid = run_model("exudyn-ancf", s), simulate_rigid(s)
    checked = 0
    for model in ("ked", "ked2"):
        response = run_model(model, s)
        rows = comparison_rows("speed", str(frequency), model, discrepancies(response, reference, rigid),
                               response.estimate)
        applies = [r for r in rows if r["applies"]]
        checked += len(applies)
        outside = [(r["model"], r["channel"], r["measure"], r["measured"], r["estimate"]) for r in applies
                   if not RATIO_RANGE[0] <= r["ratio"] <= RATIO_RANGE[1]]
        assert not outside, outside
        assert all(r["measured"] > APPLIES_ABOVE for r in applies)
    assert checked >= 14  # ked's twelve and some of ked2's: the criterion is exercised


@pytest.mark.slow
def test_estimate_holds_on_the_vertical_rail_robot():
    """The held-out robot (studies/robots/mixed_vertical.toml: a PRR leg on a vertical rail) at
    2.75 Hz, where ked2 is 1.7-5.8 % off exudyn-ancf in L2: every row above 0.3 % in the criterion.
    Summed to the next term only (rho 0.17), ked2's dphi peak estimate falls to 0.47 of the measured
    (below half; its L2 estimates to 0.52-0.62)."""
    from planar_robot.scenario import load_scenario

    s = load_scenario(Path(__file__).resolve().parent.parent / "studies/robots/mixed_vertical.toml")
    s = s.with_values({"trajectory.frequency": 2.75})
    reference, rigid = run_model("exudyn-ancf", s), simulate_rigid(s)
    checked = 0
    for model in ("ked", "ked2"):
        response = run_model(model, s)
        rows = comparison_rows("robots", "mixed_vertical", model, discrepancies(response, reference, rigid),
                               response.estimate)
        applies = [r for r in rows if r["applies"]]
        checked += len(applies)
        assert [(r["channel"], r["measure"], r["ratio"]) for r in applies if not r["holds"]] == [], model
    assert checked == 24


def test_run_writes_estimate_csv_and_warns_above_two_percent(tmp_path, capsys):
    scenario = tmp_path / "fast.toml"
    scenario.write_text("[trajectory]\nfrequency = 3.0\n")
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--model", "ked", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "estimates its own discrepancy" in err and "above 2 %" in err
    found = read_estimate(out / ESTIMATE_FILE)
    header = (out / "response.csv").read_text().splitlines()[0].split(",")
    assert found.channels == header[1:]   # every channel of the response: platform, moments, gauges
    assert max(found.l2.values()) > 0.02
    # a slow run of ked2 on the full FE model is well within 2 %: no warning (with 2 modes per link
    # its passive links' mid-span strain is 3.5 % off the full model's, which its estimate sees:
    # tests/test_truncation.py); a rigid run leaves no other run's estimate behind
    slow = tmp_path / "slow.toml"
    slow.write_text("[trajectory]\nfrequency = 1.0\n[ked]\nmodes_per_link = -1\n")
    assert main(["run", str(slow), "--model", "ked2", "--out", str(out)]) == 0
    assert "estimates" not in capsys.readouterr().err
    assert main(["run", str(slow), "--model", "rigid", "--out", str(out)]) == 0
    assert not (out / ESTIMATE_FILE).exists()


def test_the_sweep_cache_keeps_the_estimate_with_its_response(tmp_path, capsys):
    s = paper_case()
    task = Task(0, "paper", "ked", s, case_content(s.to_dict(), "ked", code_version("ked")))
    first = run_task(task, str(tmp_path))
    fresh = first.response().estimate
    again = run_task(task, str(tmp_path))
    assert again.cached and again.response().estimate == fresh
    meta = json.loads((tmp_path / task.key / "meta.json").read_text())
    assert "estimate_digest" in meta
    path = tmp_path / task.key / ESTIMATE_FILE
    path.write_text(path.read_text().replace("dx,", "dx,9"))   # another answer in the entry
    redone = run_task(task, str(tmp_path))
    assert not redone.cached and "damaged cache entry" in capsys.readouterr().err
    assert redone.response().estimate == fresh


def test_measures_as_defined_once():
    assert peak(np.array([1.0, -2.0]), np.array([0.0, 4.0])) == 0.5
    assert relative_l2(np.array([3.0, 4.0]), np.array([0.0, 0.0])) != relative_l2(np.array([3.0]), np.array([1.0]))


# --- stress against the yield strength --------------------------------------------------------------

def test_yield_strength_is_checked():
    with pytest.raises(ScenarioError, match="links.yield_strength"):
        scenario_from_dict({"links": {"yield_strength": -1.0}})
    assert scenario_from_dict({}).robot.legs[0].links[0].yield_strength is None
    raw = example("3rrr_paper")
    raw["robot"]["legs"][0]["yield_strengths"] = [2e8]
    with pytest.raises(ScenarioError, match="leg 1.*yield_strengths.*2 entries"):
        scenario_from_dict(raw)
    raw["robot"]["legs"][0]["yield_strengths"] = [2e8, 3e8]
    raw["links"] = {"yield_strength": 1e8}
    legs = scenario_from_dict(raw).robot.legs
    assert [x.yield_strength for x in legs[0].links] == [2e8, 3e8] and legs[1].links[1].yield_strength == 1e8


def test_root_and_mid_span_stress_agree_with_the_link_as_a_beam():
    """At low speed the active link is a beam clamped at the motor and pinned at the elbow, its
    bending moment linear from the root to zero at the elbow: the mid-span stress (E eps of the gauge)
    is half the root's (|tau| h / 2I), with the same sign convention. Fails if either formula is off
    by a factor or a sign."""
    s = paper_case().with_values({"trajectory.frequency": 0.5})
    r = run_model("ked", s)
    for leg in (1, 2, 3):
        section = s.robot.legs[leg - 1].links[0]
        mid = section.youngs_modulus * r.gauges[f"eps_{leg}_1"]
        root = r.tau[:, leg - 1] * (section.height / 2) / section.second_moment
        k = np.argmax(np.abs(root))
        assert mid[k] / root[k] == pytest.approx(0.5, abs=0.02)
    found = {(x.leg, x.link, x.where): x for x in peak_stresses(s, r)}
    assert found[(1, 1, "root")].stress == pytest.approx(np.max(np.abs(r.tau[:, 0])) * 6 / (0.003 * 0.003**2))
    assert peak_stress(s, r) == max(x.stress for x in found.values())


def test_flexible_models_warn_beyond_the_yield_strength(capsys):
    s = paper_case()
    r = run_model("ked", s)
    top = peak_stress(s, r)
    capsys.readouterr()
    below = s.with_values({"links.yield_strength": 0.9 * top})
    run_model("ked", below)
    err = capsys.readouterr().err
    assert "exceeds its yield strength" in err and "leg " in err and "MPa" in err and "t = " in err
    assert warn_yield(s.with_values({"links.yield_strength": 1.1 * top}), r, "ked") == []
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_a_sweep_carries_the_estimates_in_cases_csv(tmp_path):
    """cases.csv: est_peak_<c>, est_l2_<c> (fractions) of the KED rows, the run's own estimate; the
    summary shows them beside the measured discrepancy."""
    import pandas as pd

    from planar_robot.result_files import column_resolution
    from studies.api import run_study

    study = {"name": "tiny", "models": ["ked2", "exudyn-ancf"], "reference": "exudyn-ancf",
             "sweep": {"grid": {"trajectory.frequency": [2.5]}}}
    table = run_study(study, out=tmp_path / "out", cache=tmp_path / "cache", jobs=1).set_index("model")
    expected = run_model("ked2", paper_case()).estimate
    # cases.csv holds the committed results' precision: within one resolution of its column
    for column, value in (("est_l2_dphi", expected.l2["dphi"]), ("est_peak_tau3", expected.peak["tau3"])):
        assert table.loc["ked2", column] == pytest.approx(value, abs=column_resolution(table[column].to_numpy()))
    assert pd.isna(table.loc["exudyn-ancf", "est_l2_dphi"])
    header = (tmp_path / "out" / "tiny" / "summary.md").read_text()
    assert "| l2_dphi | est_l2_dphi |" in header


def _estimate_of(values: float) -> Estimate:
    return Estimate({c: values for c in CHANNELS}, {c: values for c in CHANNELS})


def test_the_criterion_leaves_out_what_the_reference_does_not_resolve():
    """A measured discrepancy within twice the reference's spread is unresolved: the criterion does
    not apply there (a 10 % discrepancy against a reference that moves by 6 % when refined); one
    above it is checked as before, and without a spread every row above 0.3 % is."""
    measured = {f"{k}_{c}": 0.10 for c in CHANNELS for k in ("peak", "l2")}
    far_off = _estimate_of(0.001)  # a hundredth of the measured: outside the range
    for spread, resolved in ((0.06, False), (0.04, True), (None, True)):
        rows = comparison_rows("s", "c", "ked2", measured, far_off,
                               None if spread is None else dict.fromkeys(measured, spread))
        assert all(r["resolved"] is resolved and r["applies"] is resolved for r in rows)
        assert all(r["holds"] is not resolved for r in rows)
    assert RESOLVED_BY * 0.04 < 0.10 < RESOLVED_BY * 0.06


def test_the_reference_spread_is_its_largest_variant_discrepancy():
    """spread per channel and measure: the largest discrepancy of the variants against the
    reference (not the smallest, not the reference against itself)."""
    reference = simulate_rigid(paper_case())
    t, tau = reference.t, reference.tau
    errors = np.zeros((len(t), 3))
    base = Response.from_errors(t, errors + 1e-4 * np.sin(t)[:, None], tau)
    near = Response.from_errors(t, errors + 1.01e-4 * np.sin(t)[:, None], tau)
    far = Response.from_errors(t, errors + 1.2e-4 * np.sin(t)[:, None], tau)
    rigid = Response.from_errors(t, errors, tau)
    spread = reference_spread(base, [near, far], rigid)
    assert spread["l2_dx"] == pytest.approx(0.2, rel=1e-9) and spread["peak_dphi"] == pytest.approx(0.2, rel=1e-9)
    assert reference_spread(base, [], rigid) == {}


def test_spread_variants_and_the_speed_map(tmp_path):
    """The refinement variant doubles the case's elements per link and halves its step (of the
    case, not the default's); the speed map runs each robot at each frequency, and refuses one list without the other."""
    s = paper_case()
    refine = {"discretization.elements_per_link": "x2", "exudyn.time_step": "/2"}
    refined = spread_scenario(s, refine)
    assert (refined.discretization.elements_per_link, refined.exudyn.time_step) == (8, 5e-4)
    fine = spread_scenario(s.with_values({"discretization.elements_per_link": 8, "exudyn.time_step": 2e-4}), refine)
    assert (fine.discretization.elements_per_link, fine.exudyn.time_step) == (16, 1e-4)
    robot = tmp_path / "paper.toml"
    robot.write_text("")
    study = study_from_dict({"name": "e", "kind": "estimate", "models": ["ked", "exudyn-ancf"],
                             "reference": "exudyn-ancf",
                             "options": {"map_robots": ["paper.toml"], "map_frequencies": [1.5, 2.75]}},
                            folder=tmp_path)
    cases = study_cases(study)
    assert [(src, label) for src, label, _ in cases] == [("speed map", "paper 1.5 Hz"), ("speed map", "paper 2.75 Hz")]
    assert [c.trajectory.frequency for *_, c in cases] == [1.5, 2.75]
    lone = study_from_dict({"name": "e", "kind": "estimate", "models": ["ked", "exudyn-ancf"],
                            "reference": "exudyn-ancf", "options": {"map_robots": ["paper.toml"]}}, folder=tmp_path)
    with pytest.raises(StudyError, match="map_frequencies"):
        study_cases(lone)


def test_mass_diagonal_is_the_system_mass_matrix_diagonal():
    """`assembly.mass_diagonal` (the estimate's mass weights) is the diagonal of
    `system_equations`' M at the same instants (paper case and the mixed robot), to the last bits."""
    from ked_method.assembly import mass_diagonal, system_equations
    from planar_robot.scenario import load_scenario

    for s in (paper_case(), load_scenario(Path(__file__).parents[1] / "studies" / "robots" / "mixed.toml")):
        model = build_robot(s, terms_from_section(s.ked), modes_of(s))
        motion = commanded_motion(s, s.integration_times(), None)
        idx = np.array([0, 400, 1100])
        M = system_equations(model, motion, idx)[0]
        assert np.allclose(mass_diagonal(model, motion, idx), np.einsum("nii->ni", M), rtol=1e-13, atol=0)


@pytest.mark.parametrize("robot", ["paper", "3rrr_rigid_passive", "mixed"])
def test_the_estimate_reads_the_runs_own_joint_forces(robot):
    """The run's rigid joint forces (`KedSolution.forces`, the loop's N0) taken again, at the
    estimate's instants, give rho and the truncation part the bits of the forces computed there
    (joint_forces is pointwise in time); forces of another motion (the run's, shifted by one
    instant) would move them."""
    from ked_method.axial_force import rigid_joint_forces
    from ked_method.simulation import simulate_motion
    from ked_method.truncation import truncation_channels
    from planar_robot.scenario import load_scenario

    root = Path(__file__).resolve().parents[1]
    s = paper_case() if robot == "paper" else load_scenario(root / "studies" / "robots" / f"{robot}.toml")
    s = s.with_values({"trajectory.frequency": 3.0})
    model = build_robot(s, terms_from_section(s.ked), modes_of(s))
    motion = commanded_motion(s, s.integration_times(), None)
    sol = simulate_motion(s, motion, order=2, with_first=True)
    F, G = rigid_joint_forces(model, motion)
    assert np.array_equal(sol.forces[0], F) and np.array_equal(sol.forces[1], G)
    rho = series_ratio(model, motion, sol.X1, sol.X)
    assert series_ratio(model, motion, sol.X1, sol.X, sol.forces) == rho
    idx = np.arange(0, len(motion.t), 3)
    alone = truncation_channels(s, model, motion, sol.X1, sol.X, idx)
    reused = truncation_channels(s, model, motion, sol.X1, sol.X, idx, sol.forces)
    assert alone.keys() == reused.keys() and all(np.array_equal(alone[c], reused[c]) for c in alone)
    shifted = tuple(np.roll(f, 1, axis=0) for f in sol.forces)
    assert series_ratio(model, motion, sol.X1, sol.X, shifted) != rho
    moved = truncation_channels(s, model, motion, sol.X1, sol.X, idx, shifted)
    assert any(not np.array_equal(alone[c], moved[c]) for c in ("tau1", *[c for c in alone if c.startswith("w_")]))
