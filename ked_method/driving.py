"""The driving moments of the KED solution: what each motor applies to its active link.

Owns `driving_moments` in plain numpy, from Q and Q' through the active links' transformations:
minus the root bending moment EI (k + beta k') of the active link. The compiled time loop
computes the same moments (`ked_method.time_loop.driving_moments`); this is their reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .constraints import frame_motion, transformation
from .layout import RobotModel, link_groups

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion


def driving_moments(model: RobotModel, motion: RigidMotion, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Moment the motor applies to each active link: minus the root bending moment EI (k + beta k').

    The bending moment includes the viscous (Kelvin-Voigt) part of the stiffness-proportional
    damping: it is what the root carries (equal to the FE reaction at the clamped rotation)."""
    n = len(Q)
    idx = np.arange(n)
    active = link_groups(model)[0]
    a, w, e, _, _ = frame_motion(active, motion, idx, model.gravity)
    T, Td, _ = transformation(active, motion, idx, a, w, e)
    Qc = np.concatenate([Q[:, lm.columns] for lm in active])
    Vc = np.concatenate([V[:, lm.columns] for lm in active])
    y = np.einsum("nrc,nc->nr", T, Qc)
    y_d = np.einsum("nrc,nc->nr", T, Vc) + np.einsum("nrc,nc->nr", Td, Qc)
    row = model.root_curvature[0]
    # EI th'(0+) is the moment the link exerts on the motor: the motor's is its opposite
    tau = 0.0 - model.bending_stiffness * (y @ row + model.beta * (y_d @ row))  # (no -0.0 at rest)
    out = np.zeros((n, 3))
    for j, lm in enumerate(active):
        out[:, lm.chain] = tau[j * n:(j + 1) * n]
    return out
