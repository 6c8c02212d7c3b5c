"""The deformed shape of the robot: the centre lines of its links and the platform pose at
given instants (`LinkShapes`), and mode shapes of the locked robot (`ModeShapes`).

Every model gives its shapes in this one form (global coordinates, m), so that drawings and checks
do not depend on the model: KED from its element shape functions (`ked_method.shapes`), Exudyn
from its nodes (`reference_exudyn.shapes`), rigid models as straight links (`rigid_shapes` here).

Layout of `points`: (instant, leg i, link [active, passive], point along the link, xy). Point k
of a link sits at the arc coordinate x_k = L k / (p - 1) of the undeformed link, from its root
(A_i for the active link, the elbow B_i for the passive link) to its tip (B_i, C_i). A PRR leg
has one link, in the passive (distal) slot; its active slot has length 0 and sits at the slider.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planar_robot.kinematics import RigidMotion, commanded_motion, unit, normal
from planar_robot.response import pose_errors
from planar_robot.description import Robot, Scenario

ACTIVE, PASSIVE = 0, 1
DEFAULT_POINTS = 21  # points per link: smooth enough to see the bending of four cubic elements


@dataclass(frozen=True)
class LinkShapes:
    """Centre lines of the links (n, 3, 2, p, 2) and the actual platform pose (n, 3) at times t;
    `errors` = actual minus the scenario's nominal pose (the response's dx, dy, dphi)."""

    t: np.ndarray
    points: np.ndarray
    pose: np.ndarray
    errors: np.ndarray

    @property
    def platform_joints(self) -> np.ndarray:
        """Tips of the passive links (n, 3, 2): where the platform joints C_i sit."""
        return self.points[:, :, PASSIVE, -1, :]


@dataclass(frozen=True)
class ModeShapes:
    """Natural modes of the robot locked at one pose: frequencies (m,) in Hz, the undeformed
    centre lines (3, 2, p, 2) and pose (3,), and per mode the displacement of the centre-line
    points (m, 3, 2, p, 2) and of the platform (m, 3: dx, dy, dphi), scaled so that the largest
    displacement of a link point is 1 (so a magnification is a length, m)."""

    frequencies: np.ndarray
    nominal: np.ndarray
    pose: np.ndarray
    displacement: np.ndarray
    platform: np.ndarray


def arc_coordinates(length: float, points_per_link: int) -> np.ndarray:
    """x_k = L k / (p - 1), k = 0 .. p - 1."""
    if points_per_link < 2:
        raise ValueError(f"points_per_link must be at least 2, got {points_per_link}")
    return np.linspace(0.0, length, points_per_link)


def sample_motion(motion: RigidMotion, idx: np.ndarray) -> RigidMotion:
    """The rigid motion at the instants idx (the fixed bases kept; idx a slice: views, not copies)."""
    return RigidMotion(**{k: (v if k == "base" else v[idx]) for k, v in motion.fields().items()})


def link_lengths(robot: Robot) -> np.ndarray:
    """(3, 2): per leg the lengths of its two link slots [proximal, distal]; a PRR leg's proximal
    slot has length 0 (its points all sit at the slider)."""
    return np.column_stack([robot.proximal_lengths, robot.distal_lengths])


def link_frames(motion: RigidMotion, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Origins (n, 3, 2, 2) and angles (n, 3, 2) of the links' nominal frames: A_i and theta_i
    for the active link (a PRR leg: the slider and its rail's angle), B_i and beta_i for the
    passive (distal) link."""
    n = len(motion.t)
    base = np.broadcast_to(motion.base, (n, 3, 2))
    if not robot.all_revolute:  # a PRR leg's proximal slot sits at the slider
        base = np.where(robot.prismatic[:, None], motion.elbow, base)
    origin = np.stack([base, motion.elbow], axis=2)
    angle = np.stack([motion.theta, motion.beta], axis=2)
    return origin, angle


def in_link_frames(motion: RigidMotion, robot: Robot, local: np.ndarray) -> np.ndarray:
    """Global points O + R(a) [x + u, v] from the local displacements `local` (n, 3, 2, p, 2)
    = (u, v) at the arc coordinates of each link."""
    origin, angle = link_frames(motion, robot)
    p = local.shape[3]
    x = np.array([[arc_coordinates(L, p) for L in leg] for leg in link_lengths(robot)])  # (3, 2, p)
    e, nrm = unit(angle)[..., None, :], normal(angle)[..., None, :]     # (n, 3, 2, 1, 2)
    along = x[None, :, :, :, None] + local[..., 0:1]
    return origin[..., None, :] + along * e + local[..., 1:2] * nrm


def straight_links(motion: RigidMotion, robot: Robot, points_per_link: int = DEFAULT_POINTS) -> np.ndarray:
    """Centre lines (n, 3, 2, p, 2) of the rigid links of a rigid motion."""
    n = len(motion.t)
    return in_link_frames(motion, robot, np.zeros((n, 3, 2, points_per_link, 2)))


def rigid_shapes(scenario: Scenario, joint_motion=None, points_per_link: int = DEFAULT_POINTS) -> LinkShapes:
    """Shapes of a rigid model at the output instants: straight links along the commanded motion."""
    t = scenario.output_times()
    motion = commanded_motion(scenario, t, joint_motion)
    return LinkShapes(t, straight_links(motion, scenario.robot, points_per_link), motion.pose,
                      pose_errors(scenario, t, motion.pose))


def tip_deflection(points: np.ndarray, motion: RigidMotion, robot: Robot) -> np.ndarray:
    """Tip deflection of each link relative to its nominal chord (n, 3, 2), m: the displacement of
    the tip relative to the root across the link's nominal direction, n(a) . (r_tip - r_root -
    L e(a)); in the link frame of the KED model this is v(L) - v(0). `points`: centre lines
    (n, 3, 2, p, 2); `motion`: the rigid motion at the same instants."""
    _, angle = link_frames(motion, robot)
    chord = points[:, :, :, -1, :] - points[:, :, :, 0, :]
    lengths = link_lengths(robot)[None, :, :, None]
    return np.einsum("nika,nika->nik", chord - lengths * unit(angle), normal(angle))


def normalise_modes(displacement: np.ndarray, platform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale each mode so that its largest link-point displacement is 1, with the sign that makes
    the largest component positive (the sign of an eigenvector is arbitrary)."""
    d, pl = displacement.copy(), platform.copy()
    for m in range(len(d)):
        flat = d[m].reshape(-1)
        s = np.max(np.linalg.norm(d[m], axis=-1))
        if s > 0:
            sign = np.sign(flat[np.argmax(np.abs(flat))]) or 1.0
            d[m] *= sign / s
            pl[m] *= sign / s
    return d, pl
