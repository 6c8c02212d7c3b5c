"""Strain-gauge channels of the KED robot (`planar_robot.gauges`: mid-span deflection relative to
the chord and surface bending strain of every link) from its coordinates.

A link's DOFs are q_k = Phi_k y_k and y_k = T_k(t) Q (`ked_method.constraints.transformation`); the
element shape functions (`ked_method.element`) give, as rows on q_k, the displacements (u, v) at
the root x = 0, at mid-span x = L/2 and at the tip x = L, and the curvature th'(L/2) of the
cross-section rotation (continuous across nodes: th is C1 in the element's (th, k) Hermite
interpolation, so a mid-span node needs no side). These seven rows are projected on each link's
basis Phi_k once per built robot; after the time loop (nothing is added to it), from the stored
states at the output instants only, they give per link and instant the "readings": the positions
[x + u, v] of the three points in the link frame and the curvature. The deflection and the
curvature do not depend on the frame. With `ked2` Q is Q1 + Q2, and the passive links' tips
carry the platform kinematics c(Q1) of its second pass (`strain_gauges`).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.gauges import deflection_and_strain, gauge_channels, gauge_links

from . import element as el
from . import link as lk
from .layout import RobotModel, build_robot, modes_of
from .shapes import sampling_matrices
from .terms import Terms, terms_from_section

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion
    from planar_robot.scenario import Scenario

POINTS = np.array([0.0, 0.5, 1.0])  # root, mid-span, tip, as fractions of the length


@lru_cache(maxsize=16)
def gauge_rows(length: float, n_elements: int, phi: float) -> np.ndarray:
    """(7, n_dof) rows on a link's DOFs: (u, v) at x = 0, L/2, L (in that order), then th'(L/2)
    (cached: the estimate's truncation reads them on every run; never written into)."""
    Su, Sv = sampling_matrices(length, n_elements, phi, len(POINTS))
    Le = length / n_elements
    e = min(int(np.floor(0.5 * length / Le)), n_elements - 1)  # the element holding mid-span
    curvature = np.zeros(el.DOFS_PER_NODE * (n_elements + 1))
    curvature[lk.element_dofs(e)] = el.shape_th_dx(np.array([0.5 * length / Le - e]), Le)[0]
    return np.vstack([np.stack([Su, Sv], axis=1).reshape(2 * len(POINTS), -1), curvature])


def undeformed_readings(length: float) -> np.ndarray:
    """(7,) what `gauge_rows` add to: the points [x, 0] at x = 0, L/2, L, and no curvature."""
    return np.array([0.0, 0.0, 0.5 * length, 0.0, length, 0.0, 0.0])


def readings_to_gauges(readings: np.ndarray, height: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w and eps (...) from readings (..., 7): the link-frame positions of root, mid-span and tip
    (`undeformed_readings` + `gauge_rows` q), then the mid-span curvature."""
    return deflection_and_strain(readings[..., 0:2], readings[..., 2:4], readings[..., 4:6], readings[..., 6], height)


@dataclass(frozen=True)
class GaugeMap:
    """For one link of a built robot: its `gauge_rows` on its coordinates y = [b; eta] (rows Phi),
    split into the boundary part (b: d_B, then for a passive link its platform joint) and the
    interior part, the columns of Q they read, and its `undeformed_readings`."""

    boundary_rows: np.ndarray   # (n_boundary, 7)
    interior_rows: np.ndarray   # (n_eta, 7)
    boundary_columns: np.ndarray
    interior_columns: np.ndarray
    undeformed: np.ndarray      # (7,)


@lru_cache(maxsize=16)
def gauge_maps(model: RobotModel) -> tuple[GaugeMap, ...]:
    """`GaugeMap` of every link of the model (cached: a built model is immutable)."""
    maps = []
    for lm in model.links:
        link = lm.reduced.link
        rows = (gauge_rows(link.length, link.n_elements, link.shear_flexibility) @ lm.reduced.Phi).T
        nb = lm.n_boundary
        maps.append(GaugeMap(np.ascontiguousarray(rows[:nb]), np.ascontiguousarray(rows[nb:]),
                             lm.boundary_columns, lm.interior_columns, undeformed_readings(link.length)))
    return tuple(maps)


def to_link_frame(g: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """R(a)^T g for global vectors g (n, 2) and the angle's cosine and sine (n,)."""
    return np.column_stack([c * g[:, 0] + s * g[:, 1], c * g[:, 1] - s * g[:, 0]])


def strain_gauges(scenario: Scenario, motion: RigidMotion, Q: np.ndarray, idx: np.ndarray,
                  modes: int | None = None, terms: Terms | None = None, eps1: np.ndarray | None = None,
                  Q1: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The gauge channels (name -> (n,), `planar_robot.gauges` order) for the coordinates Q
    (n rows) at the instants idx of `motion`. modes: as in `simulate_motion` (None: the
    scenario's); eps1: for `ked2` (Q = Q1 + Q2) the first pass's platform rotation at the
    instants (`KedSolution.eps1`), and Q1 its coordinates there (`KedSolution.Q1`: an active link
    on a rigid passive link, below).

    Each link's y = T(t) Q is formed from the blocks of T (`constraints.transformation`): the boundary
    translations b are the global d_B and platform joint [dx, dy] + eps J (C_j - P) turned into
    the link frame, the interior coordinates eta are columns of Q; this spares the (n, r, c)
    matrices T and their rates. For ked2 with its platform_kinematics term, y = T Q + c(Q1) as in
    its second pass (`second_order`): the platform joint moves by c = -1/2 eps1^2 (C_j - P)
    besides. Without c a passive link's tip stands up to eps^2 |C_j - P| / 2 = 3 um (paper case)
    off the interior nodes, which the second pass placed consistently with it: a kink of 20 % of
    the 5 um mid-span deflection with the full FE model (`modes_per_link = -1`); with the total
    eps in place of eps1 (they differ by 9 % here) 4 %; with c(Q1) it agrees with the converged
    exudyn-ancf to 0.2 %.

    A rigid passive link has no gauge; its active link's tip, the elbow, is d_B = e_p (e_p . d_C) + n_p nu
    (`constraints`), for ked2 plus its offset along the rigid link e_p sigma(Q1) as in the second
    pass (`second_order.rigid_leg_terms`; only positions are read here)."""
    terms = terms_from_section(scenario.ked) if terms is None else terms
    model = build_robot(scenario, terms, modes_of(scenario) if modes is None else modes)
    links = gauge_links(scenario)
    column = {(leg, link): j for j, (leg, link, _, _) in enumerate(links)}
    idx = np.asarray(idx)
    # per chain at the instants: the cosine and sine of each link's angle, the arm C_j - P
    turns = {active: (e[idx, :, 0], e[idx, :, 1]) for active, e in zip((True, False), motion.link_directions()[::2])}
    arms = motion.vertex[idx] - motion.pose[idx, None, :2]
    eps = Q[:, model.z_columns[2], None]
    quadratic = eps1 is not None and terms.platform_kinematics
    readings = np.empty((len(idx), len(links), 7))
    for lm, gm in zip(model.links, gauge_maps(model)):
        if lm.kind in ("rigid", "rigid_pinned"):  # no strain, no gauge (`planar_robot.gauges.gauge_links` has none)
            continue
        c, s = (x[:, lm.chain] for x in turns[lm.active])
        if lm.kind == "active_on_rigid":
            elbow_d = elbow_on_rigid_link(model, lm, motion, Q, idx, terms, eps1 if quadratic else None, Q1)
            y_rows = to_link_frame(elbow_d, c, s) @ gm.boundary_rows + Q[:, gm.interior_columns] @ gm.interior_rows
            readings[:, column[(lm.chain + 1, 1)]] = y_rows + gm.undeformed
            continue
        # d_B, and for a passive link z = (dx, dy, eps); a slider link: z alone (its root is held at zero)
        boundary = Q[:, gm.boundary_columns]
        elbow = 0 if lm.kind != "pinned" else None
        platform = {"active": None, "passive": 2, "pinned": 0}[lm.kind]
        y_rows = np.zeros((len(idx), 7))
        if elbow is not None:
            y_rows = to_link_frame(boundary[:, 0:2], c, s) @ gm.boundary_rows[0:2]
        elif boundary.shape[1] == 4:  # a servo slider's e after z: the root moves along the rail
            rail = scenario.robot.legs[lm.chain].rail_direction
            y_rows = to_link_frame(boundary[:, 3:4] * rail, c, s) @ gm.boundary_rows[0:2]
        if platform is not None:  # the tip at the platform joint: [dx, dy] + eps J (C_j - P) (+ c)
            arm = arms[:, lm.chain]
            joint = boundary[:, platform:platform + 2] + eps * np.column_stack([-arm[:, 1], arm[:, 0]])
            if quadratic:
                joint -= 0.5 * eps1[:, None] ** 2 * arm
            y_rows += to_link_frame(joint, c, s) @ gm.boundary_rows[2:4]
        y_rows += Q[:, gm.interior_columns] @ gm.interior_rows + gm.undeformed
        # a leg's links counted from the base: an RRR leg's active link 1, its link to the platform 2;
        # a PRR leg's link 1
        readings[:, column[(lm.chain + 1, 1 if lm.active else len(scenario.robot.legs[lm.chain].link_lengths))]] = y_rows
    # all links at once: (n, links) views of one array keep the arithmetic cheap
    w, strain = readings_to_gauges(readings, np.array([height for *_, height in links]))
    return gauge_channels(links, w, strain)


def elbow_on_rigid_link(model: RobotModel, lm, motion: RigidMotion, Q: np.ndarray, idx: np.ndarray, terms: Terms,
                        eps1: np.ndarray | None, Q1: np.ndarray | None) -> np.ndarray:
    """The elbow's translation d_B (n, 2, global) of the leg of `lm`, an active link on a rigid passive
    link, from Q at the instants idx: e_p (e_p . d_C) + n_p nu, with the platform joint's d_C (its
    offset -1/2 eps1^2 (C_j - P) given eps1); with Q1 (the first pass, ked2) plus the elbow's offset
    e_p (s1^2 / 2L) along the link, s1 = n_p . d_C1 - nu1 (the rigid length, with foreshortening)."""
    i = lm.chain
    b = motion.beta[idx, i]
    e_p, n_p = np.column_stack([np.cos(b), np.sin(b)]), np.column_stack([-np.sin(b), np.cos(b)])
    arm = motion.vertex[idx, i] - motion.pose[idx, :2]
    Jarm = np.column_stack([-arm[:, 1], arm[:, 0]])
    z = model.z_columns
    nu = lm.boundary_columns[0]
    joint = Q[:, z[:2]] + Q[:, z[2], None] * Jarm
    if eps1 is not None:
        joint -= 0.5 * eps1[:, None] ** 2 * arm
    along = np.einsum("na,na->n", e_p, joint)
    if Q1 is not None and terms.foreshortening:
        s1 = np.einsum("na,na->n", n_p, Q1[:, z[:2]] + Q1[:, z[2], None] * Jarm) - Q1[:, nu]
        along = along + s1**2 / (2 * model_length(model, i))
    return e_p * along[:, None] + n_p * Q[:, nu, None]


def model_length(model: RobotModel, chain: int) -> float:
    """The length of the rigid passive link of leg `chain`."""
    return next(x.reduced.link.length for x in model.links if x.chain == chain and x.kind == "rigid")
