"""The driving forces of the KED solution: what each actuator applies.

Owns, in plain numpy: `driving_moments`, from Q and Q' through the active links'
transformations, minus the root bending moment EI (k + beta k') of an RRR leg's active link (the
compiled time loop computes the same moments, `ked_method.time_loop.driving_moments`; this is
their reference; an active link on a rigid passive link, whose tip carries ked2's offset c_a(Q1),
only here); and `pinned_drives`, the efforts of the legs whose link to the platform is pinned
at a point of prescribed motion, from the reaction of that root pin,
    r = [M y'' + C y' + K y - f]_root (u, v),
the force the point exerts on the link at its root, in the link frame: the root rows of the link's
equations, whose root translations the point holds at zero. r carries the rigid part too (f holds
the rigid inertia loads), as the RRR legs' root moment does. A PRR leg's actuator applies to its
slider, along the rail d, the slider's own inertia and gravity plus that reaction,
    tau = m_s (B'' - g) . d + d . R(beta) r;
the motor of a rigid active link (an RRR leg, `flexible = [false, true]`) its inertia about A
(rod, section's rotary inertia, the elbow's lumped mass), the moment of gravity and of that reaction,
    tau = I_A theta'' - (B - A)/2 x m_1 g - (B - A) x m_l g + (B - A) x R(beta) r.
A rigid link to the platform from such a point (kind rigid_pinned: a PRR leg's rigid link, an
all-rigid RRR leg's passive link) carries besides its axial constraint force, the multiplier of its
length (`second_order.ConstraintTerms`: tension Lambda, from the platform's residual E_z = G^T lambda,
Lambda = -lambda), which acts on its root along the link, and with ked2 along its rotation s1 / L
beyond the rigid motion's N0_mean that its geometric stiffness carries:
    r += -[Lambda, (Lambda1 - N0_mean) s1 / L]   (link frame; the second part with ked2 only).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planar_robot.kinematics import cross

from .axial_force import axial_forces
from .constraints import constrained_links, dependent_columns, frame_motion, null_space_map, rotation_transpose, transformation
from .layout import ACTIVE_KINDS, RobotModel, link_groups
from .moving_frame import link_equations
from .second_order import constraint_terms, forcing_history, link_forcing, platform_residual, rigid_leg_terms, rigid_legs

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion


def driving_moments(model: RobotModel, motion: RigidMotion, Q: np.ndarray, V: np.ndarray,
                    first: tuple[np.ndarray, ...] | None = None, kinds: tuple[str, ...] = ACTIVE_KINDS) -> np.ndarray:
    """Moment the motor applies to each active link: minus the root bending moment EI (k + beta k').

    The bending moment includes the viscous (Kelvin-Voigt) part of the stiffness-proportional
    damping: it is what the root carries (equal to the FE reaction at the clamped rotation). With
    `first`, the first pass (Q1, Q1', Q1'') of a `ked2` solution Q = Q1 + Q2: an active link on a
    rigid passive link then has its tip at y = T Q + c_a(Q1), the elbow's second-order offset along
    the rigid link (`second_order.rigid_leg_terms`). kinds: the active links' kinds computed (the
    other legs' columns are zero)."""
    n = len(Q)
    idx = np.arange(n)
    out = np.zeros((n, 3))
    partner = {la.chain: lr for la, lr in rigid_legs(model)}
    for active in (g for g in link_groups(model) if g[0].kind in kinds):
        a, w, e, _, _ = frame_motion(active, motion, idx, model.gravity)
        T, Td, _ = transformation(active, motion, idx, a, w, e)
        Qc = np.concatenate([Q[:, lm.columns] for lm in active])
        Vc = np.concatenate([V[:, lm.columns] for lm in active])
        y = np.einsum("nrc,nc->nr", T, Qc)
        y_d = np.einsum("nrc,nc->nr", T, Vc) + np.einsum("nrc,nc->nr", Td, Qc)
        if first is not None and active[0].kind == "active_on_rigid":
            for j, lm in enumerate(active):
                c_a = rigid_leg_terms(model, lm, partner[lm.chain], motion, idx, *first).c_a
                y[j * n:(j + 1) * n, :2] += c_a[0]
                y_d[j * n:(j + 1) * n, :2] += c_a[1]
        row = model.root_curvature[active[0].chain]
        # EI th'(0+) is the moment the link exerts on the motor: the motor's is its opposite
        EI = model.bending_stiffness[active[0].chain]  # a group's links share their section
        tau = 0.0 - EI * (y @ row + model.beta * (y_d @ row))  # (no -0.0 at rest)
        for j, lm in enumerate(active):
            out[:, lm.chain] = tau[j * n:(j + 1) * n]
    return out


def pinned_drives(model: RobotModel, motion: RigidMotion, Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                  out: np.ndarray, first: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """Write into `out` (n, 3) the effort of each leg whose link to the platform is pinned at a point
    of prescribed motion (module docstring): the force along a PRR leg's rail, the moment of a rigid
    active link's motor; the other legs' columns are kept. With `first`, the first pass
    (Q1, Q1', Q1'') of a `ked2` solution Q = Q1 + Q2: its quadratic terms g (the second pass's
    equation is L y2 = -g) then belong to the root rows too, r = [L y - f + g(y1)]_root."""
    n = len(Q)
    idx = np.arange(n)
    g = np.asarray(model.gravity, float)
    tension = constraint_tension(model, motion, Q, V, A, first) if constrained_links(model) else None
    for group in (g_ for g_ in link_groups(model) if g_[0].kind in ("pinned", "rigid_pinned")):
        frames = frame_motion(group, motion, idx, model.gravity)
        a, w, e, ax, ay = frames
        T, Td, Tdd = transformation(group, motion, idx, a, w, e)
        cols = [Q[:, lm.columns] for lm in group], [V[:, lm.columns] for lm in group], [A[:, lm.columns] for lm in group]
        Qc, Vc, Ac = (np.concatenate(c) for c in cols)
        y = np.einsum("nrc,nc->nr", T, Qc)
        y_d = np.einsum("nrc,nc->nr", T, Vc) + np.einsum("nrc,nc->nr", Td, Qc)
        y_dd = np.einsum("nrc,nc->nr", T, Ac) + 2 * np.einsum("nrc,nc->nr", Td, Vc) + np.einsum("nrc,nc->nr", Tdd, Qc)
        n0 = None
        if model.terms.geometric_stiffness:
            n0 = axial_forces(model, motion, idx, [frames], groups=[group])[0]
        M, C, K, f = link_equations(group[0].reduced, model.terms, w, e, ax, ay, model.alpha, model.beta, n0)
        # the root rows r_a = sum_j A_aj y_j (the matrices are symmetric but C, K are not: rows)
        root = (y_dd @ M[:2].T + np.einsum("nac,nc->na", C[:, :2, :], y_d)
                + np.einsum("nac,nc->na", K[:, :2, :], y) - f[:, :2])   # (k n, 2), link frame
        if first is not None:
            root += link_forcing(model, group, motion, idx, frames, n0, *first)[1][:, :2]
        if group[0].kind == "rigid_pinned":  # its length's constraint force (module docstring)
            root -= np.concatenate([tension[lm.chain] for lm in group])
        R = rotation_transpose(a, w, e)[0].transpose(0, 2, 1)          # R(beta)
        force = np.einsum("nab,nb->na", R, root)                        # on the link, global
        for j, lm in enumerate(group):
            part, i = slice(j * n, (j + 1) * n), lm.chain
            leg = model.rigid.robot.legs[i]
            if leg.prismatic:
                d = leg.rail_direction
                out[:, i] = leg.slider_mass * ((motion.elbow_dd[:, i] - g) @ d) + force[part] @ d
                continue
            arm = motion.elbow[:, i] - motion.base[i]                     # B - A
            l1, links = leg.link_lengths[0], leg.links[0]
            m1, m_l = links.mass_per_length * l1, model.rigid.robot.lumped_mass
            rho_i = links.rotary_inertia_per_length if model.terms.rotary_inertia else 0.0
            inertia = m1 * l1**2 / 3.0 + rho_i * l1 + m_l * l1**2
            gravity = cross(0.5 * arm, m1 * g) + cross(arm, m_l * g)
            out[:, i] = inertia * motion.theta_dd[:, i] - gravity + cross(arm, force[part])
    return out


def constraint_tension(model: RobotModel, motion: RigidMotion, Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                       first: tuple[np.ndarray, ...] | None = None) -> dict[int, np.ndarray]:
    """Per leg with a rigid_pinned link, [Lambda, (Lambda1 - N0_mean) s1 / L] (n, 2) (module
    docstring): Lambda from the generalized force on z the constraints supply, G^T lambda =
    E_z(Q) - f2_z(Q1) (with ked2 the second pass's forcing on z, its constraint terms included)."""
    n = len(Q)
    idx = np.arange(n)
    dependent = dependent_columns(model, motion)
    residual = platform_residual(model, motion, idx, Q, V, A)
    second = np.zeros((n, len(dependent)))
    if first is not None:
        residual = residual - forcing_history(model, motion, *first)[:, model.z_columns]
        ct = constraint_terms(model, motion, idx, *first, dependent)
        if model.terms.axial_force_on_slope:
            length = np.array([lm.reduced.link.length for lm in constrained_links(model)])
            second = (ct.Lambda1 - ct.N0_mean) * ct.s[0] / length
    Lambda = -null_space_map(model, motion, idx, dependent).multipliers(residual)
    return {lm.chain: np.column_stack([Lambda[:, j], second[:, j]]) for j, lm in enumerate(constrained_links(model))}
