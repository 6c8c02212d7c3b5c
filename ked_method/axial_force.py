"""The axial force N0 of the rigid motion in the links (the geometric stiffness's prestress).

Owns the forces the rigid robot's joints carry along the commanded motion (`rigid_joint_forces`,
from the rigid inverse dynamics of `planar_robot.dynamics`) and, from them, the exact N0 per
element of every link (`axial_forces`). The KED quasi-static solution gives the same N0 with the
full FE model: that check is `assembly.quasi_static_axial_forces`.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.dynamics import joint_forces
from planar_robot.kinematics import dot

from .layout import RobotModel, link_groups, stack_chains

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion


def motion_at(motion: RigidMotion, idx: np.ndarray) -> RigidMotion:
    """The rigid motion at the time indices idx; every instant in order: the motion itself (a
    motion is never written into, so the copy would only cost)."""
    idx = np.asarray(idx)
    if idx.dtype.kind in "iu" and len(idx) == len(motion.t) and np.array_equal(idx, np.arange(len(idx))):
        return motion
    return replace(motion, **{f.name: getattr(motion, f.name)[idx] for f in fields(motion) if f.name != "base"})


def rigid_joint_forces(model: RobotModel, motion: RigidMotion) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) (n, 3, 2) of the rigid robot of the links' masses along the motion
    (`planar_robot.dynamics.joint_forces`): -G acts on the active link at its tip B, -F on the
    passive link at its tip C (rotary inertia as the model's terms say)."""
    # rho I of each leg's link to the platform (the KED links carry their rotary inertia)
    rho_i = (np.array([leg.links[-1].rotary_inertia_per_length for leg in model.rigid.robot.legs])
             if model.terms.rotary_inertia else 0.0)
    return joint_forces(model.rigid, motion, rotary_inertia=rho_i)


def forces_at(forces: tuple[np.ndarray, np.ndarray], idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joint forces (F, G) of a motion's every instant (`rigid_joint_forces`) at its indices idx."""
    return forces[0][idx], forces[1][idx]


def axial_forces(model: RobotModel, motion: RigidMotion, idx: np.ndarray, frames: list[tuple[np.ndarray, ...]],
                 groups: list | None = None, forces: tuple[np.ndarray, np.ndarray] | None = None) -> list[np.ndarray]:
    """N0 of the rigid motion per link group ((k n, n_e), N_left per element), exactly: the axial
    component of the force at the link's tip joint (rigid inverse dynamics, `joint_forces`) plus
    the axial inertia load of the part of the link beyond each element's left node x0,
        N0(x0) = F_tip . e1 - m_tip (ax - w^2 L) - rho A [ax (L - x0) - w^2 (L^2 - x0^2) / 2],
    from the link groups' frames (`constraints.frame_motion`; groups: those links' groups, default
    all of `link_groups`; forces: the motion's `rigid_joint_forces` at its every instant when at
    hand, None: computed at idx here; joint_forces is pointwise in time, so either gives N0's bits)."""
    F, G = rigid_joint_forces(model, motion_at(motion, idx)) if forces is None else forces_at(forces, idx)
    m_tip = model.rigid.robot.lumped_mass
    out = []
    for group, (a, w, e, ax, ay) in zip(link_groups(model) if groups is None else groups, frames):
        rl = group[0].reduced
        tip = stack_chains(-G if group[0].active else -F, [lm.chain for lm in group])  # force on the link
        e1 = np.stack([np.cos(a), np.sin(a)], -1)
        L = rl.link.length
        x0 = np.arange(rl.link.n_elements) * rl.link.element_length
        beyond = np.outer(ax, L - x0) - np.outer(w**2, (L**2 - x0**2) / 2)
        N0 = dot(tip, e1) - m_tip * (ax - w**2 * L)
        out.append(N0[:, None] - rl.mass_per_length * beyond)
    return out
