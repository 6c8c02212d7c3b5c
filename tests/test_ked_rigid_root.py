"""KED with a rigid link from a point of prescribed motion to the platform (SPEC section 10): a PRR
leg's rigid link (`flexible = [false]`) and an all-rigid RRR leg (`flexible = [false, false]`).

Such a leg adds no elastic coordinate: its link (kind rigid_pinned, `layout`) is a constraint on
the platform's z, |L e + d_C| = L with its root B prescribed, i.e. G z = 0 to first order and
G z = -sigma(z1) to second (`second_order.constraint_terms`). KED integrates on the constraints'
null space, z = N(t) zeta + z_p (`constraints.null_space_map`, coordinate partitioning); the
driving force carries the link's axial constraint force, the multiplier (`driving.pinned_drives`).

Checked: the compiled loop against the numpy path (terms off, under gravity, with the full FE
model); the second-order constraint keeps the link's length to third order; the linear model's
axial constraint force tends to the rigid motion's N0 as 1/E; the natural frequencies, the
platform errors, the driving forces' oscillating part and the gauges against exudyn-ancf on the
two test robots (tests/robots: the mixed robot with its PRR leg's link rigid, the paper's robot
with leg 1 all rigid); the Newton inverse (ked2) played in the reference. On a third robot with two
rigid links to the platform beside an active link on a rigid link (tests/robots/two_rigid_links):
the compiled loop against the numpy path, and the driving forces against the rigid inverse
dynamics as the links are stiffened (the multipliers of two constraints)."""
from pathlib import Path

import numpy as np
import pytest

from planar_robot.dynamics import driving_moments as rigid_driving
from planar_robot.kinematics import commanded_motion
from planar_robot.scenario import load_scenario

TESTS = Path(__file__).resolve().parent
ROBOTS = {"mixed_rigid_prr": TESTS / "robots" / "mixed_rigid_prr.toml",
          "3rrr_rigid_leg": TESTS / "robots" / "3rrr_rigid_leg.toml"}
# two constraints on z (leg 1 all rigid, leg 3's PRR link rigid) and leg 2's active link on a rigid
# link: checked against the numpy path and the rigid dynamics only (no reference gates)
TWO_RIGID = TESTS / "robots" / "two_rigid_links.toml"


def peak_and_l2(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The project's discrepancies of a against the reference b."""
    return abs(np.abs(a).max() - np.abs(b).max()) / np.abs(b).max(), np.linalg.norm(a - b) / np.linalg.norm(b)


def model_of(scenario, terms=None, modes=None):
    from ked_method.layout import build_robot, modes_of
    from ked_method.terms import terms_from_section

    return build_robot(scenario, terms_from_section(scenario.ked) if terms is None else terms,
                       modes_of(scenario) if modes is None else modes)


def test_the_rigid_link_is_a_constraint_row_and_no_coordinate():
    """The rigid link to the platform adds no coordinate (its columns are z alone) and is its FE
    model on its rigid-body motions (no stiffness); an all-rigid RRR leg has no link model for its
    active link (its motion is prescribed) and no motor moment from a root curvature."""
    for name, chain in (("mixed_rigid_prr", 2), ("3rrr_rigid_leg", 0)):
        model = model_of(load_scenario(ROBOTS[name]))
        legs = [lm for lm in model.links if lm.chain == chain]
        assert [lm.kind for lm in legs] == ["rigid_pinned"]
        assert list(legs[0].columns) == list(model.z_columns) and not np.any(legs[0].reduced.K)
        assert model.root_curvature[chain] is None and model.bending_stiffness[chain] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name", [*ROBOTS, "two_rigid_links"])
@pytest.mark.parametrize("values, terms, modes", [
    ({}, None, None),
    ({"gravity.vector": [0.0, -9.81], "damping.mass_proportional": 2.0}, ("coriolis", "shear"), 1),
    ({"trajectory.frequency": 3.0, "discretization.elements_per_link": 2}, ("tangential", "lumped_mass"), -1),
    ({}, ("foreshortening", "constraint_curvature"), 3),
    ({}, ("axial_force_on_slope", "platform_kinematics", "geometric_stiffness"), 2),
])
@pytest.mark.parametrize("order", [1, 2])
def test_the_compiled_loop_is_the_numpy_reference_on_rigid_links_to_the_platform(name, values, terms, modes, order):
    """The compiled loop (its null space of the constraints, the composed T_b, the platform on
    zeta, the dependent components of z, the second pass's z_p and constraint forces) against the
    numpy path, terms on and off, under gravity (a load at rest) and with the full FE model; the
    driving forces too (`driving.pinned_drives`: the constraint force of the rigid link)."""
    from ked_method.simulation import simulate_motion
    from ked_method.terms import Terms
    from ked_numpy_path import numpy_path  # tests/ helper

    path = ROBOTS.get(name, TWO_RIGID)
    s = load_scenario(path).with_values({"trajectory.duration": 0.3, "discretization.time_step": 1e-3,
                                                "discretization.output_step": 1e-3, **values})
    t = Terms() if terms is None else Terms().without(*terms)
    model = model_of(s, t, modes)
    motion = commanded_motion(s, s.integration_times())
    sol = simulate_motion(s, motion, t, modes=modes, order=order)
    Q, tau = numpy_path(model, motion, order, s.ked.integrator)
    z = Q[:, model.z_columns]
    # to round-off (measured 3e-12 on Q; the forces, from the residual of stiff links, 3e-10, and
    # 1.1e-8 with the full FE model, whose axial stiffness amplifies Q's round-off there)
    assert np.abs(sol.z - z).max() <= 1e-9 * np.abs(z).max()
    assert np.abs(sol.Q - Q).max() <= 1e-9 * np.abs(Q).max()
    assert np.abs(sol.tau - tau).max() <= (1e-7 if modes == -1 else 1e-8) * np.abs(tau).max()


def test_the_constraint_keeps_the_rigid_links_length_to_third_order():
    """z1 on the first-order constraint (z1 = N zeta) and z2 = z_p of `constraint_terms`: the rigid
    link's length |L e + d_C| with the exact platform joint d_C = [dx, dy] + (R(eps) - I)(C_j - P)
    departs from L by O(z^2) with z1 alone and by O(z^3) with z1 + z2 (both parts of sigma: the
    link's rotation s^2 / 2L and the platform joint's offset; either sign flipped breaks it)."""
    from ked_method.constraints import constrained_links, dependent_columns, null_space_map
    from ked_method.second_order import constraint_terms

    for name in ROBOTS:
        s = load_scenario(ROBOTS[name])
        model = model_of(s)
        motion = commanded_motion(s, np.array([0.0, 0.4]))
        idx = np.array([1])
        dep = dependent_columns(model, motion)
        pm = null_space_map(model, motion, idx, dep)
        zeta = np.array([2e-4, -1.5e-4, 3e-3])
        lm = constrained_links(model)[0]
        i = lm.chain
        b = motion.beta[1, i]
        e = np.array([np.cos(b), np.sin(b)])
        L = lm.reduced.link.length
        arm = motion.vertex[1, i] - motion.pose[1, :2]

        def defect(z):
            rot = np.array([[np.cos(z[2]) - 1, -np.sin(z[2])], [np.sin(z[2]), np.cos(z[2]) - 1]])
            return abs(np.linalg.norm(L * e + z[:2] + rot @ arm) - L)

        first, second = [], []
        for lam in (1.0, 0.5):
            z1 = pm.N[0][0] @ (lam * zeta)
            Q = np.zeros((1, model.size))
            Q[0, model.z_columns] = z1
            zp = constraint_terms(model, motion, idx, Q, 0 * Q, 0 * Q, dep).zp[0][0]
            first.append(defect(z1))
            second.append(defect(z1 + zp))
        assert 3.5 < first[0] / first[1] < 4.5, name          # second order without z_p
        assert second[0] / second[1] > 7.5 and second[0] < 0.05 * first[0], name   # third with it


def test_the_axial_constraint_force_is_the_rigid_motions_plus_a_first_order_part():
    """Lambda1, the rigid link's axial force in the linear solution (the constraint's multiplier,
    tension positive), tends to the rigid motion's mean N0 along the link as 1/E (the links
    stiffened: nothing else deforms); a sign flip of the multiplier is off by twice N0."""
    from ked_method.constraints import dependent_columns
    from ked_method.second_order import constraint_terms
    from ked_method.simulation import reference_time_loop

    gaps = []
    for E in (2.1e13, 2.1e14):
        s = load_scenario(ROBOTS["mixed_rigid_prr"]).with_values({
            "trajectory.duration": 0.6, "links.youngs_modulus": E, "discretization.time_step": 1e-3,
            "discretization.output_step": 1e-3})
        model = model_of(s)
        motion = commanded_motion(s, s.integration_times())
        Q, V, A = reference_time_loop(model, motion, motion.t[1] - motion.t[0])
        ct = constraint_terms(model, motion, np.arange(len(motion.t)), Q, V, A, dependent_columns(model, motion))
        assert np.abs(ct.N0_mean).max() > 0.5   # N
        gaps.append(np.abs(ct.Lambda1 - ct.N0_mean).max() / np.abs(ct.N0_mean).max())
    assert gaps[0] < 3e-3 and gaps[0] / gaps[1] > 8


@pytest.mark.parametrize("order", [1, 2])
def test_two_rigid_links_to_the_platform_carry_the_rigid_driving_forces_when_stiffened(order):
    """Two rigid links from points of prescribed motion (an all-rigid RRR leg, a rigid PRR link:
    two multipliers, G^T lambda = E_z on two dependent components of z) beside a flexible active
    link on a rigid link. With every link 10^4 times stiffer than steel the robot is rigid: each
    leg's driving force (the motors' moments, the slider's force, each carrying its rigid link's
    constraint force) is the rigid inverse dynamics' to 1e-3 of its peak (measured at most 1.0e-4,
    on leg 2), and the gap closes as E grows (measured 6.4e-4 ... 1.2e-3 at 100 times steel)."""
    from ked_method.simulation import simulate_motion

    gaps = []
    for E in (2.1e13, 2.1e15):
        s = load_scenario(TWO_RIGID).with_values({"trajectory.duration": 0.6, "links.youngs_modulus": E})
        motion = commanded_motion(s, s.integration_times())
        tau, rigid = simulate_motion(s, motion, order=order).tau, rigid_driving(s, motion)
        gaps.append(np.abs(tau - rigid).max(axis=0) / np.abs(rigid).max(axis=0))
    assert np.all(gaps[1] < 1e-3), gaps[1]
    assert np.all(gaps[0] > 5 * gaps[1]), gaps


@pytest.mark.parametrize("name", list(ROBOTS))
def test_frequencies_against_exudyn_ancf(name):
    """Actuators locked: the first six modes within 0.5 % of exudyn-ancf's (measured at most 0.16 %)."""
    from ked_method.modes import natural_frequencies
    from reference_exudyn import natural_frequencies as reference_frequencies

    s = load_scenario(ROBOTS[name])
    ked = natural_frequencies(s, count=6)
    ref = reference_frequencies(s, links="ancf", count=6)
    assert np.all(np.abs(ked / ref - 1.0) < 0.005), (ked, ref)


@pytest.fixture(scope="module")
def runs():
    """ked, ked2 (and ked2 with the full FE model) and exudyn-ancf on both robots (full 1.5 s)."""
    from studies.models import run_model

    out = {}
    for name, path in ROBOTS.items():
        s = load_scenario(path)
        out[name] = (s, {m: run_model(m, s) for m in ("ked", "ked2", "exudyn-ancf")}
                     | {"ked2-full": run_model("ked2", s.with_values({"ked.modes_per_link": -1}))})
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ROBOTS))
def test_ked_within_ten_per_cent_and_ked2_within_two_in_every_channel(runs, name):
    """The gates: ked's peak dx, dy within 10 % of exudyn-ancf; ked2's dx, dy, dphi and the
    oscillating part of the driving forces (the rigid link's leg: its slider's force or its
    motor's moment, the constraint force included), peak and relative L2, within 2 % (measured at
    most 1.8 %)."""
    s, r = runs[name]
    ref = r["exudyn-ancf"]
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    for k in range(2):
        assert peak_and_l2(r["ked"].errors[:, k], ref.errors[:, k])[0] < 0.10, k
    for k in range(3):
        assert max(peak_and_l2(r["ked2"].errors[:, k], ref.errors[:, k])) < 0.02, k
    for i in range(3):
        assert max(peak_and_l2(r["ked2"].tau[:, i] - rigid[:, i], ref.tau[:, i] - rigid[:, i])) < 0.02, i


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ROBOTS))
def test_no_gauge_on_a_rigid_link_and_the_flexible_links_agree_with_the_reference(runs, name):
    """The gauges of the flexible links only; the active links' mid-span deflections in ked2 within
    2 % (measured at most 0.2 %). The passive links' (5-6 um, pinned at both ends) need more than
    the default two fixed-interface modes (ked2 1.6-2.5 % in L2, as on the paper case): with the
    full FE model within 2 % (measured at most 0.33 %; exudyn-ancf's are converged, 0.01 % from 4 to
    16 elements)."""
    s, r = runs[name]
    ref = r["exudyn-ancf"]
    flexible = [(i + 1, j + 1) for i, leg in enumerate(s.robot.legs) for j, f in enumerate(leg.flexible) if f]
    assert list(r["ked2"].gauges) == list(ref.gauges) == [f"w_{i}_{j}" for i, j in flexible] + [
        f"eps_{i}_{j}" for i, j in flexible]
    for i, j in flexible:
        w = f"w_{i}_{j}"
        if j == 1 and s.robot.legs[i - 1].kind == "RRR":
            assert max(peak_and_l2(r["ked2"].gauges[w], ref.gauges[w])) < 0.02, w
        assert max(peak_and_l2(r["ked2-full"].gauges[w], ref.gauges[w])) < 0.02, w


@pytest.mark.slow
def test_the_newton_inverse_with_ked2_cuts_the_reference_errors():
    """The joint motion of the Newton inverse (ked2) on the mixed robot with its rigid PRR link,
    played in exudyn-ancf: its peak errors cut 300x in dx, dy and 100x in dphi against the rigid
    inverse kinematics' command (measured 583x, 599x, 407x)."""
    from ked_method.newton_krylov import newton_krylov_method
    from studies.models import run_model

    s = load_scenario(ROBOTS["mixed_rigid_prr"])
    result = newton_krylov_method(s, model="ked2")
    assert result.converged
    before, after = run_model("exudyn-ancf", s), run_model("exudyn-ancf", s, result.joint_motion())
    for k, factor in enumerate((300, 300, 100)):
        assert np.abs(before.errors[:, k]).max() > factor * np.abs(after.errors[:, k]).max(), k
