"""The optimiser at its bounds and in its Pareto sweep (`studies.optimize`), on cheap problems whose
answer is known without the optimiser:

- started at the upper bounds, it reaches the closed-form optimum of a frequency limit (its
  finite differences step back from an upper bound);
- at an optimum on an upper bound (the stiffest material allowed, which costs no mass), the KKT
  check finds that bound active with the multiplier the closed form gives, and no residual;
- each Pareto point holds its epsilon constraint as an upper limit, active where it binds.

(tests/test_optimize.py holds the closed-form optimum from the base start, the committed studies and
the refused study files.)"""
from __future__ import annotations

import numpy as np
import pytest

from planar_robot.scenario import scenario_from_dict
from studies.models import natural_frequencies
from studies.optimize import optimize
from studies.study import study_from_dict
from test_optimize import LINK_MASS_ONLY, frequency_study  # tests/ module: the closed-form problem

F_MIN = 30.0


def frequency_slope(h0: float = 0.004) -> float:
    """c in f1 = c h (Hz/m) for the link-mass-only robot, from one run at another section."""
    return natural_frequencies("ked", scenario_from_dict({**LINK_MASS_ONLY, "links": {"height": h0}}), 0.0, 1)[0] / h0


@pytest.mark.slow
def test_started_at_the_upper_bounds_the_optimiser_reaches_the_closed_form_optimum(tmp_path):
    """min rho w h L s.t. f1 >= f_min from w, h at their upper bounds (the heaviest design): the
    gradient there needs steps back into the box (a step forward is clipped to the bound and sees
    no change, so the optimiser would stop where it started, 3 times the optimal mass). It ends at
    w on its lower bound and h = f_min / c, as from the base start."""
    study = study_from_dict({**frequency_study(F_MIN), "optimize": {
        **frequency_study(F_MIN)["optimize"], "start": {"links.width": 0.004, "links.height": 0.006}}})
    outcome, _ = optimize(study, cache=tmp_path, jobs=1, progress=False)
    s = outcome.optimum
    assert s.converged
    assert s.values["links.width"] == pytest.approx(0.002, rel=1e-9)
    assert s.values["links.height"] == pytest.approx(F_MIN / frequency_slope(), rel=2e-4)
    assert s.measures["f1"] == pytest.approx(F_MIN, rel=1e-5)


def test_the_kkt_check_at_an_optimum_on_an_upper_bound(tmp_path):
    """min rho w h L s.t. f1 >= f_min over h and Young's modulus E in [1e11, 2.1e11] Pa: f1 = c h
    sqrt(E / E0) exactly (every stiffness, shear's too, is proportional to E; the masses do not
    depend on it), so the optimum takes the stiffest material, E on its upper bound E0 (it costs
    no mass), and h = f_min / c. From E in mid-range. In the scaled variables u (f = mass / its
    start value, g = f1 / f_min - 1) the KKT conditions there read
        grad f = lambda grad g - mu e_E   (an upper bound's column is -e_E),
    with lambda = m* / m0 from the h component and mu = lambda dg/du_E = lambda (dE) / (2 E0), dE
    the range of E; the residual is zero."""
    E0, E_low = 2.1e11, 1.0e11
    raw = {"name": "stiffest_material", "kind": "optimize", "model": "ked", "verify": "ked2", "base": LINK_MASS_ONLY,
           "optimize": {"objective": "moving_mass", "margin": 0.0,
                        "variables": {"links.height": [0.002, 0.006], "links.youngs_modulus": [E_low, E0]},
                        "start": {"links.height": 0.005, "links.youngs_modulus": 1.5e11},
                        "constraints": {"f1": {"min": F_MIN}}}}
    outcome, evaluator = optimize(study_from_dict(raw), cache=tmp_path, jobs=1, progress=False)
    s = outcome.optimum
    assert s.converged
    assert s.values["links.youngs_modulus"] == pytest.approx(E0, rel=1e-9)
    assert s.values["links.height"] == pytest.approx(F_MIN / frequency_slope(), rel=2e-4)
    upper = f"links.youngs_modulus = {E0:g} (upper bound)"
    assert s.kkt["active"] == ["f1 >= 30", upper]
    start_mass = evaluator.history[0]["moving_mass"]
    lam = s.measures["moving_mass"] / start_mass
    assert s.kkt["multipliers"] == pytest.approx([lam, lam * (E0 - E_low) / (2 * E0)], rel=1e-3)
    assert s.kkt["residual"] < 1e-6


@pytest.mark.slow
def test_a_pareto_point_holds_its_measure_below_the_limit(tmp_path):
    """min moving mass over the links' height, with the platform's peak position error held below
    each limit (the epsilon-constraint sweep): the lightest links (h on its lower bound) have the
    largest error, which falls as h grows, so a limit below that error binds. Each point's error
    is at its limit (within the optimiser's tolerance), never above it, and costs mass; the
    verification checks it as an upper limit too."""
    from studies.models import run_model

    base, lower = {"trajectory": {"duration": 0.6}}, 0.002
    lightest = run_model("ked", scenario_from_dict({**base, "links": {"height": lower}}))
    error = np.hypot(lightest.dx, lightest.dy).max()  # the peak position error of the lightest links
    limits = [0.5 * error, 0.25 * error]
    study = study_from_dict({
        "name": "pareto", "kind": "optimize", "model": "ked", "verify": "ked2", "base": base,
        "optimize": {"objective": "moving_mass", "margin": 0.0, "variables": {"links.height": [lower, 0.006]},
                     "start": {"links.height": 0.004},
                     "pareto": {"measure": "peak_position", "limits": limits}}})
    outcome, _ = optimize(study, cache=tmp_path, jobs=1, progress=False)
    assert outcome.optimum.values["links.height"] == pytest.approx(lower, rel=1e-9)
    masses = [outcome.optimum.measures["moving_mass"]]
    for limit, s in outcome.pareto:
        assert s.converged, limit
        assert s.measures["peak_position"] <= limit * (1 + 1e-6), (limit, s.measures["peak_position"])
        assert s.measures["peak_position"] == pytest.approx(limit, rel=1e-3)
        masses.append(s.measures["moving_mass"])
    assert np.all(np.diff(masses) > 0)  # a tighter limit costs mass
    table = outcome.verification.set_index(["point", "measure"])
    assert [table.loc[(f"pareto {limit:g}", "peak_position"), "limit"] for limit in limits] == [
        f"<= {limit:g}" for limit in limits]
