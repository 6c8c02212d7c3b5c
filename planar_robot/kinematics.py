"""Rigid-body kinematics of a planar parallel robot on three legs (RRR or PRR, any mix): inverse
and forward kinematics, the rates of every link.

Leg i reaches its platform joint C_i = P + R(phi) c_i through a joint point B_i(q_i) moved by the
actuated coordinate q_i, and a distal link (length l2, angle beta_i) from B_i to C_i:

    RRR: q = theta (the active link's angle), B = A + l1 e(theta) (the elbow),
    PRR: q = s (the slider along its rail),   B = R0 + s d        (the slider's pin),

with e(a) = (cos a, sin a), n(a) = J e(a), d the rail's direction. Loop closure B(q) + l2 e(beta) = C;
its time derivatives are linear in the rates (B_q = dB/dq: l1 n(theta) or d) and give them
analytically:

    B_q q' + l2 beta' n(beta) = C'
    B_q q'' + l2 beta'' n(beta) = C'' + [RRR: l1 theta'^2 e(theta)] + l2 beta'^2 e(beta).

A PRR leg's "theta" is its rail's angle (constant): the slider translates without turning. Each
leg's kind picks its formula (`per_leg`); a robot of three RRR legs evaluates exactly the 3-RRR's
expressions. All functions are vectorised over time (leading axis n) and legs (next axis).
"""
from __future__ import annotations

from dataclasses import dataclass, fields as dataclass_fields

import numpy as np

from planar_robot.description import Robot, Scenario
from planar_robot.errors import ScenarioError, compared
from planar_robot.limits import finest_step
from planar_robot.trajectory import nominal_pose

J = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotation by +90 degrees

# Refuse poses closer than this to a singularity (checked on the integration grid, see check_times):
# |sin(beta_i - theta_i)| of an RRR leg (active and passive link aligned), |cos(beta_i - rail angle)|
# of a PRR leg (its link perpendicular to its rail): `serial_measure`
SERIAL_TOLERANCE = 0.05
PARALLEL_TOLERANCE = 0.02  # inverse condition number of the platform Jacobian (phi column per circumradius)


def unit(a: np.ndarray) -> np.ndarray:
    """e(a) = (cos a, sin a), stacked on a last axis."""
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def normal(a: np.ndarray) -> np.ndarray:
    """n(a) = J e(a) = (-sin a, cos a)."""
    return np.stack([-np.sin(a), np.cos(a)], axis=-1)


def directions(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e(a), n(a)) from one cosine and sine: `unit` and `normal` for a caller that needs both."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def perpendicular(x: np.ndarray) -> np.ndarray:
    """J x = (-x_1, x_0) (+90 degrees) for 2-vectors on the last axis: x @ J.T written out (the
    matmul over stacked 2 x 2 products costs ten times as much)."""
    return np.stack([-x[..., 1], x[..., 0]], axis=-1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of a x b for 2-vectors on the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a . b for 2-vectors on the last axis (written out: an einsum over two terms costs three
    times as much; from 0.0 as the einsum sums, so the same bits, a zero's sign included)."""
    return 0.0 + a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def length(x: np.ndarray) -> np.ndarray:
    """|x| for 2-vectors on the last axis: np.linalg.norm(x, axis=-1) written out, x_0^2 + x_1^2
    summed as its reduction sums them (the same bits, a third of its time)."""
    return np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1])


def unwrapped(angles: np.ndarray) -> np.ndarray:
    """np.unwrap(angles, axis=0), with its answer taken directly where no step along the first axis
    reaches pi (a smooth motion's samples): there every correction is +0, so it is the angles plus
    0.0 after the first (the same bits, a quarter of its time); otherwise np.unwrap itself."""
    if len(angles) > 1 and np.all(np.abs(np.diff(angles, axis=0)) < np.pi):
        out = angles.copy()
        np.add(angles[1:], 0.0, out=out[1:])
        return out
    return np.unwrap(angles, axis=0)


def per_leg(robot: Robot, revolute: np.ndarray, prismatic) -> np.ndarray:
    """Each leg's value by its kind: `revolute` (n,3,...) for an RRR leg, `prismatic()` for a PRR
    leg (a callable: only evaluated when the robot has one)."""
    if robot.all_revolute:
        return revolute
    mask = robot.prismatic.reshape((3,) + (1,) * (np.ndim(revolute) - 2))
    with np.errstate(divide="ignore", invalid="ignore"):  # each kind's formula is meaningless for the other
        return np.where(mask, prismatic(), revolute)


def per_vector(values: np.ndarray) -> np.ndarray:
    """Per-leg values (3,) shaped (3, 1) to scale per-leg vectors (n, 3, 2)."""
    return values[:, None]


@dataclass(frozen=True)
class RigidMotion:
    """The rigid motion of every link of the robot at times t (see the module docstring): the
    actuated coordinates q (`joint`: theta of an RRR leg, s of a PRR leg) with their rates, the
    proximal angle theta (an RRR leg's active link; a PRR leg's rail, constant), the distal link's
    angle beta, the joint points B (`elbow`: an RRR leg's elbow, a PRR leg's slider) and C
    (`vertex`), and the platform pose."""

    t: np.ndarray
    pose: np.ndarray
    pose_d: np.ndarray
    pose_dd: np.ndarray
    joint: np.ndarray
    joint_d: np.ndarray
    joint_dd: np.ndarray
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

    def link_directions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """e(theta), n(theta), e(beta), n(beta) (n,3,2) of this motion's links (`directions`),
        formed once per motion: the kinematics, the rigid dynamics and the gauges all read them (a
        motion is never written into; a copy with other angles, `dataclasses.replace`, forms its own)."""
        found = self.__dict__.get("_link_directions")
        if found is None:
            found = (*directions(self.theta), *directions(self.beta))
            object.__setattr__(self, "_link_directions", found)
        return found

    def fields(self) -> dict[str, np.ndarray]:
        """The motion's fields by name (not what `link_directions` keeps besides): what a copy is built from."""
        return {f.name: getattr(self, f.name) for f in dataclass_fields(self)}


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
    Jarm = perpendicular(arm)
    acc = pose_dd[:, None, :2] + a * Jarm - w**2 * arm
    return vertex_velocities(pose_d, Jarm), acc


def vertex_velocities(pose_d: np.ndarray, Jarm: np.ndarray) -> np.ndarray:
    """C_i' (n,3,2) from the platform's velocity and the arms turned by +90 degrees, J R(phi) c_i
    (`vertex_rates`; given, for many velocities at one pose)."""
    return pose_d[:, None, :2] + pose_d[:, 2, None, None] * Jarm


def joint_points(robot: Robot, joint: np.ndarray) -> np.ndarray:
    """B_i (n,3,2) for the actuated coordinates (n,3): A + l1 e(theta) or R0 + s d."""
    l1 = per_vector(robot.proximal_lengths)
    base = robot.base_joints[None]
    return per_leg(robot, base + l1 * unit(joint), lambda: base + joint[..., None] * robot.rail_directions)


def joint_axis(robot: Robot, theta: np.ndarray, n_theta: np.ndarray | None = None) -> np.ndarray:
    """B_q = dB/dq (n,3,2): l1 n(theta) for an RRR leg, the rail direction d for a PRR leg
    (n_theta: n(theta) when at hand)."""
    l1 = per_vector(robot.proximal_lengths)
    n_theta = normal(theta) if n_theta is None else n_theta
    return per_leg(robot, l1 * n_theta, lambda: np.broadcast_to(robot.rail_directions, theta.shape + (2,)))


def solve_link_rates(robot: Robot, theta: np.ndarray, beta: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve B_q x + l2 y n(beta) = rhs for (x, y) by Cramer's rule; rhs (..., 3, 2). x is the rate
    of the actuated coordinate, y the distal link's."""
    return link_rates_on_axes(*link_rate_axes(robot, theta, beta), rhs)


def link_rate_axes(robot: Robot, theta: np.ndarray, beta: np.ndarray,
                   normals: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns a = B_q, b = l2 n(beta) of `solve_link_rates`' system and its determinant
    a x b, for solving it with many right-hand sides (`link_rates_on_axes`); normals: (n(theta),
    n(beta)) when at hand."""
    nt, nb = (None, normal(beta)) if normals is None else normals
    a = joint_axis(robot, theta, nt)
    b = per_vector(robot.distal_lengths) * nb
    return a, b, cross(a, b)


def link_rates_on_axes(a: np.ndarray, b: np.ndarray, det: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`solve_link_rates` on its axes (`link_rate_axes`)."""
    return cross(rhs, b) / det, cross(a, rhs) / det


def _ik_joints(robot: Robot, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The actuated coordinates q (n,3) that reach the platform joints, and a reach measure (n,3),
    out of reach where |.| > 1: for an RRR leg the cosine of the elbow triangle's angle at A_i
    (theta = atan2(C - A) + branch acos(.)), for a PRR leg the distance of C from the rail over
    the link's length (s = (C - R0) . d + branch sqrt(l^2 - ((C - R0) . n)^2): branch +1 the larger)."""
    l1 = robot.proximal_lengths
    l2 = robot.distal_lengths
    d = vertex - robot.base_joints[None]
    dist = length(d)
    with np.errstate(divide="ignore", invalid="ignore"):  # l1 = 0 on a PRR leg: its own formula below
        cos_g = (l1**2 + dist**2 - l2**2) / (2.0 * l1 * dist)
    # clip round-off only: a pose out of reach is refused by the callers, never moved into reach
    theta = np.arctan2(d[..., 1], d[..., 0]) + robot.branches * np.arccos(np.clip(cos_g, -1.0, 1.0))
    if robot.all_revolute:
        return theta, cos_g
    rail = robot.rail_directions[None]
    across = cross(rail, d)  # signed distance of C from the rail
    s = dot(d, rail) + robot.branches * np.sqrt(np.maximum(l2**2 - across**2, 0.0))
    mask = robot.prismatic[None]
    return np.where(mask, s, theta), np.where(mask, across / l2, cos_g)


REACH_ROUNDOFF = 1e-12  # |cos| above 1 by less than this is round-off of a fully stretched chain


def out_of_reach(robot: Robot, i: int, vertex: np.ndarray) -> str:
    """Why platform joint i (0-based) at `vertex` (2,) is out of its leg's reach, naming the leg and
    the keys that set the reach: "out of reach of leg 1 (RRR): 0.4512 m from its base point, more
    than its links' 0.2 + 0.2 = 0.4 m" (RRR), "out of reach of leg 3 (PRR): 0.2512 m from its rail,
    more than its link's 0.2 m" (PRR)."""
    leg, d = robot.legs[i], vertex - robot.base_joints[i]
    where = f"platform joint {i + 1} at ({vertex[0]:.4f}, {vertex[1]:.4f}) m is out of reach of "
    if leg.prismatic:
        across = abs(float(cross(robot.rail_directions[i], d)))
        return (where + f"leg {i + 1} (PRR): {across:.4f} m from its rail, more than its link's "
                f"{leg.distal_length:g} m (robot.legs leg {i + 1}: rail_point, rail_angle_deg, link_lengths)")
    l1, l2 = leg.link_lengths
    dist = float(np.hypot(*d))
    bound = (f"more than its links' {l1:g} + {l2:g} = {l1 + l2:g} m" if dist > l1 + l2
             else f"less than their difference |{l1:g} - {l2:g}| = {abs(l1 - l2):g} m")
    return where + f"leg {i + 1} (RRR): {dist:.4f} m from its base point, {bound}"


def _refuse_unreachable(robot: Robot, vertex: np.ndarray, cos_g: np.ndarray, t: np.ndarray | None) -> None:
    """ScenarioError naming the first instant and leg whose platform joint is out of reach."""
    out = np.abs(cos_g) > 1.0 + REACH_ROUNDOFF
    if not out.any():
        return
    k = int(np.argmax(out.any(axis=1)))
    i = int(np.argmax(out[k]))
    when = f"t = {float(t[k]):.6g} s" if t is not None and np.ndim(t) == 1 and len(t) > k else f"sample {k}"
    raise ScenarioError(f"pose out of reach at {when}: {out_of_reach(robot, i, vertex[k, i])}")


def _proximal_angles(robot: Robot, joint: np.ndarray) -> np.ndarray:
    """theta (n,3): the actuated angle of an RRR leg, the rail's angle of a PRR leg."""
    return per_leg(robot, joint, lambda: np.broadcast_to(robot.rail_angles, joint.shape))


def inverse_kinematics(robot: Robot, t: np.ndarray, pose: np.ndarray, pose_d: np.ndarray,
                       pose_dd: np.ndarray) -> RigidMotion:
    """Rigid motion of all links for the platform pose history (X, Y, phi) and its rates."""
    pose, pose_d, pose_dd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (pose, pose_d, pose_dd))
    l1, l2 = per_vector(robot.proximal_lengths), per_vector(robot.distal_lengths)
    vertex, arm = platform_vertices(robot, pose)
    vertex_d, vertex_dd = vertex_rates(pose_d, pose_dd, arm)
    joint, cos_g = _ik_joints(robot, vertex)
    _refuse_unreachable(robot, vertex, cos_g, np.atleast_1d(np.asarray(t, dtype=float)))
    if len(joint) > 1:
        joint = per_leg(robot, unwrapped(joint), lambda: joint)  # angles only
    theta = _proximal_angles(robot, joint)
    elbow = joint_points(robot, joint)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    if len(beta) > 1:
        beta = unwrapped(beta)
    (et, nt), (eb, nb) = directions(theta), directions(beta)
    axes = link_rate_axes(robot, theta, beta, (nt, nb))  # the rates' and the accelerations' equations share them
    joint_d, beta_d = link_rates_on_axes(*axes, vertex_d)
    # the elbow's centripetal term (an RRR leg's; a slider on a straight rail has none)
    centripetal = per_leg(robot, l1 * joint_d[..., None] ** 2 * et, lambda: np.zeros_like(vertex))
    rhs = vertex_dd + centripetal + l2 * beta_d[..., None] ** 2 * eb
    joint_dd, beta_dd = link_rates_on_axes(*axes, rhs)
    elbow_d = per_leg(robot, l1 * joint_d[..., None] * nt, lambda: joint_d[..., None] * robot.rail_directions)
    elbow_dd = per_leg(robot, l1 * (joint_dd[..., None] * nt - joint_d[..., None] ** 2 * et),
                       lambda: joint_dd[..., None] * robot.rail_directions)
    theta_d = per_leg(robot, joint_d, lambda: np.zeros_like(joint_d))
    theta_dd = per_leg(robot, joint_dd, lambda: np.zeros_like(joint_dd))
    motion = RigidMotion(
        t=np.asarray(t, dtype=float), pose=pose, pose_d=pose_d, pose_dd=pose_dd,
        joint=joint, joint_d=joint_d, joint_dd=joint_dd,
        theta=theta, theta_d=theta_d, theta_dd=theta_dd, beta=beta, beta_d=beta_d, beta_dd=beta_dd,
        base=robot.base_joints, elbow=elbow, elbow_d=elbow_d, elbow_dd=elbow_dd,
        vertex=vertex, vertex_d=vertex_d, vertex_dd=vertex_dd,
    )
    object.__setattr__(motion, "_link_directions", (et, nt, eb, nb))  # of these very angles: `link_directions`
    return motion


def platform_jacobian(robot: Robot, pose: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """A (n,3,3) with A x' = diag(e(beta_i) . B_q,i) q': row i = [e(beta_i), (J R c_i) . e(beta_i)]
    (for an RRR leg e(beta) . B_q = l1 sin(beta - theta))."""
    _, arm = platform_vertices(robot, pose)
    eb = unit(beta)
    return np.concatenate([eb, dot(arm @ J.T, eb)[..., None]], axis=-1)


def forward_kinematics(robot: Robot, joint: np.ndarray, guess_pose: np.ndarray,
                       tol: float = 1e-14, max_iter: int = 50, t: np.ndarray | None = None) -> np.ndarray:
    """Platform pose (n,3) for the actuated coordinates (n,3), by Newton from guess_pose.

    Solves |C_i(pose) - B_i|^2 = l2^2 for the three legs; the assembly mode is the one nearest
    the guess. Raises ScenarioError if Newton does not converge, naming the first instant (of the
    times `t`, if given) and the leg that most likely cannot reach (`_unassembled`)."""
    joint = np.atleast_2d(np.asarray(joint, dtype=float))
    pose = np.array(np.atleast_2d(guess_pose), dtype=float)
    elbow = joint_points(robot, joint)
    l2 = robot.distal_lengths
    with np.errstate(all="ignore"):  # an instant without a pose diverges: refused below, not warned about
        for _ in range(max_iter):
            vertex, arm = platform_vertices(robot, pose)
            d = vertex - elbow
            f = dot(d, d) - l2**2
            jac = 2.0 * np.concatenate([d, dot(d, arm @ J.T)[..., None]], axis=-1)
            try:
                step = np.linalg.solve(jac, -f[..., None])[..., 0]
            except np.linalg.LinAlgError:  # an instant's iterate met a singular Jacobian
                break
            pose += step
            if np.max(np.abs(step)) < 10.0 * tol:
                return pose
    raise ScenarioError(_unassembled(robot, joint, guess_pose, f, t))


def _unassembled(robot: Robot, joint: np.ndarray, guess_pose: np.ndarray, residual: np.ndarray,
                 t: np.ndarray | None) -> str:
    """Why forward kinematics found no pose: the first instant whose legs do not close, and there
    the leg whose joint point B (elbow or slider) lies farthest from where the guessed (nominal)
    pose puts it: the leg a joint motion drove out of reach."""
    open_legs = ~(np.abs(residual) <= 1e-9 * robot.distal_lengths**2)  # non-finite included
    k = int(np.argmax(open_legs.any(axis=1))) if open_legs.any() else 0
    when = f"t = {float(t[k]):.6g} s" if t is not None and len(np.atleast_1d(t)) > k else f"sample {k}"
    nominal, _ = _ik_joints(robot, platform_vertices(robot, np.atleast_2d(guess_pose)[k:k + 1])[0])
    given = joint[k:k + 1]
    # an angle's nominal value on the same turn as the given one
    nominal = per_leg(robot, given + np.angle(np.exp(1j * (nominal - given))), lambda: nominal)
    departure = np.linalg.norm(joint_points(robot, given)[0] - joint_points(robot, nominal)[0], axis=-1)
    i = int(np.argmax(departure))
    leg = robot.legs[i]
    coordinate, unit_ = (f"s_{i + 1}", "m") if leg.prismatic else (f"theta_{i + 1}", "rad")
    point = "slider" if leg.prismatic else "elbow"
    return (f"forward kinematics found no platform pose at {when} for the joint motion: leg {i + 1} ({leg.kind}) "
            f"at {coordinate} = {given[0, i]:.6g} {unit_} (the nominal trajectory's {nominal[0, i]:.6g} {unit_}) "
            f"puts its {point} {departure[i]:.4f} m from where the trajectory has it: the legs do not close "
            "(a leg driven out of reach)")


def motion_from_joints(robot: Robot, t: np.ndarray, joint: np.ndarray, joint_d: np.ndarray,
                       joint_dd: np.ndarray, guess_pose: np.ndarray) -> RigidMotion:
    """Rigid motion of all links when the actuators follow q(t) (forward kinematics + rates)."""
    pose = forward_kinematics(robot, joint, guess_pose, t=t)
    l1, l2 = robot.proximal_lengths, robot.distal_lengths
    theta = _proximal_angles(robot, joint)
    elbow = joint_points(robot, joint)
    vertex, arm = platform_vertices(robot, pose)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    A = platform_jacobian(robot, pose, beta)
    # e(beta) . B_q of each leg: l1 sin(beta - theta) (RRR), e(beta) . d (PRR)
    s = np.sin(beta - theta)
    along = per_leg(robot, l1 * s, lambda: dot(unit(beta), robot.rail_directions[None]))
    pose_d = np.linalg.solve(A, (per_leg(robot, l1 * s * joint_d, lambda: along * joint_d))[..., None])[..., 0]
    # beta' from the velocity loop, then the acceleration loop dotted with e(beta) (eliminates beta'')
    vertex_d, _ = vertex_rates(pose_d, np.zeros_like(pose_d), arm)
    _, beta_d = solve_link_rates(robot, theta, beta, vertex_d)
    # e(beta) . B'' of each leg
    elbow_acc = per_leg(robot, l1 * s * joint_dd - l1 * joint_d**2 * np.cos(beta - theta), lambda: along * joint_dd)
    rhs = elbow_acc - l2 * beta_d**2 + pose_d[:, None, 2] ** 2 * dot(arm, unit(beta))
    pose_dd = np.linalg.solve(A, rhs[..., None])[..., 0]
    motion = inverse_kinematics(robot, t, pose, pose_d, pose_dd)
    angle_gap = np.abs(np.angle(np.exp(1j * (motion.joint - joint))))
    mismatch = np.max(per_leg(robot, angle_gap, lambda: np.abs(motion.joint - joint)))
    if mismatch > 1e-8:
        raise ScenarioError(
            f"the joint motion leaves the assembly mode branches={robot.branches.astype(int).tolist()} "
            f"(mismatch {mismatch:.2e} rad or m)")
    # keep the given joint coordinates (same branch, identical up to round-off and 2 pi)
    joint, joint_d, joint_dd = (np.asarray(x, dtype=float) for x in (joint, joint_d, joint_dd))
    return RigidMotion(**{**motion.fields(), "joint": joint, "joint_d": joint_d, "joint_dd": joint_dd,
                          "theta": _proximal_angles(robot, joint),
                          "theta_d": per_leg(robot, joint_d, lambda: motion.theta_d),
                          "theta_dd": per_leg(robot, joint_dd, lambda: motion.theta_dd)})


def commanded_motion(scenario: Scenario, t: np.ndarray, joint_motion=None) -> RigidMotion:
    """The rigid motion the actuators are driven along at times t: the rigid inverse kinematics of
    the scenario's trajectory, or the given `JointMotion` (then the pose follows by forward
    kinematics)."""
    t = np.asarray(t, dtype=float)
    pose, pose_d, pose_dd = nominal_pose(scenario.trajectory, t)
    if joint_motion is None:
        return inverse_kinematics(scenario.robot, t, pose, pose_d, pose_dd)
    robot = scenario.robot
    joint_motion.check(robot)
    joint, joint_d, joint_dd = joint_motion.evaluate(t)
    # align the file's angles with the branch's representatives (multiples of 2 pi)
    joint0 = inverse_kinematics(robot, t[:1], pose[:1], pose_d[:1], pose_dd[:1]).joint[0]
    turns = np.where(robot.prismatic, 0.0, np.round((joint[0] - joint0) / (2.0 * np.pi)))
    joint = joint - 2.0 * np.pi * turns
    return motion_from_joints(robot, t, joint, joint_d, joint_dd, pose)


def serial_measure(robot: Robot, theta: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Distance of each leg from its serial singularity (n,3), 0 there: |sin(beta - theta)| for an
    RRR leg (active and passive link aligned), |e(beta) . d| for a PRR leg (link across its rail)."""
    return per_leg(robot, np.abs(np.sin(beta - theta)), lambda: np.abs(dot(unit(beta), robot.rail_directions[None])))


def singularity_margins(robot: Robot, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At each pose (n,3): the reach measures (n,3) (|.| > 1: out of reach, `_ik_joints`), the
    serial measure (n,3) (`serial_measure`), the inverse condition number of the platform Jacobian
    (n,) (orientation column per circumradius) and the platform joints (n,3,2)."""
    vertex, _ = platform_vertices(robot, pose)
    joint, cos_g = _ik_joints(robot, vertex)
    theta = _proximal_angles(robot, joint)
    elbow = joint_points(robot, joint)
    to_vertex = vertex - elbow
    beta = np.arctan2(to_vertex[..., 1], to_vertex[..., 0])
    serial = serial_measure(robot, theta, beta)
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
    if not extra:
        return np.zeros(0)
    # np.setdiff1d's sorted, distinct values not in (sorted) t, without its np.unique, whose first call
    # imports numpy.ma (11 ms of a `flex3rrr run` process)
    x = np.sort(np.concatenate(extra))
    x = x[np.concatenate(([True], x[1:] != x[:-1]))]
    at = np.minimum(np.searchsorted(t, x), len(t) - 1)
    return x[t[at] != x]


_CHECKED: dict[str, None] = {}  # (robot, trajectory, grid) found good: a sweep's cases share them


def check_trajectory(scenario: Scenario) -> None:
    """Refuse a trajectory that leaves the workspace or comes near a singularity, naming the first
    instant where it does; checked on `check_times` (integration grid plus the extrema). A
    trajectory found good is remembered by what decides it (the robot's geometry, the trajectory's
    content, a table's numbers by their hash, and the grid), so the cases of a sweep that share
    them are checked once."""
    key = repr((scenario.robot.geometry(), scenario.trajectory.content(), finest_step(scenario)))
    if key in _CHECKED:
        return
    _check_trajectory(scenario)
    if len(_CHECKED) >= 256:
        _CHECKED.pop(next(iter(_CHECKED)))
    _CHECKED[key] = None


def _check_trajectory(scenario: Scenario) -> None:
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
        raise ScenarioError(f"trajectory unreachable at {when}: {out_of_reach(robot, i, vertex[k, i])}")
    if (serial[k] < SERIAL_TOLERANCE).any():
        i = int(np.argmin(serial[k]))
        value, limit = compared(serial[k, i], SERIAL_TOLERANCE)
        what = (f"link of leg {i + 1} (PRR) nearly perpendicular to its rail (|cos(beta - rail angle)| = "
                if robot.legs[i].prismatic else f"links of leg {i + 1} (RRR) nearly aligned (|sin(beta - theta)| = ")
        raise ScenarioError(f"trajectory too close to a serial singularity at {when}: {what}{value} < {limit})")
    value, limit = compared(inv_cond[k], PARALLEL_TOLERANCE)
    raise ScenarioError(
        f"trajectory too close to a parallel singularity at {when}: inverse condition number of "
        f"the platform Jacobian {value} < {limit}")
