"""Rigid-body inverse dynamics of the robot on any legs: driving forces and moments, kinetic and
potential energy, the joint forces of the rigid motion.

Bodies, per leg: the proximal body (an RRR leg's active link, a uniform rod about A_i; none on a
PRR leg), the mass at the joint point B_i (an RRR leg's elbow: one lumped mass from each link end
meeting there; a PRR leg's slider: its mass and the lumped mass of the link end it carries), the
distal link (uniform rod), the lumped mass at the platform joint; and the platform (mass m_P at P,
inertia I_P). The lumped mass on a base axis does not move.

Driving forces by virtual power: for every virtual platform velocity x*, the actuators' power
tau . q* equals the power of the inertia and gravity forces of all bodies,

    sum_i tau_i q*_i = sum_b [m_b (a_b - g) . v*_b + I_b alpha_b omega*_b],

where every body velocity is linear in x*. Taking x* along X, Y, phi gives J_q^T tau = Q. tau_i is
a moment (N m) on an RRR leg's active link, a force (N) along a PRR leg's rail.
"""
from __future__ import annotations

import numpy as np

from planar_robot.description import Robot, Scenario
from planar_robot.kinematics import (
    RigidMotion, commanded_motion, cross, dot, link_rate_axes, link_rates_on_axes, normal, per_leg, per_vector,
    perpendicular, platform_vertices, solve_link_rates, unit, vertex_rates, vertex_velocities,
)
from planar_robot.response import Response, pose_errors


def link_masses(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Mass (3,) of each leg's proximal link (0 on a PRR leg) and of its distal link."""
    proximal = [0.0 if leg.prismatic else leg.links[0].mass_per_length * leg.link_lengths[0] for leg in robot.legs]
    distal = [leg.links[-1].mass_per_length * leg.distal_length for leg in robot.legs]
    return np.array(proximal), np.array(distal)


def body_inertia(scenario: Scenario) -> list[tuple[np.ndarray | float, np.ndarray | float]]:
    """(mass, inertia about the centre of mass) of the moving bodies, in the order of
    `body_states`: per leg (arrays (3,)) and the platform."""
    r = scenario.robot
    m1, m2 = link_masses(r)
    l1, l2 = r.proximal_lengths, r.distal_lengths
    joint_mass = np.array([leg.slider_mass + r.lumped_mass if leg.prismatic else 2.0 * r.lumped_mass
                           for leg in r.legs])
    return [
        (m1, m1 * l1**2 / 12.0),                # active link (none on a PRR leg)
        (joint_mass, 0.0),                      # elbow: one lumped mass from each link; or the slider
        (m2, m2 * l2**2 / 12.0),                # passive link
        (r.lumped_mass, 0.0),                   # platform joint
        (r.platform_mass, r.platform_inertia),  # platform
    ]


def moving_mass(scenario: Scenario) -> float:
    """The mass that moves with the robot (kg): the bodies of `body_inertia` (every link's rod, the
    lumped masses at the elbows, sliders and platform joints, the sliders, the platform); the lumped
    mass on a motor's axis stays put and is not counted (the objective of a design study)."""
    *legs, (platform, _) = body_inertia(scenario)  # the leg bodies (one per leg each), the platform
    return float(sum(np.sum(np.broadcast_to(m, (3,))) for m, _ in legs) + platform)


def body_states(scenario: Scenario, motion: RigidMotion, pose_d: np.ndarray | None = None):
    """Centre-of-mass position, velocity and angular velocity of each body, (n,k,2) and (n,k)
    with k = 3 legs (k = 1 for the platform), and the rates q' (n,3) of the actuated coordinates.
    With `pose_d` the velocities are those of that (virtual) platform velocity instead of the
    motion's own."""
    r = scenario.robot
    l1, l2 = per_vector(r.proximal_lengths), per_vector(r.distal_lengths)
    if pose_d is None:
        pose_d, joint_d, beta_d = motion.pose_d, motion.joint_d, motion.beta_d
    else:
        _, arm = platform_vertices(r, motion.pose)
        vertex_d, _ = vertex_rates(pose_d, np.zeros_like(pose_d), arm)
        joint_d, beta_d = solve_link_rates(r, motion.theta, motion.beta, vertex_d)
    nt, nb = normal(motion.theta), normal(motion.beta)
    et, eb = unit(motion.theta), unit(motion.beta)
    velocities = body_velocities(r, nt, nb, pose_d, joint_d, beta_d)
    positions = [motion.base[None] + 0.5 * l1 * et, motion.elbow, motion.elbow + 0.5 * l2 * eb, motion.vertex,
                 motion.pose[:, None, :2]]
    return [(x, v, w) for x, (v, w) in zip(positions, velocities)], joint_d


def body_velocities(r: Robot, nt: np.ndarray, nb: np.ndarray, pose_d: np.ndarray, joint_d: np.ndarray,
                    beta_d: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Centre-of-mass velocity and angular velocity of each body (`body_states`' order) from the
    platform's velocity, the rates of the actuated coordinates and of the distal links, and the
    normals n(theta), n(beta) of the links."""
    l1, l2 = per_vector(r.proximal_lengths), per_vector(r.distal_lengths)
    v_elbow = per_leg(r, l1 * joint_d[..., None] * nt, lambda: joint_d[..., None] * r.rail_directions)
    v_vertex = v_elbow + l2 * beta_d[..., None] * nb
    zero = np.zeros_like(joint_d)
    theta_d = per_leg(r, joint_d, lambda: zero)
    return [
        (0.5 * l1 * theta_d[..., None] * nt, theta_d),
        (v_elbow, zero),
        (v_elbow + 0.5 * l2 * beta_d[..., None] * nb, beta_d),
        (v_vertex, zero),
        (pose_d[:, None, :2], pose_d[:, None, 2]),
    ]


def body_accelerations(scenario: Scenario, motion: RigidMotion,
                       link_directions: tuple[np.ndarray, ...] | None = None):
    """Centre-of-mass acceleration (n,k,2) and angular acceleration (n,k) of each body
    (link_directions: e(theta), n(theta), e(beta), n(beta) of the motion when at hand, else the
    motion's own, `RigidMotion.link_directions`)."""
    r = scenario.robot
    l1, l2 = per_vector(r.proximal_lengths), per_vector(r.distal_lengths)
    td, tdd, bd, bdd = (x[..., None] for x in (motion.theta_d, motion.theta_dd, motion.beta_d, motion.beta_dd))
    et, nt, eb, nb = motion.link_directions() if link_directions is None else link_directions
    zero = np.zeros_like(motion.theta)
    return [
        (0.5 * l1 * (tdd * nt - td**2 * et), motion.theta_dd),
        (motion.elbow_dd, zero),
        (motion.elbow_dd + 0.5 * l2 * (bdd * nb - bd**2 * eb), motion.beta_dd),
        (motion.vertex_dd, zero),
        (motion.pose_dd[:, None, :2], motion.pose_dd[:, None, 2]),
    ]


def driving_moments(scenario: Scenario, motion: RigidMotion) -> np.ndarray:
    """Driving forces (n,3): the moment the motor applies to an RRR leg's active link
    (counter-clockwise positive), the force along the rail on a PRR leg's slider."""
    r = scenario.robot
    g = np.asarray(scenario.gravity.vector, dtype=float)
    inertia = body_inertia(scenario)
    n = len(motion.t)
    # what the three virtual velocities share: the links' directions, the platform arms, the rate equations' axes
    et, nt, eb, nb = motion.link_directions()
    loads = [(a - g, alpha) for a, alpha in body_accelerations(scenario, motion, (et, nt, eb, nb))]
    _, arm = platform_vertices(r, motion.pose)
    Jarm = perpendicular(arm)  # the vertices' velocity per unit platform rotation, the same for every k
    axes = link_rate_axes(r, motion.theta, motion.beta, (nt, nb))
    Q = np.zeros((n, 3))
    J_q = np.zeros((n, 3, 3))  # J_q[:, i, k] = q*_i for the unit virtual velocity k
    for k in range(3):
        virtual = np.zeros((n, 3))
        virtual[:, k] = 1.0
        joint_d, beta_d = link_rates_on_axes(*axes, vertex_velocities(virtual, Jarm))
        for (m, I), (v, w), (a_g, alpha) in zip(inertia, body_velocities(r, nt, nb, virtual, joint_d, beta_d), loads):
            power = m * dot(a_g, v)
            if not (np.isscalar(I) and I == 0.0):  # a point mass: no rotation term (it would add zeros)
                power += I * alpha * w
            Q[:, k] += leg_sum(power)
        J_q[:, :, k] = joint_d
    return np.linalg.solve(np.swapaxes(J_q, 1, 2), Q[..., None])[..., 0]


def leg_sum(x: np.ndarray) -> np.ndarray:
    """x (n, k) summed over its k legs (or one platform) in np.sum's order, 0 + x_0 + x_1 + ...,
    written out (a reduction over so short an axis costs eight times as much; the same bits, a
    zero's sign included)."""
    total = 0.0 + x[:, 0]
    for j in range(1, x.shape[1]):
        total = total + x[:, j]
    return total


def kinetic_energy(scenario: Scenario, motion: RigidMotion) -> np.ndarray:
    """Kinetic energy (n,) of the rigid robot."""
    total = 0.0
    for (m, I), (_, v, w) in zip(body_inertia(scenario), body_states(scenario, motion)[0]):
        total = total + np.sum(0.5 * m * np.einsum("nbk,nbk->nb", v, v) + 0.5 * I * w**2, axis=1)
    return total


def potential_energy(scenario: Scenario, motion: RigidMotion) -> np.ndarray:
    """Potential energy (n,) of gravity, -sum m g . r."""
    g = np.asarray(scenario.gravity.vector, dtype=float)
    total = 0.0
    for (m, _), (r, _, _) in zip(body_inertia(scenario), body_states(scenario, motion)[0]):
        total = total - np.sum(m * (r @ g), axis=1)
    return total


def simulate_rigid(scenario: Scenario, joint_motion=None) -> Response:
    """The `rigid` model: rigid-body motion and driving moments at the output instants."""
    return rigid_response(scenario, commanded_motion(scenario, scenario.output_times(), joint_motion))


def rigid_response(scenario: Scenario, motion: RigidMotion) -> Response:
    """The `rigid` model's response along `motion`, the scenario's commanded motion at its instants
    (it depends on the geometry and the trajectory alone: cases that differ in masses share it)."""
    t = motion.t
    return Response.from_errors(t, pose_errors(scenario, t, motion.pose), driving_moments(scenario, motion))


def joint_forces(scenario: Scenario, motion: RigidMotion, rotary_inertia: float = 0.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Forces of the rigid motion at the joints, each (n, 3, 2) global: F on the platform from
    distal link i at C_i, and G on distal link i at B_i (from the active link of an RRR leg, from
    the slider of a PRR leg).

    The end lumped masses belong to the links (as in the KED links): active link with its elbow mass,
    distal link with the masses at both its ends. Unknowns F_i from the platform's
    Newton-Euler equations and each passive link's moment balance about its elbow (a pin):
        sum_i F_i = m_P (a_P - g),   sum_i (C_i - P) x F_i = I_P phi'',
        (C_i - B_i) x F_i = -(moment about B_i of the passive link's inertia and gravity forces);
    then G_i from the distal link's Newton equation. rotary_inertia: rho I per unit length of the
    distal links' sections (a number or one per leg), added to the rods' inertia (the KED links
    carry it)."""
    r = scenario.robot
    g = np.asarray(scenario.gravity.vector, dtype=float)
    l2, m_l = r.distal_lengths, r.lumped_mass
    m2 = link_masses(r)[1]
    I2 = m2 * l2**2 / 12.0 + rotary_inertia * l2
    _, (a_b, _), (a_cm, beta_dd), (a_c, _), _ = body_accelerations(scenario, motion)
    n = len(motion.t)
    lever = motion.vertex - motion.elbow                     # C_i - B_i
    cm = 0.5 * lever                                         # centre of the rod from B_i
    # moment about B_i of the passive link's inertia forces -m (a - g), its rod and tip mass
    inertia_moment = -(m2 * cross(cm, a_cm - g) + I2 * beta_dd + m_l * cross(lever, a_c - g))
    arm = motion.vertex - motion.pose[:, None, :2]
    A = np.zeros((n, 6, 6))
    b = np.zeros((n, 6))
    for i in range(3):
        cols = slice(2 * i, 2 * i + 2)
        A[:, 0, 2 * i] = A[:, 1, 2 * i + 1] = 1.0
        A[:, 2, cols] = np.stack([-arm[:, i, 1], arm[:, i, 0]], -1)    # (C_i - P) x F_i
        A[:, 3 + i, cols] = np.stack([-lever[:, i, 1], lever[:, i, 0]], -1)
        b[:, 3 + i] = -inertia_moment[:, i]  # (C - B) x (-F) + inertia moment = 0
    A[:, 3:] *= -1.0
    b[:, :2] = r.platform_mass * (motion.pose_dd[:, :2] - g)
    b[:, 2] = r.platform_inertia * motion.pose_dd[:, 2]
    F = np.linalg.solve(A, b[..., None])[..., 0].reshape(n, 3, 2)
    G = F + m2[:, None] * (a_cm - g) + m_l * (a_b - g) + m_l * (a_c - g)
    return F, G
