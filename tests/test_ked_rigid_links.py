"""KED with rigid passive links (`flexible = [true, false]` on RRR legs, SPEC section 10).

A rigid passive link is its FE model on the basis of its rigid-body motions, the translations of its
two ends interpolated linearly (`layout.rigid_basis`), with no strain energy; its rigid length ties
the elbow's translation along it to the platform joint's, so its leg's coordinates are [eta_a, nu]
(`constraints`), and ked2 carries the length to second order (`second_order.rigid_leg_terms`).

Checked: the rigid link's reduced matrices against the rigid rod's; the leg's kinematics keep the
link's length to third order and put the elbow at one point for both links; the static second-order
forcing against the gradient of the cubic part of the robot's potential energy with the exact
kinematics of the rigid link and of the platform (every new term, sign included); the first-order
axial constraint force tends to the rigid motion's N0 (the geometric stiffness's) as 1/E; the
compiled loop against the numpy path; stiff active links leave no platform error; the natural
frequencies, the gauges, the platform errors and the moments against exudyn-ancf (ked's dx, dy
within 10 %, ked2's every channel within 2 %); the Newton inverse played in the reference."""
import numpy as np
import pytest

from planar_robot.dynamics import driving_moments as rigid_driving
from planar_robot.kinematics import commanded_motion, inverse_kinematics
from planar_robot.scenario import load_scenario
from studies.study import ROBOTS

from cubic_energy import first_order_state, forcing_and_cubic_gradient, potential  # tests/ helper

ROBOT = ROBOTS / "3rrr_rigid_passive.toml"


def peak_and_l2(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The project's discrepancies of a against the reference b."""
    return abs(np.abs(a).max() - np.abs(b).max()) / np.abs(b).max(), np.linalg.norm(a - b) / np.linalg.norm(b)


def model_of(scenario, terms=None, modes=None):
    from ked_method.layout import build_robot, modes_of
    from ked_method.terms import terms_from_section

    return build_robot(scenario, terms_from_section(scenario.ked) if terms is None else terms,
                       modes_of(scenario) if modes is None else modes)


def one_rigid_leg(**values):
    """The paper's robot with leg 2's passive link rigid (legs 1 and 3 as in the paper): every
    kind of RRR leg in one robot."""
    legs = load_scenario(ROBOTS / "3rrr_paper.toml").values["robot"]["legs"]
    legs = [dict(leg) for leg in legs]
    legs[1]["flexible"] = [True, False]
    return load_scenario(ROBOT).with_values({"robot.legs": legs, **values})


def frozen_start(scenario):
    """The start pose as a motion at rest (no rate, no load)."""
    start = commanded_motion(scenario, np.array([0.0]))
    return inverse_kinematics(scenario.robot, start.t, start.pose, 0 * start.pose, 0 * start.pose)


def test_a_rigid_link_has_no_stiffness_and_the_mass_of_a_rigid_rod_with_end_masses():
    """In [u_r, v_r, u_t, v_t]: K = 0; M = the rod's consistent mass m/6 [[2, 1], [1, 2]] in u and
    in v, the end masses on each end's u and v, and the rotary inertia rho I L ((v_t - v_r)/L)^2."""
    s = load_scenario(ROBOT)
    lm = next(x for x in model_of(s).links if x.kind == "rigid")
    rl, L, m_end = lm.reduced, lm.reduced.link.length, s.robot.lumped_mass
    m, rho_i = s.links.mass_per_length * L, s.links.rotary_inertia_per_length
    expected = np.zeros((4, 4))
    for pair in ([0, 2], [1, 3]):
        expected[np.ix_(pair, pair)] = m / 6 * np.array([[2.0, 1.0], [1.0, 2.0]]) + m_end * np.eye(2)
    expected[np.ix_([1, 3], [1, 3])] += rho_i / L * np.array([[1.0, -1.0], [-1.0, 1.0]])
    assert rl.size == 4 and lm.n_boundary == 4 and not np.any(rl.K)
    assert np.allclose(rl.M, expected, rtol=1e-12, atol=1e-15 * m)


def test_the_rigid_leg_keeps_the_link_length_to_third_order_and_one_elbow():
    """y_r = T Q + c_r(Q) (c_r: ked2's offset, `rigid_leg_terms`): the rigid link's length
    |(L + u_t - u_r, v_t - v_r)| departs from L by O(Q^3) (without c_r by O(Q^2)); the elbow is
    one point, R_a y_a,tip = R_p y_r,root, at first order (T) and at second (c_a, c_r)."""
    from ked_method.constraints import frame_motion, rotation_transpose, transformation
    from ked_method.second_order import rigid_leg_terms, rigid_legs

    s = one_rigid_leg()
    model = model_of(s)
    motion = commanded_motion(s, np.array([0.3]))
    idx = np.array([0])
    la, lr = rigid_legs(model)[0]
    rng = np.random.default_rng(3)
    Q = 1e-3 * rng.standard_normal(model.size)
    Q[model.z_columns[2]] = 0.02
    zero = np.zeros((1, model.size))

    def state(lam):
        Qs = (lam * Q)[None]
        terms = rigid_leg_terms(model, la, lr, motion, idx, Qs, zero, zero)
        out = []
        for lm, c in ((la, terms.c_a[0]), (lr, terms.c_r[0])):
            a, w, e, _, _ = frame_motion([lm], motion, idx, model.gravity)
            y = transformation([lm], motion, idx, a, w, e)[0][0] @ Qs[0, lm.columns]
            R = rotation_transpose(a, w, e)[0][0].T
            out.append((y, np.r_[c[0], np.zeros(len(y) - len(c[0]))], R))
        return out

    L = lr.reduced.link.length

    def defect(y):
        return abs(np.hypot(L + y[2] - y[0], y[3] - y[1]) - L)

    first, second = [], []
    for lam in (1.0, 0.5):
        (ya, ca, Ra), (yr, cr, Rp) = state(lam)
        first.append(defect(yr))
        second.append(defect(yr + cr))
        assert np.allclose(Ra @ ya[:2], Rp @ yr[:2], rtol=0, atol=1e-14)          # one elbow, first order
        assert np.allclose(Ra @ ca[:2], Rp @ cr[:2], rtol=0, atol=1e-16)          # and its offset
    assert 3.5 < first[0] / first[1] < 4.5             # second order without the offset
    assert second[0] / second[1] > 7.5 and second[0] < 0.1 * first[0]   # third order with it


def test_static_forcing_of_a_rigid_leg_is_minus_the_gradient_of_the_cubic_energy():
    """The frozen robot with one rigid passive link (no load, so N0 = 0): ked2's second-order
    forcing equals minus the gradient of the cubic part of `potential` to 1e-6, and each of the rigid
    leg's terms (the elbow's offset s^2 / 2L, the axial constraint force on the link's rotation, the
    platform joint's offset along the link, the platform's curvature times the constraint force) is
    1e3 times that mismatch: any of them with its sign flipped breaks the equality."""
    from ked_method import second_order as so
    from ked_method.terms import SECOND_ORDER_TERMS, Terms

    sc = one_rigid_leg()
    model = model_of(sc, Terms())
    frozen = frozen_start(sc)
    Q1 = first_order_state(model)
    zero = np.zeros((1, model.size))
    # lam: the even part cancels the linear forces, whose round-off grows as 1 / lam (measured
    # mismatch 9e-6 at 1e-4, 1e-6 at 1e-3, 8e-9 at 1e-2: no truncation error of O(lam^2) there)
    f2, expected = forcing_and_cubic_gradient(model, frozen, Q1, potential, lam=1e-2)
    mismatch = np.linalg.norm(f2 - expected)
    assert mismatch < 1e-6 * np.linalg.norm(expected)
    la, lr = so.rigid_legs(model)[0]
    for name in SECOND_ORDER_TERMS:  # the rigid leg's own share of each term
        only = model_of(sc, Terms().without(*[n for n in SECOND_ORDER_TERMS if n != name]))
        part = so.rigid_leg_terms(only, *so.rigid_legs(only)[0], frozen, np.array([0]), Q1[None], zero, zero).forcing
        assert np.linalg.norm(part) > 1e3 * mismatch, name
    # the platform joint's offset carried along the rigid link to the elbow (platform_kinematics),
    # apart from the platform joint's own: its sign flipped breaks the equality too
    only = model_of(sc, Terms().without("foreshortening", "axial_force_on_slope", "constraint_curvature"))
    terms = so.rigid_leg_terms(only, *so.rigid_legs(only)[0], frozen, np.array([0]), Q1[None], zero, zero)
    assert np.abs(terms.sigma[0]).max() > 0 and np.abs(terms.c_a[0]).max() > 0


def test_the_axial_constraint_force_is_the_rigid_motions_plus_a_first_order_part():
    """Lambda1, the force of the linear solution conjugate to the elbow's translation along the
    rigid link (its axial constraint force), tends to the rigid motion's mean N0 along the link
    (the geometric stiffness of the linear model: ked2 adds only the difference) as 1/E."""
    from ked_method.second_order import rigid_leg_terms, rigid_legs
    from ked_method.simulation import reference_time_loop

    gaps = []
    for E in (2.1e13, 2.1e14):
        s = load_scenario(ROBOT).with_values({"trajectory.duration": 0.6, "links.youngs_modulus": E,
                                              "discretization.time_step": 1e-3, "discretization.output_step": 1e-3})
        model = model_of(s)
        motion = commanded_motion(s, s.integration_times())
        Q, V, A = reference_time_loop(model, motion, motion.t[1] - motion.t[0])
        idx = np.arange(len(motion.t))
        for la, lr in rigid_legs(model):
            r = rigid_leg_terms(model, la, lr, motion, idx, Q, V, A)
            assert np.abs(r.N0_mean).max() > 0.5   # N
            gaps.append(np.abs(r.Lambda1 - r.N0_mean).max() / np.abs(r.N0_mean).max())
    assert max(gaps[:3]) < 3e-3 and 8 < min(g / h for g, h in zip(gaps[:3], gaps[3:]))


@pytest.mark.slow
@pytest.mark.parametrize("values, terms, modes", [
    ({}, None, None),
    ({"gravity.vector": [0.0, -9.81], "damping.mass_proportional": 2.0}, ("coriolis", "shear"), 1),
    ({"trajectory.frequency": 3.0, "discretization.elements_per_link": 2}, ("geometric_stiffness", "tangential",
                                                                            "lumped_mass"), -1),
    ({}, ("foreshortening", "constraint_curvature"), 3),
    ({}, ("axial_force_on_slope", "platform_kinematics"), 2),
])
@pytest.mark.parametrize("order", [1, 2])
def test_the_compiled_loop_is_the_numpy_reference_on_rigid_passive_links(values, terms, modes, order):
    """The compiled loop (its own code for the rigid leg: T_b, the one-column elbow, the second
    pass's offset and curvature terms) against the numpy path, on the robot with one rigid leg
    among flexible ones, with terms off, under gravity (a load at rest) and with the full FE model;
    the moments too (`driving.driving_moments`, ked2's elbow offset included)."""
    from ked_method.simulation import simulate_motion
    from ked_method.terms import Terms
    from ked_numpy_path import numpy_path  # tests/ helper

    s = one_rigid_leg(**{"trajectory.duration": 0.3, "discretization.time_step": 1e-3,
                         "discretization.output_step": 1e-3, **values})
    t = Terms() if terms is None else Terms().without(*terms)
    model = model_of(s, t, modes)
    motion = commanded_motion(s, s.integration_times())
    sol = simulate_motion(s, motion, t, modes=modes, order=order)
    Q, tau = numpy_path(model, motion, order, s.ked.integrator)
    z = Q[:, model.z_columns]
    # to round-off, as `test_ked_kernel` (the full FE model's stiff axial coordinates: 2e-10 measured)
    assert np.abs(sol.z - z).max() <= 1e-9 * np.abs(z).max()
    assert np.abs(sol.Q - Q).max() <= 1e-9 * np.abs(Q).max()
    assert np.abs(sol.tau - tau).max() <= 1e-9 * np.abs(tau).max()


@pytest.mark.parametrize("order", [1, 2])
def test_stiff_active_links_leave_no_platform_error(order):
    """With the active links made very stiff the robot is the rigid one: the platform errors of the
    rigid-passive robot vanish as 1/E (nothing else in it deforms)."""
    from ked_method.simulation import simulate_motion

    s = load_scenario(ROBOT).with_values({"trajectory.duration": 0.3})
    motion = commanded_motion(s, s.integration_times())
    flexible = simulate_motion(s, motion, order=order)
    E0, E = s.links.youngs_modulus, 1e16
    stiff = simulate_motion(s.with_values({"links.youngs_modulus": E}), motion, order=order)
    assert np.abs(stiff.z).max() < 2 * E0 / E * np.abs(flexible.z).max()


def test_frequencies_against_exudyn_ancf():
    """Motors locked: the first six modes (the active links' first and second bending on the
    rigid passive links) within 0.3 % of exudyn-ancf's (measured: 0.009 % and 0.15 %)."""
    from ked_method.modes import natural_frequencies
    from reference_exudyn import natural_frequencies as reference_frequencies

    s = load_scenario(ROBOT)
    ked = natural_frequencies(s, count=6)
    ref = reference_frequencies(s, links="ancf", count=6)
    assert np.all(np.abs(ked / ref - 1.0) < 0.003), (ked, ref)


@pytest.fixture(scope="module")
def runs():
    """ked, ked2 and exudyn-ancf on the rigid-passive 3-RRR (full 1.5 s: the gates' runs)."""
    from studies.models import run_model

    s = load_scenario(ROBOT)
    return s, {m: run_model(m, s) for m in ("ked", "ked2", "exudyn-ancf")}


@pytest.mark.slow
def test_ked_within_ten_per_cent_and_ked2_within_two_in_every_channel(runs):
    """The gates: ked's peak dx, dy within 10 % of exudyn-ancf; ked2's dx, dy, dphi and the
    oscillating part of the moments, peak and relative L2, within 2 % (measured: at most 0.6 %)."""
    s, r = runs
    ref = r["exudyn-ancf"]
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    for k in range(2):
        assert peak_and_l2(r["ked"].errors[:, k], ref.errors[:, k])[0] < 0.10, k
    for k in range(3):
        assert max(peak_and_l2(r["ked2"].errors[:, k], ref.errors[:, k])) < 0.02, k
    for i in range(3):
        assert max(peak_and_l2(r["ked2"].tau[:, i] - rigid[:, i], ref.tau[:, i] - rigid[:, i])) < 0.02, i


@pytest.mark.slow
def test_a_rigid_link_has_no_gauge_and_the_active_links_agree_with_the_reference(runs):
    """The gauges of the active links only (a rigid link has none); ked2's within 1 % of
    exudyn-ancf's, peak and L2 (measured: at most 0.1 %), ked's within 3 %."""
    _, r = runs
    ref = r["exudyn-ancf"]
    names = ["w_1_1", "w_2_1", "w_3_1", "eps_1_1", "eps_2_1", "eps_3_1"]
    assert list(r["ked2"].gauges) == names == list(ref.gauges)
    for name in names:
        assert max(peak_and_l2(r["ked2"].gauges[name], ref.gauges[name])) < 0.01, name
        assert max(peak_and_l2(r["ked"].gauges[name], ref.gauges[name])) < 0.03, name


@pytest.mark.slow
def test_the_newton_inverse_with_ked2_cuts_the_reference_errors(runs):
    """The joint motion of the Newton inverse (ked2), played in exudyn-ancf: peak errors cut 300x
    in dx and dy, 100x in dphi against the rigid inverse kinematics' command (measured: 1139x,
    1219x, 225x)."""
    from ked_method.newton_krylov import newton_krylov_method
    from studies.models import run_model

    s, r = runs
    result = newton_krylov_method(s, model="ked2")
    assert result.converged
    after = run_model("exudyn-ancf", s, result.joint_motion())
    for k, factor in enumerate((300, 300, 100)):
        assert np.abs(r["exudyn-ancf"].errors[:, k]).max() > factor * np.abs(after.errors[:, k]).max(), k
