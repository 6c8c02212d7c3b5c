"""The Exudyn reference on robots of any leg mix (SPEC section 10): the 3-PRR, the mixed robot (two RRR
legs and a PRR leg) and the 3-RRR with rigid passive links of studies/robots.

The 3-PRR's links are a 1 mm steel strip pinned at both ends, so its platform errors are a tenth of a
micrometre (axial strain and the chord shortening of the bent links) while the links bend by about
45 um at mid-span. Its converged settings are not the paper case's defaults
(results/exudyn_convergence_3prr): the stiffness-proportional damping beta = 9e-4 s makes each
link's axial deformation creep with time constant beta, which h = 1e-3 s does not resolve (the
platform errors move by 2 % in L2 from 1e-3 to 1.25e-4 s; 0.1 % from 2.5e-4 s; with beta = 0 the
default step is within 0.06 %), and the linear geometrically exact elements are 1.6 / n^2 short of a
pinned-pinned link's deflection under distributed load (2.5 % at the default 8 elements;
`test_geometrically_exact_link_deflection_falls_like_one_over_n_squared`). The comparisons below
therefore run at h = 2.5e-4 s with 32 GE elements per link (`PRR_CONVERGED`)."""
from __future__ import annotations

import numpy as np
import pytest

from planar_robot.dynamics import driving_moments, simulate_rigid
from planar_robot.joint_motion import JointMotion, leg_columns
from planar_robot.kinematics import commanded_motion
from planar_robot.scenario import load_scenario

import reference_exudyn as rx
from reference_exudyn.checks import simply_supported_deflection
from reference_exudyn.shapes import deformed_shapes, mode_shapes
from studies.study import ROBOTS
# the 3-PRR at its converged step and a GE mesh fine enough for 0.2 % (see the module docstring)
PRR_CONVERGED = {"exudyn.time_step": 2.5e-4, "exudyn.ge_element_factor": 8}


def example(name: str, **values) -> "Scenario":  # noqa: F821
    scenario = load_scenario(ROBOTS / f"{name}.toml")
    return scenario.with_values(values) if values else scenario


def rel_l2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=0) / np.linalg.norm(b, axis=0)


def rel_peak(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.max(np.abs(a), axis=0) / np.max(np.abs(b), axis=0) - 1.0)


def midspan_deflection(points: np.ndarray) -> np.ndarray:
    """(n, 3) transverse deflection at mid-span of each leg's distal link relative to its chord (m),
    from centre lines (n, 3, 2, p, 2) with an odd number p of points (one at mid-span)."""
    line = points[:, :, 1]
    p = line.shape[2]
    assert p % 2 == 1
    root, tip, mid = line[:, :, 0], line[:, :, -1], line[:, :, p // 2]
    chord = tip - root
    e = chord / np.linalg.norm(chord, axis=-1, keepdims=True)
    d = mid - 0.5 * (root + tip)
    return e[..., 0] * d[..., 1] - e[..., 1] * d[..., 0]


@pytest.fixture(scope="module")
def prr():
    return example("3prr")


@pytest.fixture(scope="module")
def prr_shapes(prr):
    """Centre lines of the 3-PRR, ANCF (default 4 elements) and GE (32 elements), 0.8 s at 2.5e-4 s."""
    short = prr.with_values({"trajectory.duration": 0.8, **PRR_CONVERGED})
    return short, {links: deformed_shapes(short, links=links) for links in ("ancf", "ge")}


# --- the 3-PRR: ANCF against GE -------------------------------------------------------------------

@pytest.mark.slow
def test_3prr_ancf_and_geometrically_exact_platform_errors_agree(prr_shapes):
    _, shapes = prr_shapes
    ancf, ge = shapes["ancf"].errors, shapes["ge"].errors
    assert np.all(rel_peak(ge, ancf) < 0.01) and np.all(rel_l2(ge, ancf) < 0.01)
    # a real elastic response (0.1 um: the links are pinned at both ends), not round-off
    assert np.max(np.abs(ancf[:, :2])) > 5e-8


@pytest.mark.slow
def test_3prr_ancf_and_geometrically_exact_midspan_deflections_agree(prr_shapes):
    _, shapes = prr_shapes
    ancf, ge = (midspan_deflection(shapes[k].points) for k in ("ancf", "ge"))
    assert np.max(np.abs(ancf)) > 1e-5  # the links bend by tens of micrometres
    assert np.all(rel_peak(ge, ancf) < 0.01) and np.all(rel_l2(ge, ancf) < 0.01)


@pytest.mark.slow
def test_3prr_shapes_put_the_slider_in_the_proximal_slot(prr_shapes):
    scenario, shapes = prr_shapes
    s = shapes["ancf"]
    motion = commanded_motion(scenario, s.t)
    slider = s.points[:, :, 0]  # a link of length 0: every point at the slider's pin
    assert np.max(np.abs(slider - slider[:, :, :1])) == 0.0
    assert np.max(np.abs(slider[:, :, 0] - motion.elbow)) < 1e-9  # driven exactly along the rail
    assert np.max(np.abs(s.points[:, :, 1, 0] - slider[:, :, 0])) < 1e-9  # the link is pinned there


def test_the_sliders_follow_the_commanded_positions(prr):
    short = prr.with_values({"trajectory.duration": 0.3})
    run = rx.run(short, links="ancf")
    assert np.max(np.abs(run.root_angle - commanded_motion(short, run.t).joint)) < 1e-10


def test_geometrically_exact_link_deflection_falls_like_one_over_n_squared(prr):
    """A PRR leg's link pinned at both ends under a uniform transverse load against
    5 q L^4 / (384 EI) + q L^2 / (8 kappa G A): ANCF cables are exact for it already at 2 elements
    (their cubic shape functions hold the quartic's nodal values to within the shear term they
    leave out), the linear GE elements fall short by a relative error that falls like 1 / n^2."""
    ln, L, q = prr.links, prr.robot.legs[0].link_lengths[0], 0.1
    exact = 5 * q * L**4 / (384 * ln.bending_stiffness) + q * L**2 / (8 * ln.shear_stiffness)
    assert simply_supported_deflection(prr, "ancf", load=q) == pytest.approx(exact, rel=2e-4)
    error = {n: simply_supported_deflection(prr, "ge", load=q, elements=n) / exact - 1.0 for n in (8, 16, 32)}
    assert error[8] < 0 and error[8] / error[16] == pytest.approx(4.0, rel=0.02)
    assert error[16] / error[32] == pytest.approx(4.0, rel=0.02)
    assert abs(error[32]) < 2e-3


# --- natural frequencies with the sliders locked ----------------------------------------------------

@pytest.mark.slow
def test_3prr_natural_frequencies_of_ancf_and_geometrically_exact_links_agree(prr):
    ancf = rx.natural_frequencies(prr, links="ancf", count=6)
    ge = rx.natural_frequencies(prr, links="ge", count=6, elements_per_link=4 * PRR_CONVERGED["exudyn.ge_element_factor"])
    assert ancf[0] > 1.0  # sliders locked: no mechanism (zero) mode
    np.testing.assert_allclose(ge, ancf, rtol=5e-3)


def test_3prr_first_modes_are_the_links_pinned_pinned_bending(prr):
    """With the sliders locked each link is pinned at its slider and at the platform joint, which the
    two other (axially stiff) links hold in place: the lowest three modes are the three links' first
    bending modes, f1 = (pi / L)^2 sqrt(EI / rho A) / (2 pi) (the lumped masses at the pins do not
    move across the link to first order). Identified by their shape: a half sine on the link, its
    ends (and the platform) nearly still."""
    leg = prr.robot.legs[0]
    ln, L = leg.links[0], leg.link_lengths[0]
    f1 = (np.pi / L) ** 2 * np.sqrt(ln.bending_stiffness / ln.mass_per_length) / (2 * np.pi)
    modes = mode_shapes(prr, links="ancf", count=3)
    np.testing.assert_allclose(modes.frequencies, f1, rtol=0.01)
    x = np.linspace(0.0, 1.0, modes.nominal.shape[2])
    for k in range(3):
        amplitude = np.max(np.linalg.norm(modes.displacement[k, :, 1], axis=-1), axis=-1)  # per leg
        assert np.max(np.abs(modes.platform[k, :2])) < 0.01  # the platform barely moves
        for i in np.flatnonzero(amplitude > 0.1):
            line = modes.nominal[i, 1]
            e = (line[-1] - line[0]) / np.linalg.norm(line[-1] - line[0])
            d = modes.displacement[k, i, 1]
            across = e[0] * d[:, 1] - e[1] * d[:, 0]
            assert max(abs(across[0]), abs(across[-1])) < 0.01 * np.max(np.abs(across))  # pinned ends
            assert abs(np.corrcoef(across, np.sin(np.pi * x))[0, 1]) > 0.999


# --- rigid links against the analytic rigid-body dynamics ----------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", ["3prr", "mixed"])
def test_rigid_links_give_the_analytic_driving_forces_and_moments(name):
    """exudyn-rigid's driving forces (PRR, N along the rail) and moments (RRR) equal the rigid inverse
    dynamics to solver precision, as on the paper case (test_reference_exudyn)."""
    scenario = example(name, **{"trajectory.duration": 0.8})
    response = rx.simulate(scenario, links="rigid")
    expected = driving_moments(scenario, commanded_motion(scenario, response.t))
    assert np.max(np.abs(response.tau - expected)) < 1e-4 * np.max(np.abs(expected))
    assert np.max(np.abs(response.errors[:, :2])) < 1e-9
    assert np.max(np.abs(response.errors[:, 2])) < 1e-8


def test_a_joint_motion_with_slider_columns_drives_the_mixed_robot(tmp_path):
    scenario = example("mixed", **{"trajectory.duration": 0.6})
    t = scenario.output_times()
    joint = commanded_motion(scenario, t).joint.copy()
    joint[:, 2] += 2e-3 * np.sin(np.pi * t / scenario.trajectory.duration) ** 4  # the slider 2 mm off
    jm = JointMotion(t, joint, tuple(leg_columns(scenario.robot)))
    response = rx.simulate(scenario, jm, links="rigid")
    expected = simulate_rigid(scenario, jm)
    assert np.max(np.abs(response.errors[:, :2])) > 1e-4
    assert np.max(np.abs(response.errors - expected.errors)) < 1e-8
    # as for the paper case: the spline's piecewise third derivative leaves a small ripple
    assert np.max(np.abs(response.tau - expected.tau)) < 5e-3 * np.max(np.abs(expected.tau))


# --- the mixed robot and rigid passive links, every link kind ----------------------------------------

@pytest.mark.parametrize("name", ["mixed", "3rrr_rigid_passive"])
def test_every_link_kind_runs_and_the_flexible_ones_agree(name):
    scenario = example(name, **{"trajectory.duration": 0.6})
    rigid = simulate_rigid(scenario)
    ancf, ge, exudyn_rigid = (rx.simulate(scenario, links=k) for k in ("ancf", "ge", "rigid"))
    shortest = scenario.robot.shortest_link
    for r in (ancf, ge):
        assert np.all(np.isfinite(r.columns))
        # millimetres, as on the paper case: elastic, and well inside the elastic range
        assert 1e-3 < np.max(np.abs(r.errors[:, :2])) < 0.05 * shortest
        assert np.max(np.abs(r.errors[:, 2])) < 0.2
        assert rel_l2(r.tau, rigid.tau).max() < 0.5  # oscillating about the rigid forces and moments
    assert np.all(rel_peak(ge.errors, ancf.errors) < 0.02) and np.all(rel_l2(ge.errors, ancf.errors) < 0.02)
    assert np.all(rel_l2(ge.tau - rigid.tau, ancf.tau - rigid.tau) < 0.02)
    assert np.max(np.abs(exudyn_rigid.errors)) < 1e-8


def test_the_closed_form_drive_is_refused_for_a_robot_with_a_prr_leg_and_the_table_drives_agree():
    scenario = example("mixed", **{"trajectory.duration": 0.3})
    with pytest.raises(ValueError, match="three RRR legs"):
        rx.simulate(scenario, links="ancf", drive="symbolic")
    step, table = (rx.simulate(scenario, links="ancf", drive=d) for d in ("step", "python"))
    assert np.max(np.abs(table.errors - step.errors)) < 1e-6 * np.max(np.abs(step.errors))
    assert np.max(np.abs(table.tau - step.tau)) < 1e-6 * np.max(np.abs(step.tau))


def test_root_moments_exist_on_the_ancf_active_links_only():
    scenario = example("mixed", **{"trajectory.duration": 0.3})
    run = rx.run(scenario, links="ancf")
    assert np.all(np.isnan(run.root_moment[:, 2]))  # the PRR leg has no active link
    peak = np.max(np.abs(run.tau[:, :2]), axis=0)
    assert np.all(np.max(np.abs(run.root_moment[:, :2] - run.tau[:, :2]), axis=0) < 2e-3 * peak)


def test_each_leg_has_its_own_lengths_sections_and_rigid_links():
    """Leg 1 of the mixed robot with links of 0.21 and 0.19 m, 4 and 2.5 mm high, the second rigid;
    the PRR leg's link 0.21 m of a 5 mm x 2 mm section: exudyn-rigid still gives the rigid inverse
    dynamics (which read each leg's values), and the flexible models still agree."""
    import copy

    base = example("mixed", **{"trajectory.duration": 0.6})
    legs = copy.deepcopy(base.values["robot"]["legs"])
    legs[0].update(link_lengths=[0.21, 0.19], heights=[0.004, 0.0025], flexible=[True, False])
    legs[2].update(link_lengths=[0.21], heights=[0.002], widths=[0.005])
    scenario = base.with_values({"robot.legs": legs})
    response = rx.simulate(scenario, links="rigid")
    motion = commanded_motion(scenario, response.t)
    expected = driving_moments(scenario, motion)
    assert np.max(np.abs(response.tau - expected)) < 1e-4 * np.max(np.abs(expected))
    # the changes matter: the base robot's forces differ by far more than that
    assert np.max(np.abs(driving_moments(base, commanded_motion(base, response.t)) - expected)) > 0.05 * np.max(np.abs(expected))
    ancf, ge = (rx.simulate(scenario, links=k) for k in ("ancf", "ge"))
    assert np.all(rel_l2(ge.errors, ancf.errors) < 0.02)


def test_shapes_of_a_flexible_model_draw_its_rigid_links_straight():
    scenario = example("3rrr_rigid_passive", **{"trajectory.duration": 0.3})
    points = deformed_shapes(scenario, links="ancf").points
    active, passive = points[:, :, 0], points[:, :, 1]
    assert np.max(np.abs(passive[:, :, 0] - active[:, :, -1])) < 1e-9  # pinned at the elbow
    assert np.max(np.abs(midspan_deflection(points))) < 1e-12          # the rigid passive links
    active_only = np.stack([passive, active], axis=2)  # the active links in the distal slot
    assert np.max(np.abs(midspan_deflection(active_only))) > 1e-5                # the flexible ones bend


@pytest.mark.slow
def test_3prr_strain_gauges_are_its_three_links_and_ancf_and_geometrically_exact_agree(prr):
    """The response carries one gauge per flexible link (a PRR leg: its link 1); the mid-span
    deflections of the two element formulations agree within 1 % (peak and L2) at the example's
    converged settings. (The ANCF strain at a mid-span node is 2/(3 n^2) high, 4 % at 4 elements:
    reported in the README, not gated here.)"""
    from reference_exudyn.solver import simulate

    short = prr.with_values({"trajectory.duration": 0.6})
    runs = {links: simulate(short, links=links) for links in ("ancf", "ge")}
    assert list(runs["ancf"].gauges) == ["w_1_1", "w_2_1", "w_3_1", "eps_1_1", "eps_2_1", "eps_3_1"]
    for name in ("w_1_1", "w_2_1", "w_3_1"):
        a, b = runs["ancf"].gauges[name], runs["ge"].gauges[name]
        peak = abs(np.abs(a).max() - np.abs(b).max()) / np.abs(a).max()
        l2 = np.linalg.norm(a - b) / np.linalg.norm(a)
        assert peak < 0.01 and l2 < 0.01, (name, peak, l2)
        assert np.abs(a).max() > 1e-5  # the strip bends by tens of micrometres, not round-off
