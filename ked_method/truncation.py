"""The modal truncation part of a KED run's estimate (docs/models.md): what the fixed-interface
modes it leaves out (`ked.modes_per_link`) would add to each channel, from the run's own first pass.

Each flexible link is a Craig-Bampton reduction q = Phi_r y_r of its FE model, y_r = [b; eta]: the
boundary translations b and `modes` fixed-interface modes eta. The full FE model q = Phi_f y_f,
y_f = [b; p] (every interior DOF p), holds the reduced basis exactly, y_f = R y_r (R = Phi_f^+ Phi_r:
the static constraint modes and the kept modes on p). The link's own equations in its frame,
M y'' + C y' + K y = f (`moving_frame.link_equations`, the full FE matrices along the rigid
motion: centrifugal, tangential and geometric stiffness included), evaluated on the run's
first-pass states R y_r leave an interior residual

    r_p = [f - M R y_r'' - C R y_r' - K R y_r]_p

(the full link's operators on the reduced basis's columns, L_f R: (r_f, r_r) matrices,
`operators_on_basis`), which the kept modes' rows cancel (R_p^T r_p = 0: the run solved those
rows) and which drives the discarded modes. Those lie far above the motion's and the kept modes'
frequencies, so they respond quasi-statically, with the boundary held (fixed-interface modes):

    delta_p = K_pp^-1 r_p,

K_pp the link's elastic stiffness (constant: the rigid motion's centrifugal, tangential and
geometric parts are of order w^2 / omega^2 against it for the discarded modes): the residual
flexibility (K_pp^-1 - sum_kept phi phi^T / omega^2) applied to the load, since phi^T r_p = 0 for
the kept modes phi. It moves the interior only: b, hence the platform errors and the reaction rows
that give a pinned leg's effort (the Craig-Bampton boundary rows are statically exact:
K_b,eta = 0), get nothing from it. It moves what the interior displacement field gives: an RRR
leg's driving moment, minus EI times the active link's root curvature, and every gauge (mid-span
deflection w and surface strain). On servo drives an active link's root rotation is the servo's
deviation e, a coordinate the run keeps: the discarded modes hold it with the boundary
(`held_coordinates`), and the servo's moment, of e, gets nothing from them.

Only the first pass's residual is taken. With ked2 the second pass's, [-g(Q1) - L R y2_r]_p (g its
quadratic terms, `second_order.link_forcing` on the full link), carries the passive links' tip
offset c(Q1) as a kink load on the full link (its tip alone) but as the static constraint mode on
the reduced one, so it cannot be taken on the full model as it stands (measured, paper case: it
moved the passive links' mid-span w by 20 % of w, against a measured 1.7 % difference from the
full model); the second pass's truncation is left out.

`truncation_channels` evaluates delta at about `SAMPLES` output instants (the correction follows
the quasi-static load: smooth on that scale) and returns each channel's change, interpolated
between them; `ked_method.estimate` adds it to the estimated reference. With the full FE model
(`modes_per_link = -1`) nothing is left out and every change is zero.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.gauges import gauge_channels, gauge_links

from . import link as lk
from .axial_force import axial_forces
from .constraints import frame_motion, transformation
from .gauges import gauge_rows, readings_to_gauges, undeformed_readings
from .layout import FLEXIBLE_KINDS, build_robot, link_groups
from .moving_frame import ReducedLink, link_residual_of
from .second_order import link_states
from .servo import ROOT_ROTATION

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.kinematics import RigidMotion

    from .layout import LinkModel, RobotModel

SAMPLES = 250  # instants the correction is evaluated at: every 6th output instant of the paper case changes
               # its L2 and peak estimates by under 0.3 % from every instant's (paper case, 4 Hz, 2.5 and 5 mm)
CHUNK = 1000  # instants per batch (bounds the (k n, r_f, r_r) matrices of the links' operators)


def full_coordinates(reduced: np.ndarray, full: np.ndarray) -> np.ndarray:
    """R with Phi_f R = Phi_r: the full FE model's coordinates [b; p] of the reduced basis's."""
    R = np.linalg.lstsq(full, reduced, rcond=None)[0]
    if np.abs(full @ R - reduced).max() > 1e-8 * max(1.0, np.abs(reduced).max()):
        raise ValueError("the reduced link basis is not in the span of the full FE model's")
    return R


def full_link(model: RobotModel, full: RobotModel, lm: LinkModel) -> LinkModel:
    """The full FE model's link in lm's place (both list their links in the same order; by
    identity: links compare their arrays by value)."""
    return full.links[next(i for i, other in enumerate(model.links) if other is lm)]


def operators_on_basis(full: ReducedLink, R: np.ndarray) -> ReducedLink:
    """The full link's matrices times R (r_f, r_r): its equations' operators applied to the
    reduced basis's coordinates, its loads as they are (rows of the full link)."""
    return replace(full, M=full.M @ R, K=full.K @ R, Mt=full.Mt @ R, S=full.S @ R, geometric=full.geometric @ R)


def held_coordinates(model: RobotModel, lm: LinkModel) -> int:
    """How many of a link's first coordinates its discarded modes hold: its boundary, and on a
    servo an active link's root rotation e too (`servo.ROOT_ROTATION`, right after the tip
    translations: a coordinate the run keeps, the servo's, its fixed-interface modes held there)."""
    return ROOT_ROTATION + 1 if model.servo is not None and lm.active else lm.n_boundary


def link_residual(model: RobotModel, group: list[LinkModel], on_basis: ReducedLink, motion: RigidMotion,
                  at: np.ndarray, frame: tuple[np.ndarray, ...], n0: np.ndarray | None, X1: np.ndarray,
                  X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For a group of the run's links at the instants `at` (its `frame_motion` there and N0, or
    None) of its states X1 (first pass) and X (the run's), each (3, n, N): the residual r (k m, r_f)
    of the full links' equations on the first pass's states R y_r (module docstring; `on_basis`:
    `operators_on_basis`), and the reduced link-frame coordinates y_r (k m, r_r) of X."""
    _, w, e, ax, ay = frame
    T = transformation(group, motion, at, *frame[:3])
    y, y_d, y_dd = link_states(group, *T, *X1[:, at])
    residual = link_residual_of(on_basis, model.terms, w, e, ax, ay, model.alpha, model.beta, n0, y, y_d, y_dd)
    return residual, y if X is X1 else link_states(group, *T, *X[:, at])[0]


def truncation_channels(scenario: Scenario, model: RobotModel, motion: RigidMotion, X1: np.ndarray,
                        X: np.ndarray, idx: np.ndarray, forces: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> dict[str, np.ndarray]:
    """Per channel the change the discarded modes' quasi-static response makes at the instants
    idx of `motion` (the run's output instants), from its states: X1 the first pass's, X the
    run's (both passes; X1 itself for a first-order run), each (3, n, N): the driving moments
    tau1..3 (RRR legs; the platform's and the pinned legs' are zero) and every gauge; zero when
    the model keeps every DOF. Evaluated at about `SAMPLES` of those instants (the first and
    the last among them) and interpolated linearly between them. forces: the run's rigid joint
    forces along the motion (`KedSolution.forces`), None: computed at those instants."""
    n = len(idx)
    # every (n // SAMPLES)-th and the last (sorted, distinct; not by np.unique, which imports numpy.ma)
    picks = np.arange(0, n, max(1, n // SAMPLES))
    sub = idx[picks if picks[-1] == n - 1 else np.r_[picks, n - 1]] if n else idx
    sampled = channels_at(scenario, model, motion, X1, X, sub, forces)
    return {c: np.interp(motion.t[idx], motion.t[sub], v) for c, v in sampled.items()}


@lru_cache(maxsize=16)
def truncated_groups(model: RobotModel, full: RobotModel) -> tuple[list, list]:
    """The model's flexible link groups that leave modes out (the others have nothing discarded)
    and per group its constant arrays: the full FE link, `operators_on_basis`, its `gauge_rows` and
    those rows on the reduced basis, transposed (cached per model and full model: both immutable;
    never written into)."""
    groups = [g for g in link_groups(model) if g[0].kind in FLEXIBLE_KINDS
              and g[0].reduced.size < full_link(model, full, g[0]).reduced.size]   # else nothing discarded
    parts = []
    for group in groups:
        rl, lf = group[0].reduced, full_link(model, full, group[0])
        rows = gauge_rows(rl.link.length, rl.link.n_elements, rl.link.shear_flexibility)
        parts.append((lf, operators_on_basis(lf.reduced, full_coordinates(rl.Phi, lf.reduced.Phi)), rows,
                      (rows @ rl.Phi).T))
    return groups, parts


def discarded_flexibility(model: RobotModel, lf: LinkModel) -> tuple[int, np.ndarray]:
    """The coordinates the discarded modes of the full link lf hold (`held_coordinates`) and its
    flexibility Phi_p K_pp^-1 on the rest: delta in the link's DOFs from the interior residual."""
    nb = held_coordinates(model, lf)
    return nb, lf.reduced.Phi[:, nb:] @ np.linalg.inv(lf.reduced.K[nb:, nb:])


def channels_at(scenario: Scenario, model: RobotModel, motion: RigidMotion, X1: np.ndarray, X: np.ndarray,
                idx: np.ndarray, forces: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """`truncation_channels` evaluated at every instant of idx."""
    full = build_robot(scenario, model.terms, -1)
    n = len(idx)
    tau = np.zeros((n, 3))
    links = gauge_links(scenario)
    column = {(leg, k): j for j, (leg, k, _, _) in enumerate(links)}
    w_change, eps_change = np.zeros((n, len(links))), np.zeros((n, len(links)))
    heights = np.array([height for *_, height in links])
    groups, parts = truncated_groups(model, full)
    parts = [(on_basis, *discarded_flexibility(model, lf), rows, reduced_rows)
             for lf, on_basis, rows, reduced_rows in parts]
    for start in range(0, n if groups else 0, CHUNK):
        at = idx[start:start + CHUNK]
        m = len(at)
        frames = [frame_motion(g, motion, at, model.gravity) for g in groups]
        N0 = (axial_forces(model, motion, at, frames, groups=groups, forces=forces) if model.terms.geometric_stiffness
              else [None] * len(groups))
        for group, (on_basis, nb, flexibility, rows, reduced_rows), frame, n0 in zip(groups, parts, frames, N0):
            rl = group[0].reduced
            residual, y = link_residual(model, group, on_basis, motion, at, frame, n0, X1, X)
            q_delta = residual[:, nb:] @ flexibility.T                   # (k m, n_dof), link frame
            # the run's own readings, which the change is taken about (w is not linear in them)
            readings = undeformed_readings(rl.link.length) + y @ reduced_rows
            for j, lm in enumerate(group):
                part, chain = slice(j * m, (j + 1) * m), lm.chain
                if lm.active and model.servo is None:  # the motor's moment, -EI k(0) (`driving.driving_moments`)
                    tau[start:start + m, chain] = -model.bending_stiffness[chain] * q_delta[part, lk.dof(0, "k")]
                g = column[(chain + 1, 1 if lm.active else len(scenario.robot.legs[chain].link_lengths))]
                w0, e0 = readings_to_gauges(readings[part], heights[g])
                w1, e1 = readings_to_gauges(readings[part] + q_delta[part] @ rows.T, heights[g])
                w_change[start:start + m, g], eps_change[start:start + m, g] = w1 - w0, e1 - e0
    return {"dx": np.zeros(n), "dy": np.zeros(n), "dphi": np.zeros(n),
            **{f"tau{i + 1}": tau[:, i] for i in range(3)}, **gauge_channels(links, w_change, eps_change)}
