"""A KED run's estimate of its own discrepancy (ked_method/estimate.py, SPEC section 14) and the
links' stress against their yield strength (planar_robot/stress.py)."""
from __future__ import annotations

import json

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
from studies.estimate_study import APPLIES_ABOVE, RATIO_RANGE, comparison_rows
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


def test_estimate_is_the_discrepancy_against_the_series_summed_to_the_next_term():
    """c_ref ~ c1 + (1 + rho) c2: ked's estimate is c1's discrepancy against it, ked2's c1 + c2's."""
    t = np.linspace(0, 1, 201)
    c1, c2, rho = {"a": np.sin(7 * t)}, {"a": 0.1 * np.sin(7 * t)}, 0.3
    ref = 1 + 0.1 * (1 + rho)
    ked, ked2 = estimate(1, c1, c2, rho), estimate(2, c1, c2, rho)
    assert ked.l2["a"] == pytest.approx(0.1 * (1 + rho) / ref, rel=1e-12)
    assert ked2.l2["a"] == pytest.approx(0.1 * rho / ref, rel=1e-12)
    assert ked2.peak["a"] == pytest.approx(0.1 * rho / ref, rel=1e-12)
    assert estimate(2, c1, c2, 0.0).l2["a"] == 0.0


def _passes(scenario):
    terms = terms_from_section(scenario.ked)
    model = build_robot(scenario, terms, modes_of(scenario))
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t, None)
    second = np.array([getattr(terms, n) for n in SECOND_ORDER_TERMS])
    X, _, X1 = integrate(model, motion, t[1] - t[0], elastic_bounds(scenario, model), second)
    return model, motion, X1, X


def test_series_ratio_is_the_polarised_bilinear_forcing():
    """rho's numerator 2 B(Q1, Q2) is linear in Q2 (the polarisation f(Q1+Q2) - f(Q1) - f(Q2) of a
    quadratic forcing): doubling Q2 doubles rho exactly; f(Q1+Q2) - f(Q1) alone would not."""
    model, motion, X1, X = _passes(paper_case().with_values({"trajectory.frequency": 3.0}))
    rho = series_ratio(model, motion, X1, X)
    assert 0.01 < rho < 1.0
    assert series_ratio(model, motion, X1, X1 + 2 * (X - X1)) == pytest.approx(2 * rho, rel=1e-9)
    assert series_ratio(model, motion, X1, X1) == 0.0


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
    # a slow run of ked2 is well within 2 %: no warning; a rigid run leaves no other run's estimate behind
    slow = tmp_path / "slow.toml"
    slow.write_text("[trajectory]\nfrequency = 1.0\n")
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
