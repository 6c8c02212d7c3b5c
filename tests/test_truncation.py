"""The modal truncation part of a KED run's estimate (ked_method/truncation.py): the discarded
fixed-interface modes' quasi-static response, checked against the run on the full FE model."""
from __future__ import annotations

import numpy as np
import pytest

import ked_method
from ked_method.axial_force import axial_forces
from ked_method.constraints import frame_motion
from ked_method.layout import build_robot, link_groups
from ked_method.simulation import elastic_bounds, integrate
from ked_method.terms import SECOND_ORDER_TERMS, terms_from_section
from ked_method.truncation import (FLEXIBLE_KINDS, full_coordinates, full_link, link_residual, operators_on_basis,
                                   truncation_channels)
from planar_robot.discrepancy import estimated_channels, relative_l2
from planar_robot.dynamics import simulate_rigid
from planar_robot.kinematics import commanded_motion
from planar_robot.scenario import paper_case


def _run(scenario, modes):
    """A ked2 run's model, motion, first pass X1 and both passes X, and its output instants."""
    terms = terms_from_section(scenario.ked)
    model = build_robot(scenario, terms, modes)
    t = scenario.integration_times()
    motion = commanded_motion(scenario, t, None)
    second = np.array([getattr(terms, n) for n in SECOND_ORDER_TERMS])
    X, _, X1 = integrate(model, motion, t[1] - t[0], elastic_bounds(scenario, model), second)
    return model, motion, X1, X, np.rint(scenario.output_times() / (t[1] - t[0])).astype(int)


@pytest.fixture(scope="module")
def paper():
    s = paper_case()
    model, motion, X1, X, idx = _run(s, 2)
    return s, model, motion, X1, X, idx, truncation_channels(s, model, motion, X1, X, idx)


def test_truncation_predicts_the_full_fe_models_driving_moments(paper):
    """ked2 with 2 modes per link against ked2 on the full FE model (paper case): the oscillating
    driving moments differ by 0.11-0.15 % (L2); the truncation term predicts that difference
    within 10 % and, added to the run, leaves under a fifth of it (measured: 0.01 %). Its sign
    flipped, the corrected run is twice as far off; dropped, as far off as the run."""
    s, model, motion, X1, X, idx, d = paper
    rigid = simulate_rigid(s)
    reduced = estimated_channels(ked_method.simulate(s, order=2), rigid)
    full = estimated_channels(ked_method.simulate(s.with_values({"ked.modes_per_link": -1}), order=2), rigid)
    for c in ("tau1", "tau2", "tau3"):
        measured = relative_l2(reduced[c], full[c])
        assert measured > 5e-4
        assert relative_l2(reduced[c], reduced[c] + d[c]) == pytest.approx(measured, rel=0.1)
        assert relative_l2(reduced[c] + d[c], full[c]) < 0.2 * measured
    # the platform and the pinned legs' efforts get nothing (the Craig-Bampton boundary is statically exact)
    assert all(not np.any(d[c]) for c in ("dx", "dy", "dphi"))


def test_truncation_vanishes_with_the_full_fe_model():
    """modes_per_link = -1 keeps every DOF: nothing is discarded, every channel's change is zero."""
    s = paper_case().with_values({"ked.modes_per_link": -1, "trajectory.duration": 0.2})
    model, motion, X1, X, idx = _run(s, -1)
    d = truncation_channels(s, model, motion, X1, X, idx)
    assert set(d) >= {"dx", "tau1", "w_1_2", "eps_3_1"}
    assert all(np.array_equal(v, np.zeros(len(idx))) for v in d.values())


def test_the_residual_drives_only_the_discarded_modes(paper):
    """The first pass solved its kept modes' rows: the full links' interior residual on its states
    has no component on them (R_p^T r_p = 0, to 1e-9 of the residual), while the residual itself is
    not zero (else there would be nothing to estimate)."""
    s, model, motion, X1, X, idx, _ = paper
    full = build_robot(s, model.terms, -1)
    for group in (g for g in link_groups(model) if g[0].kind in FLEXIBLE_KINDS):
        lf = full_link(model, full, group[0])
        nb = lf.n_boundary
        R = full_coordinates(group[0].reduced.Phi, lf.reduced.Phi)
        at = idx[::25]
        frame = frame_motion(group, motion, at, model.gravity)
        n0 = axial_forces(model, motion, at, [frame], groups=[group])[0]
        on_basis = operators_on_basis(lf.reduced, R)
        residual = link_residual(model, group, on_basis, motion, at, frame, n0, X1, X)[0][:, nb:]
        assert np.abs(residual).max() > 0
        assert np.abs(residual @ R[nb:, nb:]).max() < 1e-9 * np.abs(residual).max()


def test_a_ked2_runs_estimate_carries_its_truncation():
    """On 5 mm links ked2's series term is three orders below its truncation (the section study:
    0.0025 % against 2.5 % L2 on tau2 against exudyn-ancf): the estimate of a 2-mode ked2 run
    (`ked_method.simulate(estimate=True)`) sees its moments' difference from the full FE model
    within 20 %, which it cannot without the truncation term."""
    s = paper_case().with_values({"links.width": 0.005, "links.height": 0.005})
    rigid = simulate_rigid(s)
    run = ked_method.simulate(s, order=2, estimate=True)
    reduced = estimated_channels(run, rigid)
    full = estimated_channels(ked_method.simulate(s.with_values({"ked.modes_per_link": -1}), order=2), rigid)
    for c in ("tau1", "tau2", "tau3"):
        measured = relative_l2(reduced[c], full[c])
        assert measured > 5e-3
        assert run.estimate.l2[c] == pytest.approx(measured, rel=0.2)


@pytest.mark.parametrize("off", [(), ("coriolis",), ("centripetal",), ("tangential",), ("geometric_stiffness",)])
def test_the_residual_applied_to_the_states_is_link_equations_residual(paper, off):
    """`moving_frame.link_residual_of` (the time-varying operators applied to the states) is
    f - M y'' - C y' - K y of `link_equations`' matrices, each term on or off, to the last bits;
    a term it dropped or got the sign of wrong would show at the size of that term."""
    from ked_method.moving_frame import link_equations, link_residual_of

    s, model, motion, X1, X, idx, _ = paper
    terms = model.terms.without(*off)
    full = build_robot(s, model.terms, -1)
    rng = np.random.default_rng(3)
    for group in (g for g in link_groups(model) if g[0].kind in FLEXIBLE_KINDS):
        lf = full_link(model, full, group[0])
        on_basis = operators_on_basis(lf.reduced, full_coordinates(group[0].reduced.Phi, lf.reduced.Phi))
        at = idx[::50]
        a, w, e, ax, ay = frame = frame_motion(group, motion, at, model.gravity)
        n0 = axial_forces(model, motion, at, [frame], groups=[group])[0]
        y, y_d, y_dd = (rng.standard_normal((len(w), group[0].reduced.size)) * 1e-3 for _ in range(3))
        M, C, K, f = link_equations(on_basis, terms, w, e, ax, ay, model.alpha, model.beta, n0)
        expected = f - y_dd @ M.T - np.einsum("nab,nb->na", C, y_d) - np.einsum("nab,nb->na", K, y)
        got = link_residual_of(on_basis, terms, w, e, ax, ay, model.alpha, model.beta, n0, y, y_d, y_dd)
        assert np.abs(got - expected).max() < 1e-12 * np.abs(expected).max()
