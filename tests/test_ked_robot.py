"""The KED model of the robot: independent checks, then the comparison with `exudyn-ancf`.

Independent: stiff links recover the rigid inverse dynamics, the power balance with the rigid
motion on, the reduced (Craig-Bampton) model against the full FE model, every coupling-term
switch acts, a joint-motion file of the rigid IK gives the IK run. Against the Exudyn ANCF
reference (SPEC section 8): the small-amplitude case within 1 % (peak and relative L2 of dx, dy,
dphi), the paper case within 10 % (peak of dx, dy), the first three natural frequencies within 1 %.
"""

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

import ked_method
from ked_method.layout import build_robot, modes_of
from ked_method.simulation import simulate_motion
from ked_method.terms import LINEAR_TERMS, Terms
from planar_robot import paper_case
from planar_robot.dynamics import driving_moments
from planar_robot.joint_motion import JointMotion
from planar_robot.kinematics import commanded_motion

import ked_field  # tests/ helper: the exact kinetic energy of the model's displacement field

SMALL = {"trajectory.radius": 0.001, "trajectory.orientation_amplitude": 0.0007}
CHANNELS = ("dx", "dy", "dphi")
FAST = {"discretization.time_step": 1e-3}  # KED is converged to 0.1 % (relative L2) at this step


def discrepancy(ked, ref) -> dict[str, tuple[float, float]]:
    """Peak and relative-L2 discrepancy per channel (SPEC section 8)."""
    out = {}
    for c in CHANNELS:
        k, r = getattr(ked, c), getattr(ref, c)
        peak = abs(np.abs(k).max() - np.abs(r).max()) / np.abs(r).max()
        out[c] = (peak, np.linalg.norm(k - r) / np.linalg.norm(r))
    return out


def motion_of(scenario):
    return commanded_motion(scenario, scenario.integration_times())


# --- independent checks --------------------------------------------------------------------------

def test_response_table_of_the_paper_case():
    sc = paper_case().with_values(FAST)
    r = ked_method.simulate(sc)
    assert np.array_equal(r.t, sc.output_times())
    assert r.tau.shape == (len(r.t), 3)
    assert np.abs(r.errors[0]).max() == 0.0  # starts undeformed at rest
    # the paper's orders of magnitude: a few mm, about 0.02 rad
    assert 1e-3 < np.abs(r.dx).max() < 2e-2 and 1e-3 < np.abs(r.dy).max() < 2e-2
    assert 3e-3 < np.abs(r.dphi).max() < 5e-2


def test_stiff_links_recover_the_rigid_driving_moments():
    # E x 1e4: the elastic part of the moments and the errors vanish like 1/E
    sc = paper_case().with_values({"links.youngs_modulus": 2.1e15, "damping.stiffness_proportional": 9e-6,
                                   "discretization.time_step": 1e-4})
    motion = motion_of(sc)
    sol = simulate_motion(sc, motion)
    rigid = driving_moments(sc, motion)
    assert np.abs(sol.tau - rigid).max() < 2e-3 * np.abs(rigid).max()
    assert np.abs(sol.z[:, :2]).max() < 1e-6


def power_balance_residual(sc, terms: Terms) -> tuple[float, float]:
    """Largest |h(t) - h(0) - int_0^t P| of a KED run, and max |h|: the model's Jacobi energy h
    against the power P the prescribed rigid motion feeds in minus the damping's
    (`ked_field.jacobi_power`, from the exact kinetic energy of the links' material points)."""
    t = sc.integration_times()
    motion = commanded_motion(sc, t)
    sol = simulate_motion(sc, motion, terms)
    model = build_robot(sc, terms, modes_of(sc))
    h, power = ked_field.jacobi_power(sc, model, t, sol.Q, ked_field.newmark_rates(sol.Q, t[1] - t[0]))
    fed = cumulative_trapezoid(power, t, initial=0.0)
    return float(np.abs(h - h[0] - fed).max()), float(np.abs(h).max())


@pytest.mark.slow
def test_power_balance_with_the_rigid_motion_on():
    # The KED equations are Lagrange's equations of L = T(Q, Q', t) - U(Q, t) with damping, T the
    # exact kinetic energy of the links' material points, so the Jacobi energy closes against the
    # power of the prescribed rigid motion to the integrator's (second) order. A wrong sign of a
    # term that does work breaks it: the Coriolis, centripetal, tangential, M T'', C T' terms and
    # the rigid-body loads do (test_ked_terms checks every term one by one). Geometric stiffness
    # off: it is a potential of its own, consistent with either sign (checked in test_ked_terms).
    # Measured on 1 s of the paper case: 1.66e-6 J at h = 1e-3, 4.16e-7 J at 5e-4, max |h| 0.043 J.
    # Newmark's own run: the rates are rebuilt from Q by its update (`ked_field.newmark_rates`)
    terms = Terms(geometric_stiffness=False)
    sc = paper_case().with_values({"trajectory.duration": 1.0, "ked.integrator": "newmark"})
    coarse, scale = power_balance_residual(sc.with_values({"discretization.time_step": 1e-3}), terms)
    fine, _ = power_balance_residual(sc.with_values({"discretization.time_step": 5e-4}), terms)
    assert coarse < 1e-4 * scale
    assert fine < 0.3 * coarse  # second order: 1/4


# The reduction's error on z is 5e-6 at most (measured, dphi) with or without geometric stiffness
# (its N0 is the rigid motion's, exact; from the reduced quasi-static solve it was 1.3e-4); with the
# second-order pass (ked2) 1.3e-4: the reduced basis's slopes in v'^2.
@pytest.mark.parametrize("geometric, order, tol_z", [(False, 1, 2e-5), (True, 1, 2e-5), (True, 2, 5e-4)])
def test_reduced_model_matches_the_full_fe_model(geometric, order, tol_z):
    sc = paper_case().with_values({**FAST, "ked.geometric_stiffness": geometric})
    motion = motion_of(sc)
    full = simulate_motion(sc, motion, modes=-1, order=order)
    reduced = simulate_motion(sc, motion, order=order)  # the default modes_per_link
    assert reduced.Q.shape[1] < full.Q.shape[1] / 4
    for j in range(3):
        assert np.linalg.norm(reduced.z[:, j] - full.z[:, j]) < tol_z * np.linalg.norm(full.z[:, j])
    assert np.abs(reduced.tau - full.tau).max() < 1e-3 * np.abs(full.tau).max()


def test_every_term_switch_changes_the_response():
    sc = paper_case().with_values(FAST)
    motion = motion_of(sc)
    base = simulate_motion(sc, motion)
    defaults = Terms()
    for name in LINEAR_TERMS:
        toggled = Terms(**{**defaults.__dict__, name: not getattr(defaults, name)})
        other = simulate_motion(sc, motion, terms=toggled)
        change = np.abs(other.z - base.z).max() / np.abs(base.z).max()
        assert change > 1e-7, name


def test_terms_from_the_scenario():
    sc = paper_case().with_values({**FAST, "ked.coriolis": False})
    motion = motion_of(sc)
    by_scenario = simulate_motion(sc, motion)
    by_api = simulate_motion(paper_case().with_values(FAST), motion, terms=Terms(coriolis=False))
    assert np.array_equal(by_scenario.z, by_api.z)


def test_joint_motion_of_the_rigid_ik_reproduces_the_ik_run():
    sc = paper_case().with_values(FAST)
    ik = commanded_motion(sc, sc.output_times())
    joint = JointMotion(sc.output_times(), ik.theta)
    a, b = ked_method.simulate(sc), ked_method.simulate(sc, joint)
    for c in CHANNELS:
        assert np.linalg.norm(getattr(a, c) - getattr(b, c)) < 2e-3 * np.linalg.norm(getattr(a, c))


# --- against the Exudyn ANCF reference -----------------------------------------------------------

@pytest.fixture(scope="module")
def reference():
    return pytest.importorskip("reference_exudyn")


def test_small_amplitude_case_agrees_with_exudyn_within_1_percent(reference):
    sc = paper_case().with_values(SMALL)
    d = discrepancy(ked_method.simulate(sc), reference.simulate(sc, links="ancf"))
    print("small-amplitude discrepancy (peak, L2):", d)
    for c in CHANNELS:
        assert d[c][0] < 0.01 and d[c][1] < 0.01, (c, d[c])


def test_paper_case_agrees_with_exudyn_within_10_percent(reference):
    sc = paper_case()
    d = discrepancy(ked_method.simulate(sc), reference.simulate(sc, links="ancf"))
    print("paper-case discrepancy (peak, L2):", d)
    assert d["dx"][0] < 0.10 and d["dy"][0] < 0.10, d


def test_first_natural_frequencies_agree_with_exudyn(reference):
    sc = paper_case()
    ked = ked_method.natural_frequencies(sc, 0.0, count=3)
    ref = reference.natural_frequencies(sc, 0.0, links="ancf", count=3)
    print("natural frequencies KED, Exudyn (Hz):", ked, ref)
    assert ked == pytest.approx(ref, rel=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("frequency", [2.5, 4.0])   # the paper case and the fastest of the speed study
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("integrator", ["richardson", "newmark", "richardson3"])
def test_the_default_step_is_within_a_tenth_of_a_percent_of_the_converged_result(frequency, order, integrator):
    """Each integrator's default KED step (the largest of a halving sequence that passes,
    results/ked_step/) against a step four times finer (Newmark converges as h^2, its extrapolations
    as h^4 and h^6: that finer run is 16, 256 or 4096 times closer to the converged result), every
    channel, peak and relative L2, moments by their oscillating part."""
    from planar_robot.dynamics import simulate_rigid
    from studies.metrics import discrepancies

    scenario = paper_case().with_values({"trajectory.frequency": frequency, "ked.integrator": integrator})
    h = scenario.discretization.time_step
    fine = scenario.with_values({"discretization.time_step": h / 4})
    d = discrepancies(ked_method.simulate(scenario, order=order), ked_method.simulate(fine, order=order),
                      simulate_rigid(scenario))
    channels = {k: v for k, v in d.items() if k.startswith(("peak_", "l2_"))}
    assert len(channels) == 12 and max(channels.values()) < 1e-3, channels
    assert max(channels.values()) > 1e-7   # the finer step is a different run (its error visible)


def _legs(**change):
    """The paper's three RRR legs as [[robot.legs]] tables, leg 2 changed by `change`."""
    from planar_robot.scenario import scenario_from_dict

    legs = [{"kind": "RRR", "base_point": [-0.3, 0.0], "branch": 1, "platform_vertex_angle_deg": 250.0},
            {"kind": "RRR", "base_point": [0.15, 0.1], "branch": -1, "platform_vertex_angle_deg": 130.0},
            {"kind": "RRR", "base_point": [0.2, 0.0], "branch": 1, "platform_vertex_angle_deg": 10.0}]
    legs[1].update(change)
    return scenario_from_dict({"robot": {"legs": legs}})


def _mixed_with_a_rigid_prr_link():
    """The mixed robot (legs 1, 2 RRR, leg 3 PRR) with its PRR leg's link rigid."""
    from planar_robot.scenario import load_scenario
    from studies.study import ROBOTS

    s = load_scenario(ROBOTS / "mixed.toml")
    legs = [dict(leg) for leg in s.values["robot"]["legs"]]
    legs[2]["flexible"] = [False]
    return s.with_values({"robot.legs": legs})


@pytest.mark.parametrize("robot", [lambda: _legs(flexible=[False, False]), _mixed_with_a_rigid_prr_link,
                                   lambda: _legs(flexible=[True, False]), lambda: _legs(flexible=[False, True])])
def test_ked_builds_every_leg_mix_of_rigid_and_flexible_links(robot):
    """KED builds RRR and PRR legs, each link of its own length and section, flexible or rigid: a
    rigid link to an elastic elbow, a rigid active link, and a rigid link to the platform from a
    point of prescribed motion (a PRR leg's rigid link, an all-rigid RRR leg: a constraint on z,
    `layout`). Nothing of SPEC section 10 is refused by name any more."""
    from ked_method.layout import build_robot
    from ked_method.terms import Terms
    from studies.models import check_input

    check_input("ked", robot())
    check_input("ked2", robot())
    kinds = {lm.kind for lm in build_robot(robot(), Terms()).links}
    assert kinds - {"active", "passive", "pinned", "active_on_rigid", "rigid", "rigid_pinned"} == set()


def test_links_alike_share_one_assembled_fe_link_which_no_run_changes():
    """The FE link is assembled once per section, length and terms (`layout.assembled_link`): the
    paper case's active and passive links and its full FE model (the estimate's truncation) read
    the same one; after ked2 runs with its estimate every array of it is still what a fresh
    assembly gives (nothing writes into the shared link)."""
    from dataclasses import fields

    from ked_method import link as lk
    from ked_method.layout import section_of
    from ked_method.terms import terms_from_section

    s = paper_case().with_values({"links.width": 0.00417})  # a section no other test built
    terms = terms_from_section(s.ked)
    reduced, full = build_robot(s, terms, modes_of(s)), build_robot(s, terms, -1)
    shared = {id(lm.reduced.link) for model in (reduced, full) for lm in model.links}
    assert len(shared) == 1 and {lm.kind for lm in reduced.links} == {"active", "passive"}
    ked_method.simulate(s, order=2, estimate=True)
    r = s.robot
    fresh = lk.assemble_link(section_of(r.legs[0].links[0]), r.legs[0].link_lengths[0],
                             s.discretization.elements_per_link, terms, (r.lumped_mass, r.lumped_mass))
    link = reduced.links[0].reduced.link
    for f in fields(link):
        a, b = getattr(link, f.name), getattr(fresh, f.name)
        if isinstance(a, dict):
            assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), f.name
        else:
            assert np.array_equal(a, b), f.name
    # the per-link rows the second-order forcing and the gauges read: cached, and still as computed
    from ked_method.gauges import gauge_rows
    from ked_method.second_order import link_strain_rows, strain_rows

    rl = reduced.links[0].reduced
    assert strain_rows(rl) is strain_rows(rl)
    for f in fields(strain_rows(rl)):
        assert np.array_equal(getattr(strain_rows(rl), f.name), getattr(link_strain_rows(rl), f.name)), f.name
    args = (link.length, link.n_elements, link.shear_flexibility)
    assert gauge_rows(*args) is gauge_rows(*args)
    assert np.array_equal(gauge_rows(*args), gauge_rows.__wrapped__(*args))
