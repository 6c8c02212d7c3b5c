"""The rigid robot on any legs, checked independently of `planar_robot`'s own formulas.

The reference here is written from the description alone (`Leg` fields, SPEC section 10), in
another formulation than `planar_robot.kinematics` and `planar_robot.dynamics`:

- positions by closed-form geometry (an RRR elbow as the intersection of two circles, a PRR
  slider as the nearer or farther of the rail's two points at the link's length from C), with no
  link angles;
- rates from the time derivatives of the one constraint |C - B|^2 = l^2 per leg (vectors only:
  q' = (C - B) . C' / ((C - B) . B_q), and the same with the acceleration terms);
- inertia by the end points of each rigid uniform rod: its virtual work is
  m [a1 . d1 / 3 + (a1 . d2 + a2 . d1) / 6 + a2 . d2 / 3] (the rod's accelerations and virtual
  displacements are affine along it), point masses at the joints, the platform's m_P and I_P;
- the driving forces from the virtual work of three independent virtual platform motions:
  sum_i tau_i dq_i = sum_b (inertia - gravity) . d r_b for each.

It shares nothing with `driving_moments` but the nominal trajectory (the input) and the
description's numbers. Being analytic it is exact up to round-off, so the comparison can hold
to 1e-9 of each leg's peak force (measured: at most 4.3e-15, the 3-PRR and the mixed robot, with and
without gravity), which finite differences of positions alone cannot reach for accelerations
(8th order on a 2 ms grid: 1e-12 to 2e-10 of them). Those differences check the reference's own
accelerations instead, so that nothing in it rests on a derivation alone.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from legs_toml import ROBOTS, example  # tests/ helper
from planar_robot.dynamics import driving_moments, kinetic_energy, potential_energy, simulate_rigid
from planar_robot.joint_motion import JointMotion, leg_columns, read_joint_motion
from planar_robot.kinematics import (
    commanded_motion, forward_kinematics, inverse_kinematics, motion_from_joints, singularity_margins,
)
from planar_robot.scenario import load_scenario, paper_case, scenario_from_dict
from planar_robot.trajectory import nominal_pose
from studies.cli import main

GRAVITY = [0.3, -9.81]


def e(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def rot(v, phi):
    """R(phi) v for v (2,) and phi (n,) -> (n, 2)."""
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    return np.column_stack([c[:, 0] * v[0] - s[:, 0] * v[1], s[:, 0] * v[0] + c[:, 0] * v[1]])


def rowdot(a, b):
    return np.sum(a * b, axis=-1)


def rowcross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def perp(v):
    """J v (rotation by +90 degrees), row-wise."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


# --- the independent reference -----------------------------------------------------------------

def reference_legs(scenario, pose, pose_d, pose_dd):
    """Per leg, from the description and the platform motion (n,3): a dict of C, C', C'', B, B',
    B'', q, q', q'' (n,...), the joint axis B_q (n,2) and the arm R c (n,2)."""
    r = scenario.robot
    rho = r.platform_side / math.sqrt(3.0)
    P, Pd, Pdd = pose[:, :2], pose_d[:, :2], pose_dd[:, :2]
    phi, w, al = pose[:, 2], pose_d[:, 2:3], pose_dd[:, 2:3]
    legs = []
    for leg in r.legs:
        arm = rot(rho * e(math.radians(leg.platform_vertex_angle_deg)), phi)
        C, Cd, Cdd = P + arm, Pd + w * perp(arm), Pdd + al * perp(arm) - w**2 * arm
        base = np.array(leg.base, dtype=float)
        if leg.kind == "PRR":
            l = leg.link_lengths[0]
            d = e(math.radians(leg.rail_angle_deg))
            rel = C - base
            along, across = rel @ d, rowcross(d[None], rel)
            q = along + leg.branch * np.sqrt(l**2 - across**2)
            B = base + q[:, None] * d
            axis = np.broadcast_to(d, B.shape)
        else:
            l1, l2 = leg.link_lengths
            rel = C - base
            D = np.linalg.norm(rel, axis=1)
            u = rel / D[:, None]
            x = (l1**2 - l2**2 + D**2) / (2.0 * D)
            B = base + x[:, None] * u + leg.branch * np.sqrt(l1**2 - x**2)[:, None] * perp(u)
            q = np.unwrap(np.arctan2(B[:, 1] - base[1], B[:, 0] - base[0]))
            axis = perp(B - base)  # dB/dtheta
        link = C - B
        q_d = rowdot(link, Cd) / rowdot(link, axis)
        Bd = q_d[:, None] * axis
        # |C - B|^2 = l^2 twice differentiated: |C' - B'|^2 + (C - B) . (C'' - B'') = 0,
        # B'' = q'' B_q + (RRR) -theta'^2 (B - A)
        curvature = np.zeros_like(B) if leg.kind == "PRR" else -q_d[:, None] ** 2 * (B - base)
        q_dd = (rowdot(Cd - Bd, Cd - Bd) + rowdot(link, Cdd - curvature)) / rowdot(link, axis)
        Bdd = q_dd[:, None] * axis + curvature
        legs.append(dict(C=C, Cd=Cd, Cdd=Cdd, B=B, Bd=Bd, Bdd=Bdd, q=q, q_d=q_d, q_dd=q_dd, axis=axis, arm=arm))
    return legs


def rod_work(m, a1, a2, d1, d2):
    """Virtual work of a rigid uniform rod's inertia forces: the integral of m a . d over its length."""
    return m * (rowdot(a1, d1) / 3.0 + (rowdot(a1, d2) + rowdot(a2, d1)) / 6.0 + rowdot(a2, d2) / 3.0)


def reference_forces(scenario, pose, pose_d, pose_dd):
    """Driving forces (n,3) by the virtual work of three virtual platform motions (X, Y, phi)."""
    r = scenario.robot
    g = np.asarray(scenario.gravity.vector, dtype=float)
    legs = reference_legs(scenario, pose, pose_d, pose_dd)
    n = len(pose)
    lumped = r.lumped_mass
    work, dq = np.zeros((n, 3)), np.zeros((n, 3, 3))
    zero = np.zeros((n, 2))
    for k in range(3):
        dP = np.zeros((n, 2))
        dphi = np.zeros(n)
        if k < 2:
            dP[:, k] = 1.0
        else:
            dphi[:] = 1.0
        W = r.platform_mass * rowdot(pose_dd[:, :2] - g, dP) + r.platform_inertia * pose_dd[:, 2] * dphi
        for i, (leg, x) in enumerate(zip(r.legs, legs)):
            dC = dP + dphi[:, None] * perp(x["arm"])
            link = x["C"] - x["B"]
            dq[:, k, i] = rowdot(link, dC) / rowdot(link, x["axis"])
            dB = dq[:, k, i][:, None] * x["axis"]
            # each link: its rod (gravity on its centre) and the lumped masses at both its ends
            rods = [(leg.links[-1], leg.link_lengths[-1], x["Bdd"], x["Cdd"], dB, dC)]
            if leg.kind == "RRR":
                rods.append((leg.links[0], leg.link_lengths[0], zero, x["Bdd"], zero, dB))  # A at rest
            for section, length, a1, a2, d1, d2 in rods:
                m = section.density * section.width * section.height * length
                W += rod_work(m, a1, a2, d1, d2) - m * rowdot(g[None], 0.5 * (d1 + d2))
                W += lumped * (rowdot(a1 - g, d1) + rowdot(a2 - g, d2))
            if leg.kind == "PRR":
                W += leg.slider_mass * rowdot(x["Bdd"] - g, dB)
        work[:, k] = W
    return np.linalg.solve(dq, work[..., None])[..., 0]


def central(f, t, h, order=8):
    """Central difference of order 6 or 8 of f (array-valued, vectorised over t) at t."""
    weights = {6: [-1 / 60, 3 / 20, -3 / 4, 0.0, 3 / 4, -3 / 20, 1 / 60],
               8: [1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280]}[order]
    half = len(weights) // 2
    return sum(wk * f(t + (k - half) * h) for k, wk in enumerate(weights) if wk) / h


def relative(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def on(scenario, t):
    return nominal_pose(scenario.trajectory, np.asarray(t, dtype=float))


@pytest.fixture(scope="module", params=["3prr", "mixed"])
def robot_case(request):
    return load_scenario(ROBOTS / f"{request.param}.toml")


# instants of the ramp and of the steady circle, each away from the ramp's end (t = 0.5 s, where
# the trajectory's fourth derivative jumps) by more than a difference stencil
RAMP, STEADY = np.linspace(0.05, 0.45, 81), np.linspace(0.55, 1.45, 181)
T = np.concatenate([RAMP, STEADY])


# --- (a) driving forces ---------------------------------------------------------------------------

def test_the_reference_accelerations_are_those_of_its_positions(robot_case):
    """The reference's rates against 8th-order central differences of its own positions: the
    reference rests on its closed-form positions."""
    h = 2e-3

    def field(name):
        return lambda t: np.stack([x[name] for x in reference_legs(robot_case, *on(robot_case, t))], 1)

    for pos, rate in (("B", "Bd"), ("Bd", "Bdd"), ("q", "q_d"), ("q_d", "q_dd")):
        assert relative(central(field(pos), T, h), field(rate)(T)) < 1e-9, rate


@pytest.mark.parametrize("gravity", [[0.0, 0.0], GRAVITY])
def test_driving_forces_match_an_independent_virtual_work(robot_case, gravity):
    """`driving_moments` (forces along the rails of the PRR legs, moments of the RRR legs) against
    the reference's virtual work, along the whole trajectory, with and without gravity."""
    sc = robot_case.with_values({"gravity.vector": gravity})
    t = sc.output_times()
    tau = driving_moments(sc, commanded_motion(sc, t))
    ref = reference_forces(sc, *on(sc, t))
    for i in range(3):
        scale = np.abs(ref[:, i]).max()
        assert scale > 1e-3  # every leg works: a force or moment to compare
        assert np.abs(tau[:, i] - ref[:, i]).max() < 1e-9 * scale, i
    assert np.array_equal(simulate_rigid(sc).tau, tau)  # the `rigid` model's channels


def test_the_reference_sees_the_slider_mass(robot_case):
    """A heavier slider changes the reference's forces of the PRR legs as it changes the module's:
    the comparison above is not blind to the slider's mass."""
    doc = example("3prr" if robot_case.robot.prismatic.all() else "mixed")
    for leg in doc["robot"]["legs"]:
        if leg["kind"] == "PRR":
            leg["slider_mass"] = 1.0
    heavy = scenario_from_dict(doc)
    t = heavy.output_times()
    tau, ref = driving_moments(heavy, commanded_motion(heavy, t)), reference_forces(heavy, *on(heavy, t))
    light = reference_forces(robot_case, *on(robot_case, t))
    prr = heavy.robot.prismatic
    assert relative(ref[:, prr], light[:, prr]) > 0.1
    assert relative(tau, ref) < 1e-9


# --- (b) PRR inverse kinematics -------------------------------------------------------------------

def test_prr_loop_closure_and_slider_on_its_rail(robot_case):
    r = robot_case.robot
    m = commanded_motion(robot_case, robot_case.output_times())
    assert np.abs(np.linalg.norm(m.vertex - m.elbow, axis=-1) - r.distal_lengths).max() < 1e-14
    for i, leg in enumerate(r.legs):
        if leg.prismatic:
            d = e(math.radians(leg.rail_angle_deg))
            assert np.abs(m.elbow[:, i] - (np.array(leg.base) + m.joint[:, i, None] * d)).max() < 1e-15
        else:
            assert np.abs(np.linalg.norm(m.elbow[:, i] - leg.base, axis=-1) - leg.link_lengths[0]).max() < 1e-14


def test_prr_branch_plus_one_is_the_larger_slider_solution():
    """Both solutions s = (C - R0) . d +- sqrt(l^2 - ((C - R0) x d)^2): the 3-PRR's branch -1 takes
    the smaller, the same robot with branch +1 the larger."""
    sc = load_scenario(ROBOTS / "3prr.toml")
    t = sc.output_times()
    pose, vel, acc = on(sc, t)
    doc = example("3prr")
    for leg in doc["robot"]["legs"]:
        leg["branch"] = 1
    flipped = scenario_from_dict(doc, check_motion=False)
    s_minus = inverse_kinematics(sc.robot, t, pose, vel, acc).joint
    s_plus = inverse_kinematics(flipped.robot, t, pose, vel, acc).joint
    for i, leg in enumerate(sc.robot.legs):
        C = pose[:, :2] + rot(sc.robot.circumradius * e(math.radians(leg.platform_vertex_angle_deg)), pose[:, 2])
        d = e(math.radians(leg.rail_angle_deg))
        rel = C - np.array(leg.base)
        root = np.sqrt(0.2**2 - rowcross(d[None], rel) ** 2)
        assert root.min() > 0.05  # two distinct solutions all along
        assert np.abs(s_minus[:, i] - (rel @ d - root)).max() < 1e-15
        assert np.abs(s_plus[:, i] - (rel @ d + root)).max() < 1e-15
    assert np.all(s_plus > s_minus)


@pytest.mark.parametrize("pos, rate", [
    ("joint", "joint_d"), ("joint_d", "joint_dd"), ("elbow", "elbow_d"), ("elbow_d", "elbow_dd"),
    ("beta", "beta_d"), ("beta_d", "beta_dd"), ("vertex", "vertex_d"),
])
def test_prr_rates_match_central_differences(robot_case, pos, rate):
    h = 2e-3

    def field(t):
        return getattr(commanded_motion(robot_case, t), pos)

    analytic = getattr(commanded_motion(robot_case, T), rate)
    assert relative(central(field, T, h), analytic) < 1e-9


def test_prr_rates_equal_the_reference(robot_case):
    """The module's slider (and RRR angle) rates equal the reference's vector formulas."""
    t = T
    m = commanded_motion(robot_case, t)
    ref = reference_legs(robot_case, *on(robot_case, t))
    for name, mine in (("q", m.joint), ("q_d", m.joint_d), ("q_dd", m.joint_dd), ("B", m.elbow), ("Bdd", m.elbow_dd)):
        theirs = np.stack([x[name] for x in ref], 1)
        assert relative(mine, theirs) < 1e-12, name


def test_forward_kinematics_inverts_inverse_kinematics(robot_case):
    m = commanded_motion(robot_case, robot_case.output_times())
    guess = m.pose + np.array([2e-3, -2e-3, 0.01])
    assert np.abs(forward_kinematics(robot_case.robot, m.joint, guess) - m.pose).max() < 1e-12
    again = motion_from_joints(robot_case.robot, m.t, m.joint, m.joint_d, m.joint_dd, m.pose + 1e-3)
    for name in ("pose", "pose_d", "pose_dd", "beta_dd", "vertex_dd", "elbow_dd"):
        assert relative(getattr(again, name), getattr(m, name)) < 1e-9, name


def test_a_joint_motion_file_with_slider_columns_round_trips_and_drives_the_same_pose(robot_case, tmp_path):
    sc = robot_case
    t = sc.output_times()
    m = commanded_motion(sc, t)
    names = tuple(leg_columns(sc.robot))
    expected = ("t",) + tuple(f"{'s' if leg.prismatic else 'theta'}_{i + 1}" for i, leg in enumerate(sc.robot.legs))
    assert names == expected
    JointMotion(t, m.joint, names).write_csv(tmp_path / "joints.csv")
    header = (tmp_path / "joints.csv").read_text().splitlines()[0]
    assert header == ",".join(expected)
    back = read_joint_motion(tmp_path / "joints.csv")
    assert back.names == expected
    # exactly the numbers written (11 significant digits), nothing lost in between
    assert np.array_equal(back.theta, np.vectorize(lambda x: float(f"{x:.10e}"))(m.joint))
    assert np.array_equal(back.t, np.vectorize(lambda x: float(f"{x:.10e}"))(t))
    driven = commanded_motion(sc, t, back)
    assert np.abs(driven.pose - m.pose).max() < 1e-9
    assert np.abs(driven.joint - back.theta).max() < 1e-15  # the file's samples drive the legs (the spline through them)
    inner = slice(20, -20)  # the spline's end conditions differ from the true rates at the ends
    assert relative(driven.pose_d[inner], m.pose_d[inner]) < 1e-4


def test_a_joint_motion_file_of_another_robot_is_refused(robot_case, tmp_path):
    from planar_robot.errors import ScenarioError

    paper = paper_case()
    m = commanded_motion(paper, paper.output_times())
    JointMotion(m.t, m.theta).write_csv(tmp_path / "joints.csv")  # theta1, theta2, theta3
    with pytest.raises(ScenarioError, match="do not match this robot's legs; expected t, "):
        commanded_motion(robot_case, m.t, read_joint_motion(tmp_path / "joints.csv"))


# --- (c) the paper's 3-RRR written as legs ----------------------------------------------------------

def test_the_paper_robot_as_legs_is_the_empty_scenario_bit_for_bit(tmp_path):
    legs, empty = load_scenario(ROBOTS / "3rrr_paper.toml"), paper_case()
    assert legs.to_dict() == empty.to_dict()  # the same cache key too
    a, b = simulate_rigid(legs), simulate_rigid(empty)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.errors, b.errors) and np.array_equal(a.tau, b.tau)
    (tmp_path / "empty.toml").write_text("")
    for name, f in (("legs", ROBOTS / "3rrr_paper.toml"), ("empty", tmp_path / "empty.toml")):
        assert main(["run", str(f), "--model", "rigid", "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / "legs" / "response.csv").read_bytes() == (tmp_path / "empty" / "response.csv").read_bytes()


# --- (d) random leg mixes around reachable poses ------------------------------------------------------

def _draw_leg(draw, C: np.ndarray, gamma: float) -> tuple[dict, float]:
    """A leg whose link reaches the platform joint C in a configuration drawn away from its serial
    singularity; returns its [[robot.legs]] table and its actuated coordinate there."""
    if draw(st.booleans()):
        l = draw(st.floats(0.1, 0.3))
        alpha = draw(st.floats(-180.0, 180.0))
        d = e(math.radians(alpha))
        across, along = l * draw(st.floats(-0.85, 0.85)), draw(st.floats(-0.2, 0.2))  # |cos| >= 0.53
        branch = draw(st.sampled_from([1, -1]))
        rail = C - along * d - across * perp(d)  # so that (C - R0) . d = along, d x (C - R0) = across
        s = along + branch * math.sqrt(l**2 - across**2)
        return dict(kind="PRR", rail_point=rail.tolist(), rail_angle_deg=alpha, link_lengths=[l],
                    branch=branch, slider_mass=draw(st.floats(0.0, 0.5)), platform_vertex_angle_deg=gamma), s
    l1, l2 = draw(st.floats(0.1, 0.3)), draw(st.floats(0.1, 0.3))
    beta = draw(st.floats(-math.pi, math.pi))
    bend = draw(st.floats(0.5, math.pi - 0.5)) * draw(st.sampled_from([1, -1]))  # beta - theta: |sin| >= 0.48
    theta = beta - bend
    B = C - l2 * e(beta)
    A = B - l1 * e(theta)
    branch = 1 if rowcross(C - A, B - A) > 0 else -1  # the elbow's side of A -> C
    return dict(kind="RRR", base_point=A.tolist(), link_lengths=[l1, l2], branch=branch,
                platform_vertex_angle_deg=gamma), theta


@st.composite
def leg_mixes(draw):
    """A scenario of three random legs (RRR or PRR) built around a drawn platform pose, and a
    drawn platform velocity and acceleration there."""
    pose = np.array([draw(st.floats(-0.1, 0.1)), draw(st.floats(0.0, 0.3)), draw(st.floats(-0.5, 0.5))])
    side = draw(st.floats(0.03, 0.1))
    first = draw(st.floats(0.0, 360.0))
    gammas = [first + 120.0 * j + draw(st.floats(-25.0, 25.0)) for j in range(3)]
    legs, joints = [], []
    for gamma in gammas:
        C = pose[:2] + rot(side / math.sqrt(3.0) * e(math.radians(gamma)), pose[2:])[0]
        leg, q = _draw_leg(draw, C, gamma)
        legs.append(leg)
        joints.append(q)
    section = {"width": draw(st.floats(0.002, 0.02)), "height": draw(st.floats(0.001, 0.01)),
               "density": draw(st.floats(1000.0, 8000.0))}
    raw = {"robot": {"legs": legs, "platform_side": side, "platform_mass": draw(st.floats(0.05, 1.0)),
                     "lumped_mass": draw(st.floats(0.0, 0.1))},
           "links": section, "gravity": {"vector": [draw(st.floats(-10.0, 10.0)), draw(st.floats(-10.0, 10.0))]}}
    velocity = np.array([draw(st.floats(-0.5, 0.5)) for _ in range(2)] + [draw(st.floats(-3.0, 3.0))])
    acceleration = np.array([draw(st.floats(-5.0, 5.0)) for _ in range(2)] + [draw(st.floats(-30.0, 30.0))])
    return scenario_from_dict(raw, check_motion=False), pose, np.array(joints), velocity, acceleration


FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 60)), deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@pytest.mark.slow
@FUZZ
@given(leg_mixes())
def test_random_leg_mixes_close_their_loops_and_balance_power(case):
    """Along the quadratic platform path x(t) = x0 + v t + a t^2 / 2 (|t| <= 4 ms): the inverse
    kinematics reproduces the legs as drawn (loop closure, the drawn slider position or active
    angle, the branch), and at t = 0 the actuators' power sum tau_i q_i' equals d(T + V)/dt
    (8th-order central difference of `kinetic_energy` and `potential_energy`, h = 0.1 ms: about
    1e-12 of the powers; at 1 ms a fast drawn motion leaves 1e-4) and the driving forces equal the
    reference's virtual work."""
    sc, pose0, joints, v, a = case
    r = sc.robot
    margins = singularity_margins(r, pose0[None])
    assume(margins[2][0] > 0.05)  # away from a parallel singularity (the drawing keeps the serial one off)
    h = 1e-4
    t = np.arange(-4, 5) * h

    def motion(t):
        t = np.atleast_1d(t)
        pose = pose0 + v * t[:, None] + 0.5 * a * t[:, None] ** 2
        return inverse_kinematics(r, t, pose, v + a * t[:, None], np.broadcast_to(a, pose.shape))

    m = motion(t)
    assert np.abs(np.linalg.norm(m.vertex - m.elbow, axis=-1) - r.distal_lengths).max() < 1e-14
    drawn = m.joint[4]
    gap = np.where(r.prismatic, drawn - joints, np.angle(np.exp(1j * (drawn - joints))))
    assert np.abs(gap).max() < 1e-12  # the branch picks the configuration drawn

    def energy(t):
        mt = motion(t)
        return kinetic_energy(sc, mt) + potential_energy(sc, mt)

    rate = central(energy, np.zeros(1), h, order=8)[0]
    m0 = motion(0.0)
    tau = driving_moments(sc, m0)[0]
    terms = tau * m0.joint_d[0]
    # what the difference quotient can resolve: the round-off of T + V on its stencil (about
    # eps |T + V|, V measured from the origin) over h; it matters only when the robot hardly moves
    resolution = 1e-14 * np.max(np.abs(kinetic_energy(sc, m)) + np.abs(potential_energy(sc, m))) / h
    assert abs(terms.sum() - rate) <= 1e-9 * np.abs(terms).sum() + resolution  # 0 <= 0 at rest
    ref = reference_forces(sc, pose0[None], v[None], a[None])[0]
    assert np.abs(tau - ref).max() <= 1e-9 * np.abs(ref).max()  # both exactly 0 at rest without gravity
