"""The second-order KED model `ked2` (`ked_method.second_order`) and the exact rigid-motion N0.

Analytic: the foreshortening of a statically loaded cantilever, the beam-column (axial force on the
slope), the inextensible limit of a spinning-up beam's axial tip displacement, and the robot's
static second-order forcing against the gradient of the cubic part of its potential energy with the
exact platform kinematics (every term, sign included). N0 of the rigid inverse dynamics against the
full-FE quasi-static solve; joint forces against the rigid driving moments. Against `exudyn-ancf`:
the paper case within 2 % (all channels), the small-amplitude case no worse than `ked`.
"""

import numpy as np
import pytest

import ked_method
from ked_method import link as lk
from ked_method import matrices as mx
from ked_method import moving_frame as mf
from ked_method import newmark
from ked_method import second_order as so
from ked_method.assembly import quasi_static_axial_forces
from ked_method.axial_force import axial_forces
from ked_method.constraints import frame_motion, rotation_transpose
from ked_method.layout import build_robot, link_groups, section_of, stack_chains
from ked_method.simulation import simulate_motion
from ked_method.terms import SECOND_ORDER_TERMS, Terms, terms_from_section
from planar_robot import paper_case
from planar_robot.dynamics import body_accelerations, driving_moments, joint_forces, simulate_rigid
from planar_robot.kinematics import commanded_motion, cross, inverse_kinematics
from studies.metrics import discrepancies

from cubic_energy import first_order_state, forcing_and_cubic_gradient, potential  # tests/ helper

SMALL = {"trajectory.radius": 0.001, "trajectory.orientation_amplitude": 0.0007}
FAST = {"discretization.time_step": 1e-3}


def cantilever(terms: Terms, n: int = 4, length: float = 0.2):
    """The paper's link section as a cantilever clamped at x = 0 (full FE basis)."""
    section = section_of(paper_case().links)
    link = lk.assemble_link(section, length, n, terms)
    Phi = lk.link_basis(link, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")], [])
    return mf.reduce_link(link, Phi), section


def tip_row(rl, name: str) -> np.ndarray:
    return rl.Phi[lk.dof(rl.link.n_elements, name)]


# --- one link, analytic ---------------------------------------------------------------------------

def test_foreshortening_of_a_statically_loaded_cantilever():
    # the cubic tip-load shape (Euler-Bernoulli) shortens the chord by int v'^2 / 2 = (3/5) w^2 / L
    rl, _ = cantilever(Terms(shear=False))
    rows = so.strain_rows(rl)
    L = rl.link.length
    y1 = np.linalg.solve(rl.K, 1.0 * tip_row(rl, "v"))
    w = tip_row(rl, "v") @ y1
    v = (y1 @ rows.dv.T)[None]
    y2 = np.linalg.solve(rl.K, -so.foreshortening(rows, v, 0 * v, 0.0)[0])
    expected = -0.6 * w**2 / L
    assert tip_row(rl, "u") @ y2 == pytest.approx(expected, rel=0.01)


def test_axial_force_on_the_slope_of_a_beam_column():
    # tip tension P and tip load F: w = w0 (1 - (2/5) P L^2 / EI + O(P^2)) (tanh expansion)
    rl, section = cantilever(Terms(shear=False))
    rows = so.strain_rows(rl)
    L, EI, P = rl.link.length, section.bending_stiffness, 3.0
    y1 = np.linalg.solve(rl.K, 1.0 * tip_row(rl, "v") + P * tip_row(rl, "u"))
    w0 = tip_row(rl, "v") @ y1
    u, v = (y1 @ rows.du.T)[None], (y1 @ rows.dv.T)[None]
    y2 = np.linalg.solve(rl.K, -so.axial_force_on_slope(rows, u, 0 * u, v, 0.0, None)[0])
    assert tip_row(rl, "v") @ y2 == pytest.approx(-0.4 * P * L**2 / EI * w0, rel=0.01)


@pytest.mark.slow
def test_spinning_up_beam_shortens_like_an_inextensible_one():
    # a stiff-in-axial unit beam spun up (Kane et al.): the second-order axial tip displacement is
    # the foreshortening -int v1'^2 / 2 of the first-order shape, up to the (tiny) axial strain
    section = mx.Section(1.0, 1e-4, 1e6, 1.0, 1e4)
    link = lk.assemble_link(section, 1.0, 6, Terms())
    rl = mf.reduce_link(link, lk.link_basis(link, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")], []))
    rows = so.strain_rows(rl)
    h, rate, ramp = 2e-3, 6.0, 15.0
    t = np.arange(int(round(20.0 / h)) + 1) * h
    w = np.where(t < ramp, rate / ramp * (t - ramp / (2 * np.pi) * np.sin(2 * np.pi * t / ramp)), rate)
    e = np.where(t < ramp, rate / ramp * (1 - np.cos(2 * np.pi * t / ramp)), 0.0)
    z = np.zeros_like(t)
    ys = np.linalg.solve(rl.K, mf.inertia_load(rl, w, e, z, z).T).T
    N_left = mf.axial_force(rl, ys, w, e, z, z)  # exact with the full FE basis

    def solve(load):
        def along(idx):
            M, C, K, f = mf.link_equations(rl, Terms(), w[idx], e[idx], z[idx], z[idx], 0.0, 0.0, N_left[idx])
            return np.broadcast_to(M, C.shape), C, K, load(idx, f)
        return newmark.integrate(along, len(t) - 1, h)

    y1, y1_d, _ = solve(lambda idx, f: f)
    u, u_d, v, v_d = y1 @ rows.du.T, y1_d @ rows.du.T, y1 @ rows.dv.T, y1_d @ rows.dv.T
    N0 = so.axial_force_at_points(rows, N_left, w, z)
    f2 = -(so.foreshortening(rows, v, v_d, 0.0) + so.axial_force_on_slope(rows, u, u_d, v, 0.0, N0))
    y2, _, _ = solve(lambda idx, f: f2[idx])
    shortening = -0.5 * (rows.weight * v**2).sum(axis=1)
    k = np.argmax(np.abs(shortening))
    assert np.abs(tip_row(rl, "v") @ y1[k]) > 0.02  # a deflection of a few per cent of L
    assert tip_row(rl, "u") @ y2[k] == pytest.approx(shortening[k], rel=0.01)


def test_second_order_forces_are_those_of_green_strain_with_kelvin_voigt_stress():
    # internal force int EA (eps + beta eps') d eps/dq, eps = u' + v'^2 / 2: its quadratic part in
    # (q, q') is foreshortening + axial force on the slope (no N0), damping parts included
    rl, _ = cantilever(Terms())
    rows = so.strain_rows(rl)
    link, beta = rl.link, 9e-4
    xi, wq = np.polynomial.legendre.leggauss(5)
    xi, wq = (xi + 1) / 2, wq / 2
    Le = link.element_length

    def internal(y, y_d):
        q, q_d = rl.Phi @ y, rl.Phi @ y_d
        out = np.zeros(link.n_dof)
        for e in range(link.n_elements):
            d = lk.element_dofs(e)
            Nu, Nv = lk.el.shape_u_dx(xi, Le), lk.el.shape_v_dx(xi, Le, link.shear_flexibility)
            u, v, u_d, v_d = Nu @ q[d], Nv @ q[d], Nu @ q_d[d], Nv @ q_d[d]
            N = link.axial_stiffness * (u + v**2 / 2 + beta * (u_d + v * v_d))
            out[d] += (wq * Le * N) @ Nu + (wq * Le * N * v) @ Nv
        return rl.Phi.T @ out

    rng = np.random.default_rng(2)
    y, y_d = 1e-3 * rng.standard_normal(rl.size), 0.3 * rng.standard_normal(rl.size)
    lam = 1e-4
    expected = (internal(lam * y, lam * y_d) + internal(-lam * y, -lam * y_d)) / (2 * lam**2)
    du, dv = (y @ rows.du.T)[None], (y @ rows.dv.T)[None]
    du_d, dv_d = (y_d @ rows.du.T)[None], (y_d @ rows.dv.T)[None]
    got = (so.foreshortening(rows, dv, dv_d, beta) + so.axial_force_on_slope(rows, du, du_d, dv, beta, None))[0]
    assert np.linalg.norm(got - expected) < 1e-6 * np.linalg.norm(expected)
    # the damping parts matter here: without them the forces differ
    undamped = (so.foreshortening(rows, dv, 0 * dv, 0.0) + so.axial_force_on_slope(rows, du, 0 * du, dv, 0.0, None))[0]
    for part in (so.foreshortening(rows, dv, dv_d, beta)[0] - so.foreshortening(rows, dv, 0 * dv, 0.0)[0],
                 so.axial_force_on_slope(rows, du, du_d, dv, beta, None)[0]
                 - so.axial_force_on_slope(rows, du, 0 * du, dv, 0.0, None)[0]):
        assert np.linalg.norm(part) > 1e-3 * np.linalg.norm(undamped)


def test_platform_offset_rates_are_its_time_derivatives():
    # c = -1/2 eps^2 R_p^T (C_j - P) along the paper motion, with a smooth eps(t): c', c'' against
    # central differences
    sc = paper_case()
    t = np.linspace(0.6, 0.7, 2001)
    dt = t[1] - t[0]
    m = commanded_motion(sc, t)
    a, w, e = m.beta[:, 0], m.beta_d[:, 0], m.beta_dd[:, 0]
    arm = tuple(v[:, 0] - p[:, :2] for v, p in ((m.vertex, m.pose), (m.vertex_d, m.pose_d), (m.vertex_dd, m.pose_dd)))
    h = so.frame_vector(rotation_transpose(a, w, e), arm)
    eps = (0.02 * np.sin(30 * t), 0.6 * np.cos(30 * t), -18.0 * np.sin(30 * t))
    c = so.platform_offset(eps, h)
    for x, x_d in ((h[0], h[1]), (h[1], h[2]), (c[0], c[1]), (c[1], c[2])):
        fd = (x[2:] - x[:-2]) / (2 * dt)
        assert np.abs(fd - x_d[1:-1]).max() < 1e-4 * np.abs(x_d).max()


# --- the robot: the second-order forcing from the potential energy ---------------------------------

@pytest.mark.slow
def test_static_forcing_is_minus_the_gradient_of_the_cubic_energy():
    sc = paper_case()
    model = build_robot(sc, Terms())
    start = commanded_motion(sc, np.array([0.0]))
    frozen = inverse_kinematics(sc.robot, start.t, start.pose, 0 * start.pose, 0 * start.pose)
    Q1 = first_order_state(model)
    zero = np.zeros((1, model.size))
    f2, expected = forcing_and_cubic_gradient(model, frozen, Q1, potential, lam=1e-3)
    mismatch = np.linalg.norm(f2 - expected)
    assert mismatch < 1e-6 * np.linalg.norm(expected)
    for name in SECOND_ORDER_TERMS:  # each term matters: its sign flipped breaks the equality
        only = Terms().without(*[n for n in SECOND_ORDER_TERMS if n != name])
        part = so.second_order_forcing(build_robot(sc, only), frozen, Q1[None], zero, zero)[0]
        assert np.linalg.norm(part) > 1e3 * mismatch, name


# --- the rigid-motion axial force and joint forces --------------------------------------------------

def test_joint_forces_give_the_rigid_driving_moments():
    sc = paper_case().with_values({"gravity.vector": [0.3, -9.81]})
    m = commanded_motion(sc, sc.integration_times()[::50])
    _, G = joint_forces(sc, m)
    r = sc.robot
    l1, m1, g = r.legs[0].link_lengths[0], sc.links.mass_per_length * r.legs[0].link_lengths[0], np.array(sc.gravity.vector)
    a_cm, theta_dd = body_accelerations(sc, m)[0]
    BA = m.elbow - m.base[None]  # moments about A_i of the active link, its elbow mass and G
    tau = (cross(BA, G) + m1 * cross(0.5 * BA, a_cm - g) + m1 * l1**2 / 12 * theta_dd
           + r.lumped_mass * cross(BA, m.elbow_dd - g))
    rigid = driving_moments(sc, m)
    assert np.abs(tau - rigid).max() < 1e-12 * np.abs(rigid).max()


@pytest.mark.parametrize("values", [{}, {"gravity.vector": [0.3, -9.81]}])
def test_the_second_passes_axial_force_is_in_equilibrium_and_continuous_across_elements(values):
    """N0(x) inside an element, as the second-order forcing evaluates it, is the rigid link's axial
    equilibrium dN0/dx = rho A a_x(x) with a_x(x) = ax - w^2 x the axial acceleration of the point
    (ax the frame origin's, gravity included): integrated over an element it must reach the next
    element's left value, and at the tip the force that accelerates the tip mass plus the joint's.
    The passive links' frame origin (the elbow) accelerates, so ax matters (issue 20: a sign flip of
    its part survived every test; it breaks the continuity by 3e-2 of N0's range here)."""
    from dataclasses import replace

    sc = paper_case().with_values(values)
    model = build_robot(sc, terms_from_section(sc.ked), modes=-1)
    motion = commanded_motion(sc, sc.integration_times()[::50])
    idx = np.arange(len(motion.t))
    groups = link_groups(model)
    frames = [frame_motion(g, motion, idx, model.gravity) for g in groups]
    F, G = joint_forces(model.rigid, motion, rotary_inertia=sc.links.rotary_inertia_per_length)
    for group, (a, w, e, ax, ay), n_left in zip(groups, frames, axial_forces(model, motion, idx, frames)):
        link = group[0].reduced.link
        Le, n_e, L = link.element_length, link.n_elements, link.length
        x0 = np.arange(n_e) * Le
        rows = so.strain_rows(group[0].reduced)
        # every element's right end, through the forcing's own evaluation of N0 inside an element
        ends = replace(rows, element=np.arange(n_e), s=np.full(n_e, Le), load_arm=((x0 + Le) ** 2 - x0**2) / 2)
        right = so.axial_force_at_points(ends, n_left, w, ax)
        tip_force = stack_chains(-G if group[0].active else -F, [lm.chain for lm in group])
        e1 = np.stack([np.cos(a), np.sin(a)], -1)
        # the tip mass m (ax - w^2 L) = its joint's pull along the link minus the link's N(L)
        tip = np.einsum("na,na->n", tip_force, e1) - sc.robot.lumped_mass * (ax - w**2 * L)
        expected = np.column_stack([n_left[:, 1:], tip])
        scale = np.abs(n_left).max()
        if not group[0].active:  # the elbow accelerates: the ax part is not negligible
            assert np.abs(ax).max() * link.mass_per_length * Le > 1e-2 * scale
        assert np.abs(right - expected).max() < 1e-9 * scale
        # and in between, dN0/dx = rho A (ax - w^2 x) (a central difference: exact for the quadratic N0)
        d = 1e-4 * Le
        mid = replace(rows, element=np.zeros(2, int), s=np.array([0.5 * Le - d, 0.5 * Le + d]),
                      load_arm=(np.array([0.5 * Le - d, 0.5 * Le + d]) ** 2) / 2)
        N_mid = so.axial_force_at_points(mid, n_left, w, ax)
        slope = (N_mid[:, 1] - N_mid[:, 0]) / (2 * d)
        assert np.abs(slope - link.mass_per_length * (ax - w**2 * 0.5 * Le)).max() < 1e-6 * scale / Le


@pytest.mark.slow
@pytest.mark.parametrize("values", [{}, {"gravity.vector": [0.3, -9.81]}, {"ked.lumped_mass": False},
                                    {"ked.rotary_inertia": False}])
def test_axial_force_equals_the_full_fe_quasi_static_one(values):
    sc = paper_case().with_values(values)
    model = build_robot(sc, terms_from_section(sc.ked), modes=-1)
    motion = commanded_motion(sc, sc.integration_times()[::100])
    idx = np.arange(len(motion.t))
    frames = [frame_motion(g, motion, idx, model.gravity) for g in link_groups(model)]
    for exact, static in zip(axial_forces(model, motion, idx, frames),
                             quasi_static_axial_forces(model, motion, idx, frames)):
        assert np.abs(exact - static).max() < 1e-8 * np.abs(exact).max()


# --- the robot: ked2 --------------------------------------------------------------------------------

def test_order_two_adds_the_second_pass_and_order_one_ignores_its_switches():
    sc = paper_case().with_values(FAST)
    motion = commanded_motion(sc, sc.integration_times())
    first = simulate_motion(sc, motion)
    second = simulate_motion(sc, motion, order=2)
    off = sc.with_values({f"ked.{n}": False for n in SECOND_ORDER_TERMS})
    assert np.array_equal(simulate_motion(off, motion).z, first.z)
    assert np.allclose(simulate_motion(off, motion, order=2).z, first.z, rtol=0, atol=1e-15)
    change = np.abs(second.z - first.z).max(axis=0) / np.abs(first.z).max(axis=0)
    assert (change > 1e-3).all() and (change < 0.2).all()  # a correction, not a new answer
    for name in SECOND_ORDER_TERMS:
        other = simulate_motion(sc.with_values({f"ked.{name}": False}), motion, order=2)
        assert np.abs(other.z - second.z).max() > 1e-7 * np.abs(second.z).max(), name
    with pytest.raises(ValueError, match="order"):
        simulate_motion(sc, motion, order=3)


@pytest.fixture(scope="module")
def reference():
    return pytest.importorskip("reference_exudyn")


def test_paper_case_agrees_with_exudyn_within_2_percent(reference):
    sc = paper_case()
    d = discrepancies(ked_method.simulate(sc, order=2), reference.simulate(sc, links="ancf"), simulate_rigid(sc))
    print("ked2 paper-case discrepancy (%):", {k: round(100 * v, 3) for k, v in d.items()})
    for k, v in d.items():
        assert v < 0.02, (k, v)


def test_small_amplitude_case_no_worse_than_ked(reference):
    sc = paper_case().with_values(SMALL)
    ref, rigid = reference.simulate(sc, links="ancf"), simulate_rigid(sc)
    linear = discrepancies(ked_method.simulate(sc), ref, rigid)
    second = discrepancies(ked_method.simulate(sc, order=2), ref, rigid)
    print("small amplitude, ked / ked2 (%):", {k: (round(100 * linear[k], 3), round(100 * second[k], 3))
                                                for k in linear})
    for c in ("dx", "dy", "dphi"):
        for kind in ("peak", "l2"):
            assert second[f"{kind}_{c}"] <= linear[f"{kind}_{c}"], (kind, c)
