"""Rigid kinematics: analytic rates against finite differences, loop closure, forward kinematics."""
import numpy as np
import pytest

from planar_robot.kinematics import (
    commanded_motion, forward_kinematics, inverse_kinematics, motion_from_joints, unit,
)
from planar_robot.joint_motion import JointMotion
from planar_robot.trajectory import nominal_pose

H = 1e-4  # step of the fourth-order central differences


def derivative(f, t):
    """Fourth-order central difference of f at t."""
    return (f(t - 2 * H) - 8 * f(t - H) + 8 * f(t + H) - f(t + 2 * H)) / (12 * H)


def relative(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


# times away from t = 0 (the differences must not reach t < 0) and across the end of the ramp
T = np.linspace(0.01, 1.49, 297)


@pytest.mark.parametrize("name, rate, pos", [
    ("pose", "pose_d", "pose"), ("pose_d", "pose_dd", "pose_d"),
    ("theta", "theta_d", "theta"), ("theta_d", "theta_dd", "theta_d"),
    ("beta", "beta_d", "beta"), ("beta_d", "beta_dd", "beta_d"),
    ("elbow", "elbow_d", "elbow"), ("elbow_d", "elbow_dd", "elbow_d"),
    ("vertex", "vertex_d", "vertex"), ("vertex_d", "vertex_dd", "vertex_d"),
])
def test_analytic_rates_match_central_differences(paper, name, rate, pos):
    def field(t):
        return getattr(commanded_motion(paper, t), pos)

    analytic = getattr(commanded_motion(paper, T), rate)
    assert relative(derivative(field, T), analytic) < 1e-6


def test_loop_closure(paper, paper_motion):
    m, r = paper_motion, paper.robot
    closure = m.base[None] + r.legs[0].link_lengths[0] * unit(m.theta) + r.legs[0].link_lengths[1] * unit(m.beta) - m.vertex
    assert np.max(np.abs(closure)) < 1e-12
    assert np.allclose(np.linalg.norm(m.elbow - m.base[None], axis=-1), r.legs[0].link_lengths[0], atol=1e-14)


def test_forward_of_inverse_is_identity(paper, paper_motion):
    m = paper_motion
    guess = m.pose + np.array([2e-3, -2e-3, 0.01])
    assert np.max(np.abs(forward_kinematics(paper.robot, m.theta, guess) - m.pose)) < 1e-12


def test_motion_from_joints_reproduces_inverse_kinematics(paper, paper_motion):
    m = paper_motion
    again = motion_from_joints(paper.robot, m.t, m.theta, m.theta_d, m.theta_dd, m.pose + 1e-3)
    for name in ("pose", "pose_d", "pose_dd", "beta_dd", "vertex_dd"):
        assert relative(getattr(again, name), getattr(m, name)) < 1e-9, name


def test_joint_motion_file_drives_the_same_motion(paper, paper_motion):
    m = paper_motion
    jm = JointMotion(m.t, m.theta + 2 * np.pi)  # another representative of the same angles
    again = commanded_motion(paper, m.t, jm)
    assert np.max(np.abs(again.pose - m.pose)) < 1e-9
    inner = slice(20, -20)  # the spline's end conditions differ from the true rates at the ends
    assert relative(again.pose_d[inner], m.pose_d[inner]) < 1e-4


def test_nominal_trajectory_starts_at_rest(paper):
    pose, vel, acc = nominal_pose(paper.trajectory, np.array([0.0]))
    assert np.allclose(pose[0], [*paper.trajectory.start, 0.0])
    assert np.allclose(vel, 0.0) and np.allclose(acc, 0.0)


def test_inverse_kinematics_branches(paper, paper_motion):
    """Each chain is assembled in its scenario branch: the sign of sin(theta - angle(C - A))."""
    m, r = paper_motion, paper.robot
    d = m.vertex - m.base[None]
    side = np.sign(np.sin(m.theta - np.arctan2(d[..., 1], d[..., 0])))
    assert np.all(side == r.branches)
    single = inverse_kinematics(r, m.t[:1], m.pose[:1], m.pose_d[:1], m.pose_dd[:1])
    assert np.allclose(single.theta[0] % (2 * np.pi), m.theta[0] % (2 * np.pi))


def test_the_inverse_condition_number_in_closed_form_is_the_svd_one():
    """The singularity check's s_min / s_max (closed-form eigenvalues of A^T A) against numpy's SVD,
    on random matrices up to condition number 1e3 and on exact cases."""
    from planar_robot.kinematics import inverse_condition

    A = np.random.default_rng(3).normal(size=(5000, 3, 3))
    svd = 1.0 / np.linalg.cond(A)
    fine = svd > 1e-3
    assert np.abs(inverse_condition(A) - svd)[fine].max() < 1e-8 * svd[fine].min()
    exact = np.array([np.eye(3), np.diag([2.0, 1.0, 0.5]), np.diag([1.0, 1.0, 0.0]), np.zeros((3, 3))])
    assert np.allclose(inverse_condition(exact), [1.0, 0.25, 0.0, 0.0], atol=1e-12)


def test_the_check_s_extra_instants_are_those_of_setdiff1d():
    """`_extra_instants` (sorted, distinct, none already in t; without np.unique) gives
    np.setdiff1d's instants, where the refined points repeat (neighbouring minima) and where they
    fall on instants of t (a uniform grid: the middle point is t_k)."""
    from planar_robot.kinematics import _extra_instants, _local_minima

    rng = np.random.default_rng(3)
    for trial in range(300):
        n = int(rng.integers(3, 40))
        t = np.arange(n) * 0.5 if trial % 2 else np.cumsum(rng.uniform(0.1, 1.0, n))
        margin = np.round(rng.normal(size=n)) if trial % 3 == 0 else rng.normal(size=n)
        extra = [np.linspace(t[k - 1], t[k + 1], 21)[1:-1] for k in _local_minima(margin)]
        expected = np.setdiff1d(np.concatenate(extra), t) if extra else np.zeros(0)
        assert np.array_equal(_extra_instants(t, margin), expected)


def test_a_motions_link_directions_are_those_of_its_own_angles(paper, paper_motion):
    """`RigidMotion.link_directions`, formed once per motion, are e and n of its own theta and beta
    bit for bit: as inverse kinematics forms them, for a motion at some instants (sample_motion,
    motion_at), and for a copy with other angles (motion_from_joints keeps the given joint angles,
    2 pi off here; dataclasses.replace), where the original's would be wrong."""
    from dataclasses import replace

    from ked_method.axial_force import motion_at
    from planar_robot.kinematics import directions
    from planar_robot.shapes import sample_motion

    def check(motion):
        want = (*directions(motion.theta), *directions(motion.beta))
        assert all(np.array_equal(a, b) for a, b in zip(motion.link_directions(), want))
        assert motion.fields().keys() == {f for f in motion.__dataclass_fields__}

    m = paper_motion
    check(m)
    idx = np.arange(0, len(m.t), 7)
    check(sample_motion(m, idx))
    check(motion_at(m, idx))
    turned = motion_from_joints(paper.robot, m.t, m.theta + 2 * np.pi, m.theta_d, m.theta_dd, m.pose)
    check(turned)
    assert not np.array_equal(turned.link_directions()[0], m.link_directions()[0])
    check(replace(m, beta=m.beta + 0.1))


def test_unwrapped_and_length_are_numpys_bit_for_bit():
    """`unwrapped` (its direct answer for steps below pi) and `length` (written out) against
    np.unwrap and np.linalg.norm on angles with and without jumps past pi, NaNs and signed zeros,
    and vectors over 400 decades: the same bits (unwrap adds +0 after the first instant, turning a
    -0 angle into +0: a copy alone fails it)."""
    from planar_robot.kinematics import length, unwrapped

    rng = np.random.default_rng(0)
    for k in range(60):
        a = np.cumsum(rng.standard_normal((50, 3)) * (0.5 if k % 2 else 3.0), axis=0)
        a[rng.random(a.shape) < 0.1] = -0.0
        if k % 7 == 0:
            a[3, 1] = np.nan
        got, want = unwrapped(a), np.unwrap(a, axis=0)
        assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))
        d = rng.standard_normal((50, 3, 2)) * 10.0 ** rng.integers(-150, 150, (50, 3, 2))
        d[rng.random(d.shape) < 0.1] = -0.0
        assert np.array_equal(length(d), np.linalg.norm(d, axis=-1))
    one = np.array([[-0.0, 1.0]])   # a single instant: as it is
    assert np.array_equal(np.signbit(unwrapped(one)), np.signbit(np.unwrap(one, axis=0)))
