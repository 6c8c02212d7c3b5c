"""Rigid-body kinematics of the planar 3-RRR: inverse and forward kinematics, link rates.

Chain i: base hinge A_i, active link (length l1, angle theta_i) to the elbow B_i, passive link
(length l2, angle beta_i) to the platform joint C_i = P + R(phi) c_i. Loop closure:

    A_i + l1 e(theta_i) + l2 e(beta_i) = C_i,      e(a) = (cos a, sin a), n(a) = J e(a).

Its first and second time derivatives are linear in the link rates and give them analytically:

    l1 theta' n(theta) + l2 beta' n(beta) = C'
    l1 theta'' n(theta) + l2 beta'' n(beta) = C'' + l1 theta'^2 e(theta) + l2 beta'^2 e(beta).

All functions are vectorised over time (leading axis n).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planar_robot.errors import compared
from planar_robot.scenario import Robot, Scenario, ScenarioError

J = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotation by +90 degrees

# Refuse poses closer than this to a singularity (checked on the integration grid, see check_times):
SERIAL_TOLERANCE = 0.05  # |sin(beta_i - theta_i)|: active and passive link (nearly) aligned
PARALLEL_TOLERANCE = 0.02  # inverse condition number of the platform Jacobian (phi column per circumradius)


def unit(a: np.ndarray) -> np.ndarray:
    """e(a) = (cos a, sin a), stacked on a last axis."""
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def normal(a: np.ndarray) -> np.ndarray:
    """n(a) = J e(a) = (-sin a, cos a)."""
    return np.stack([-np.sin(a), np.cos(a)], axis=-1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of a x b for 2-vectors on the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", a, b)


@dataclass(frozen=True)
class RigidMotion:
    """The rigid motion of every link of the robot at times t (see the module docstring)."""

    t: np.ndarray
    pose: np.ndarray
    pose_d: np.ndarray
    pose_dd: np.ndarray
    theta: np.ndarray
    theta_d: np.ndarray
    theta_dd: np.ndarray
    beta: np.ndarray
    beta_d: np.ndarray
    beta_dd: np.ndarray
    base: np.ndarray
    elbow: np.ndarray
    elbow_d: np.ndarray
    elbow_dd: np.ndarray
    vertex: np.ndarray
    vertex_d: np.ndarray
    vertex_dd: np.ndarray


def platform_vertices(robot: Robot, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global positions C_i (n,3,2) of the platform joints and their arms R(phi) c_i."""
    phi = pose[:, 2]
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    local = robot.platform_vertices_local
    # R(phi) c_i written out (an einsum over 2 x 2 blocks costs six times as much, same bits)
    arm = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], -1)
    return pose[:, None, :2] + arm, arm


def vertex_rates(pose_d: np.ndarray, pose_dd: np.ndarray, arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C_i' and C_i'' from the platform's rates (rigid platform)."""
    w, a = pose_d[:, 2, None, None], pose_dd[:, 2, None, None]
    Jarm = arm @ J.T
    vel = pose_d[:, None, :2] + w * Jarm
    acc = pose_dd[:, None, :2] + a * Jarm - w**2 * arm
    return vel, acc


def solve_link_rates(robot: Robot, theta: np.ndarray, beta: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve l1 x n(theta) + l2 y n(beta) = rhs for (x, y) by Cramer's rule; rhs (..., 3, 2)."""
    a = robot.active_length * normal(theta)
    b = robot.passive_length * normal(beta)
    det = cross(a, b)
    return cross(rhs, b) / det, cross(a, rhs) / det


def _ik_angles(robot: Robot, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Active-link angles theta (n,3) and the cosine of the elbow triangle's angle at A_i."""
    l1, l2 = robot.active_length, robot.passive_length
    d = vertex - robot.base_joints[None]
    dist = np.linalg.norm(d, axis=-1)
    cos_g = (l1**2 + dist**2 - l2**2) / (2.0 * l1 * dist)
    branch = np.array(robot.elbow_branches, dtype=float)
    # clip round-off only: a pose out of reach is refused by the callers, never moved into reach
    theta = np.arctan2(d[..., 1], d[..., 0]) + branch * np.arccos(np.clip(cos_g, -1.0, 1.0))
    return theta, cos_g


REACH_ROUNDOFF = 1e-12  # |cos| above 1 by less than this is round-off of a fully stretched chain


def _refuse_unreachable(vertex: np.ndarray, cos_g: np.ndarray, t: np.ndarray | None) -> None:
    """ScenarioError naming the first instant and chain whose platform joint is out of reach."""
    out = np.abs(cos_g) > 1.0 + REACH_ROUNDOFF
    if not out.any():
        return
    k = int(np.argmax(out.any(axis=1)))
    i = int(np.argmax(out[k]))
    when = f"t = {float(t[k]):.6g} s" if t is not None and np.ndim(t) == 1 and len(t) > k else f"sample {k}"
    raise ScenarioError(
        f"pose out of reach at {when}: platform joint {i + 1} at ({vertex[k, i, 0]:.4f}, "
        f"{vertex[k, i, 1]:.4f}) m is out of reach of chain {i + 1}")


def inverse_kinematics(robot: Robot, t: np.ndarray, pose: np.ndarray, pose_d: np.ndarray,
                       pose_dd: np.ndarray) -> RigidMotion:
    """Rigid motion of all links for the platform pose history (X, Y, phi) and its rates."""
    pose, pose_d, pose_dd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (pose, pose_d, pose_dd))
    l1, l2 = robot.active_length, robot.passive_length
    vertex, arm = platform_vertices(robot, pose)
    vertex_d, vertex_dd = vertex_rates(pose_d, pose_dd, arm)
    theta, cos_g = _ik_angles(robot, vertex)
    _refuse_unreachable(vertex, cos_g, np.atleast_1d(np.asarray(t, dtype=float)))
    if len(theta) > 1:
        theta = np.unwrap(theta, axis=0)
    base = robot.base_joints
    elbow = base[None] + l1 * unit(theta)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    if len(beta) > 1:
        beta = np.unwrap(beta, axis=0)
    theta_d, beta_d = solve_link_rates(robot, theta, beta, vertex_d)
    rhs = vertex_dd + l1 * theta_d[..., None] ** 2 * unit(theta) + l2 * beta_d[..., None] ** 2 * unit(beta)
    theta_dd, beta_dd = solve_link_rates(robot, theta, beta, rhs)
    elbow_d = l1 * theta_d[..., None] * normal(theta)
    elbow_dd = l1 * (theta_dd[..., None] * normal(theta) - theta_d[..., None] ** 2 * unit(theta))
    return RigidMotion(
        t=np.asarray(t, dtype=float), pose=pose, pose_d=pose_d, pose_dd=pose_dd,
        theta=theta, theta_d=theta_d, theta_dd=theta_dd, beta=beta, beta_d=beta_d, beta_dd=beta_dd,
        base=base, elbow=elbow, elbow_d=elbow_d, elbow_dd=elbow_dd,
        vertex=vertex, vertex_d=vertex_d, vertex_dd=vertex_dd,
    )


def platform_jacobian(robot: Robot, pose: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """A (n,3,3) with A x' = diag(l1 sin(beta - theta)) theta': row i = [e(beta_i), (J R c_i) . e(beta_i)]."""
    _, arm = platform_vertices(robot, pose)
    eb = unit(beta)
    return np.concatenate([eb, dot(arm @ J.T, eb)[..., None]], axis=-1)


def forward_kinematics(robot: Robot, theta: np.ndarray, guess_pose: np.ndarray,
                       tol: float = 1e-14, max_iter: int = 50) -> np.ndarray:
    """Platform pose (n,3) for the active-link angles theta (n,3), by Newton from guess_pose.

    Solves |C_i(pose) - B_i|^2 = l2^2 for the three chains; the assembly mode is the one nearest
    the guess. Raises ScenarioError if Newton does not converge."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    pose = np.array(np.atleast_2d(guess_pose), dtype=float)
    elbow = robot.base_joints[None] + robot.active_length * unit(theta)
    for _ in range(max_iter):
        vertex, arm = platform_vertices(robot, pose)
        d = vertex - elbow
        f = dot(d, d) - robot.passive_length**2
        jac = 2.0 * np.concatenate([d, dot(d, arm @ J.T)[..., None]], axis=-1)
        step = np.linalg.solve(jac, -f[..., None])[..., 0]
        pose += step
        if np.max(np.abs(step)) < 10.0 * tol:
            return pose
    raise ScenarioError(f"forward kinematics did not converge (largest residual {np.max(np.abs(f)):.3e} m^2)")


def motion_from_joints(robot: Robot, t: np.ndarray, theta: np.ndarray, theta_d: np.ndarray,
                       theta_dd: np.ndarray, guess_pose: np.ndarray) -> RigidMotion:
    """Rigid motion of all links when the motors follow theta(t) (forward kinematics + rates)."""
    pose = forward_kinematics(robot, theta, guess_pose)
    l1, l2 = robot.active_length, robot.passive_length
    elbow = robot.base_joints[None] + l1 * unit(theta)
    vertex, arm = platform_vertices(robot, pose)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    A = platform_jacobian(robot, pose, beta)
    s = np.sin(beta - theta)
    pose_d = np.linalg.solve(A, (l1 * s * theta_d)[..., None])[..., 0]
    # beta' from the velocity loop, then the acceleration loop dotted with e(beta) (eliminates beta'')
    vertex_d, _ = vertex_rates(pose_d, np.zeros_like(pose_d), arm)
    _, beta_d = solve_link_rates(robot, theta, beta, vertex_d)
    rhs = (l1 * s * theta_dd - l1 * theta_d**2 * np.cos(beta - theta) - l2 * beta_d**2
           + pose_d[:, None, 2] ** 2 * dot(arm, unit(beta)))
    pose_dd = np.linalg.solve(A, rhs[..., None])[..., 0]
    motion = inverse_kinematics(robot, t, pose, pose_d, pose_dd)
    mismatch = np.max(np.abs(np.angle(np.exp(1j * (motion.theta - theta)))))
    if mismatch > 1e-8:
        raise ScenarioError(
            f"the joint motion leaves the assembly mode elbow_branches={list(robot.elbow_branches)} "
            f"(angle mismatch {mismatch:.2e} rad)")
    # keep the given joint angles (same branch, identical up to round-off and 2 pi)
    return RigidMotion(**{**motion.__dict__, "theta": np.asarray(theta, dtype=float),
                          "theta_d": np.asarray(theta_d, dtype=float),
                          "theta_dd": np.asarray(theta_dd, dtype=float)})


def commanded_motion(scenario: Scenario, t: np.ndarray, joint_motion=None) -> RigidMotion:
    """The rigid motion the motors are driven along at times t: the rigid inverse kinematics of the
    scenario's trajectory, or the given `JointMotion` (then the pose follows by forward kinematics)."""
    from planar_robot.trajectory import nominal_pose

    t = np.asarray(t, dtype=float)
    pose, pose_d, pose_dd = nominal_pose(scenario.trajectory, t)
    if joint_motion is None:
        return inverse_kinematics(scenario.robot, t, pose, pose_d, pose_dd)
    theta, theta_d, theta_dd = joint_motion.evaluate(t)
    # align the file's angles with the branch's representatives (multiples of 2 pi)
    theta0 = inverse_kinematics(scenario.robot, t[:1], pose[:1], pose_d[:1], pose_dd[:1]).theta[0]
    theta = theta - 2.0 * np.pi * np.round((theta[0] - theta0) / (2.0 * np.pi))
    return motion_from_joints(scenario.robot, t, theta, theta_d, theta_dd, pose)


def singularity_margins(robot: Robot, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At each pose (n,3): the elbow-triangle cosines (n,3) (|.| > 1: out of reach), the serial
    measure |sin(beta_i - theta_i)| (n,3), the inverse condition number of the platform Jacobian
    (n,) (orientation column per circumradius) and the platform joints (n,3,2)."""
    vertex, _ = platform_vertices(robot, pose)
    theta, cos_g = _ik_angles(robot, vertex)
    elbow = robot.base_joints[None] + robot.active_length * unit(theta)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    serial = np.abs(np.sin(beta - theta))
    A = platform_jacobian(robot, pose, beta)
    A[..., 2] /= robot.circumradius
    return cos_g, serial, inverse_condition(A), vertex


def inverse_condition(A: np.ndarray) -> np.ndarray:
    """s_min / s_max of each 3 x 3 matrix of A (n,3,3) (0 when singular), from the eigenvalues of
    A^T A in closed form (the trigonometric solution of its characteristic cubic): the check
    evaluates it at every instant of the finest grid, where a batched SVD costs ten times more.
    Accurate to about eps cond^2 relative, ample at the tolerance's condition number of 50."""
    B = np.matmul(A.transpose(0, 2, 1), A)
    q = np.trace(B, axis1=1, axis2=2) / 3.0
    off = B[:, 0, 1] ** 2 + B[:, 0, 2] ** 2 + B[:, 1, 2] ** 2
    p = np.sqrt(((B[:, 0, 0] - q) ** 2 + (B[:, 1, 1] - q) ** 2 + (B[:, 2, 2] - q) ** 2 + 2.0 * off) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        C = (B - q[:, None, None] * np.eye(3)) / p[:, None, None]
        half_det = np.clip(np.linalg.det(C) / 2.0, -1.0, 1.0)
        angle = np.arccos(half_det) / 3.0
        largest = q + 2.0 * p * np.cos(angle)
        smallest = np.maximum(q + 2.0 * p * np.cos(angle + 2.0 * np.pi / 3.0), 0.0)
        ratio = np.where(p > 1e-12 * q, np.sqrt(smallest / largest), np.where(q > 0.0, 1.0, 0.0))  # p = 0: q I
    return np.nan_to_num(ratio, nan=0.0)


def check_times(scenario: Scenario) -> np.ndarray:
    """The instants the trajectory is checked at: the finest integration grid any model uses
    (KED's `discretization.time_step`, Exudyn's `exudyn.time_step`, at least the output grid),
    refined ten-fold around every local minimum of the margins (the extrema between samples)."""
    from planar_robot.limits import finest_step

    return scenario.integration_times(finest_step(scenario))


def _local_minima(x: np.ndarray) -> np.ndarray:
    """Interior indices where x (n,) falls and then does not rise (a flat stretch counts once)."""
    if len(x) < 3:
        return np.zeros(0, dtype=int)
    return np.flatnonzero((x[1:-1] < x[:-2]) & (x[1:-1] <= x[2:])) + 1


def _extra_instants(t: np.ndarray, margin: np.ndarray, points: int = 10) -> np.ndarray:
    """`points` extra instants in each interval around a local minimum of margin (sorted, none of
    them already in t)."""
    extra = [np.linspace(t[k - 1], t[k + 1], 2 * points + 1)[1:-1] for k in _local_minima(margin)]
    return np.setdiff1d(np.concatenate(extra), t) if extra else np.zeros(0)


_CHECKED: dict[str, None] = {}  # (robot, trajectory, grid) found good: a sweep's cases share them


def check_trajectory(scenario: Scenario) -> None:
    """Refuse a trajectory that leaves the workspace or comes near a singularity, naming the first
    instant where it does; checked on `check_times` (integration grid plus the extrema). A
    trajectory found good is remembered by what decides it (the robot's values, the trajectory's
    content, a table's numbers by their hash, and the grid), so the cases of a sweep that share
    them are checked once."""
    from planar_robot.limits import finest_step

    d = scenario.to_dict()
    key = repr((d["robot"], d["trajectory"], finest_step(scenario)))
    if key in _CHECKED:
        return
    _check_trajectory(scenario)
    if len(_CHECKED) >= 256:
        _CHECKED.pop(next(iter(_CHECKED)))
    _CHECKED[key] = None


def _check_trajectory(scenario: Scenario) -> None:
    from planar_robot.trajectory import nominal_pose

    robot = scenario.robot
    t = check_times(scenario)
    pose, _, _ = nominal_pose(scenario.trajectory, t)
    margins = singularity_margins(robot, pose)
    cos_g, serial, inv_cond, _ = margins
    # margins scaled to their tolerances (< 1: refused); refine around each one's minima, evaluating
    # only the new instants (the margins are pointwise) and merging them in time order
    margin = np.minimum.reduce([1.0 - np.abs(cos_g).max(axis=1), serial.min(axis=1) / SERIAL_TOLERANCE,
                                inv_cond / PARALLEL_TOLERANCE])
    extra = _extra_instants(t, margin)
    if extra.size:
        more = singularity_margins(robot, nominal_pose(scenario.trajectory, extra)[0])
        order = np.argsort(np.concatenate([t, extra]), kind="stable")
        t = np.concatenate([t, extra])[order]
        margins = tuple(np.concatenate([a, b])[order] for a, b in zip(margins, more))
    cos_g, serial, inv_cond, vertex = margins
    unreachable = np.abs(cos_g) > 1.0
    problem = unreachable.any(axis=1) | (serial < SERIAL_TOLERANCE).any(axis=1) | (inv_cond < PARALLEL_TOLERANCE)
    if not problem.any():
        return
    k = int(np.argmax(problem))
    when = f"t = {t[k]:.6g} s"
    if unreachable[k].any():
        i = int(np.argmax(unreachable[k]))
        raise ScenarioError(
            f"trajectory unreachable at {when}: platform joint {i + 1} at "
            f"({vertex[k, i, 0]:.4f}, {vertex[k, i, 1]:.4f}) m is out of reach of chain {i + 1}")
    if (serial[k] < SERIAL_TOLERANCE).any():
        i = int(np.argmin(serial[k]))
        value, limit = compared(serial[k, i], SERIAL_TOLERANCE)
        raise ScenarioError(
            f"trajectory too close to a serial singularity at {when}: links of chain {i + 1} "
            f"nearly aligned (|sin(beta - theta)| = {value} < {limit})")
    value, limit = compared(inv_cond[k], PARALLEL_TOLERANCE)
    raise ScenarioError(
        f"trajectory too close to a parallel singularity at {when}: inverse condition number of "
        f"the platform Jacobian {value} < {limit}")
