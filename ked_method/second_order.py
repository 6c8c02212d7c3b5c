"""Second-order KED (`ked2`): the forcing of the quadratic terms of the first-order solution.

A regular perturbation of the KED equations, q = q1 + q2: both passes solve the same linear
time-varying system L(t) Q = f of `ked_method.assembly` (same M, C, K); pass 1 with the rigid-motion
load f (today's KED), pass 2 with the forcing f2(Q1, Q1', Q1'') of the quadratic terms below.

Virtual work with the link coordinates y = T(t) Q + c(Q) (c: the platform joints' second-order
kinematics, on the passive links' tip rows) and the link residual E(y) = M y'' + C y' + K y - f + g(y)
(g: the quadratic internal forces), sum_k (T_k + dc_k/dQ)^T E_k(y_k) + platform = 0, expanded to
second order with y1 = T Q1, y2 = T Q2 + c(Q1):
  L(t) Q2 = f2 = -sum_k T_k^T [g_k(y1) + M_k c_k'' + C_k c_k' + K_k c_k] - sum_k (dc_k/dQ)^T r1_k,
r1_k = M_k y1'' + C_k y1' + K_k y1 - f_k (the joint forces the linear solution carries).

The terms, each with its `[ked]` switch (x along the link, v the centre line's transverse
displacement in the link frame, its slope v' = th + g; the passive link's v includes its boundary
translations, so its chord's rotation relative to its frame counts):
- foreshortening: Green strain eps = u' + v'^2 / 2 in the axial strain energy 1/2 int EA eps^2 and
  in the Kelvin-Voigt damping stress EA beta eps' (C = beta K of the linear model); its cubic part
  1/2 int EA u' v'^2 gives on the axial DOFs  g_u = int EA (v1'^2 / 2 + beta v1' v1'') Nu'^T dx;
- axial_force_on_slope: the same energy on the transverse DOFs, the elastic axial force acting on
  the slope  g_v = int N1 v1' Nv'^T dx,  N1 = EA (u1' + beta u1'') - N0  (N0 v' is the linear model's
  geometric stiffness already, N0 the rigid-motion axial force; without it N1 = EA (u1' + beta u1'));
- platform_kinematics: the platform joint C_j moves by dP + (R(phi + eps) - R(phi)) (C_j - P)
  = dP + eps J (C_j - P) - 1/2 eps^2 (C_j - P) + O(eps^3): in the passive link's frame
  c = -1/2 eps1^2 h,  h = R_p^T (C_j - P),  with c', c'' by the product rule;
- constraint_curvature: dc/deps = -eps h, so -(dc/dQ)^T r1 = + eps1 h . r1_tip on the eps equation
  (r1_tip: the tip-translation rows of the passive link's r1).

A rigid passive link (an RRR leg's, `layout.rigid_basis`: y_r = [u_r, v_r, u_t, v_t], no strain)
has none of the strain terms; its rigid length takes their place. Exactly, |L e_p + d_C - d_B| = L
with s = n_p . (d_C - d_B) = v_t - v_r = L sin psi (psi its rotation) gives
e_p . (d_C - d_B) = -L (1 - cos psi) = -s^2 / (2L) + O(s^4): with nu = n_p . d_B the elbow is
  d_B = e_p (e_p . d_C + sigma) + n_p nu,   sigma = s1^2 / (2L)  (+ e_p . c_P of the platform term),
so both links at the elbow carry the offset c_B = e_p sigma: the rigid link's root rows [sigma, 0],
the active link's tip rows W_0 sigma (W_0 = R_a^T e_p), and the rigid link's tip rows the platform
term's c. Their terms (`rigid_leg_terms`), in the same perturbation:
- foreshortening (its rigid counterpart): sigma = s1^2 / (2L), the elbow pulled towards the
  platform joint along the link by the link's rotation, in M c'' + C c' + K c of both links;
- axial_force_on_slope (its counterpart): -(d sigma / dQ)^T Lambda1 with Lambda1 = e_p . F_B the
  force of the linear solution conjugate to the elbow's translation along the link (F_B = R_a r1_a,tip
  + R_p r1_r,root: the rigid link's axial constraint force, the multiplier the elimination hides),
  minus its rigid-motion part, the link's mean N0 (its geometric stiffness in the linear model is
  exactly (N0_mean / L) s ds/dQ), like N1 = EA u1' - N0:  f2 -= (s1 / L) (Lambda1 - N0_mean) ds/dQ,
  ds/dQ = T_r[v_t] - T_r[v_r];
- platform_kinematics: sigma also holds e_p . c_P: the rigid link carries the joint's offset along
  itself to the elbow;
- constraint_curvature: on the eps equation eps1 (h . r1_r,tip + h_0 Lambda1), h = R_p^T (C_j - P).
Bending and shear strains stay linear: their cubic terms (Reissner's eps = u' + v' th - th^2/2,
g = v' - th - u' th) differ from the above by products with the shear strain, negligible here.

The forcing is built from constant per-link arrays (`StrainRows`: rows giving u', v' at all the
link's Gauss points from y, Gauss weights) and per-step scalars, vectorised over time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import element as el
from . import moving_frame as mf
from .axial_force import axial_forces
from .constraints import (constrained_links, constraint_rows, dependent_columns, elbow_map, frame_motion,
                          null_space_map, rotation_transpose, transformation)
from .layout import LinkModel, RobotModel, link_groups, remembered, stack_chains
from .link import element_dofs

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion


@dataclass(frozen=True)
class StrainRows:
    """Constant arrays of one link at its Gauss points (g = 5 per element, all elements)."""

    du: np.ndarray          # (g, r): u' at the points from the link coordinates y
    dv: np.ndarray          # (g, r): v' = th + g (centre-line slope)
    weight: np.ndarray      # (g,): Gauss weight x element length
    element: np.ndarray     # (g,): the element of each point
    s: np.ndarray           # (g,): distance from the element's left node x0
    load_arm: np.ndarray    # (g,): int_x0^x x dx = (x^2 - x0^2) / 2
    axial_stiffness: float
    mass_per_length: float


# Gauss points of the cubic forcing: v' is cubic in an element, N0 quadratic, so every integrand
# (v'^2 Nu', N1 v' Nv') is a polynomial of degree at most 8: 5 points integrate it exactly.
_XI5, _W5 = np.polynomial.legendre.leggauss(5)
XI, W = (_XI5 + 1) / 2, _W5 / 2


_STRAIN_ROWS: dict[int, tuple[mf.ReducedLink, StrainRows]] = {}  # by the link's identity, the link kept alive


def strain_rows(rl: mf.ReducedLink) -> StrainRows:
    """Rows of u' and v' at the Gauss points of every element of a reduced link (cached for the
    last few links: every second-order forcing of a run and its estimate reads them)."""
    return remembered(_STRAIN_ROWS, id(rl), lambda: (rl, link_strain_rows(rl)))[1]


def link_strain_rows(rl: mf.ReducedLink) -> StrainRows:
    """`strain_rows`, computed."""
    link = rl.link
    Le, n_e = link.element_length, link.n_elements
    du = [el.shape_u_dx(XI, Le) @ rl.Phi[element_dofs(e)] for e in range(n_e)]
    dv = [el.shape_v_dx(XI, Le, link.shear_flexibility) @ rl.Phi[element_dofs(e)] for e in range(n_e)]
    s = np.tile(XI * Le, n_e)
    element = np.repeat(np.arange(n_e), len(XI))
    x0 = element * Le
    return StrainRows(np.vstack(du), np.vstack(dv), np.tile(W * Le, n_e), element, s,
                      ((x0 + s) ** 2 - x0**2) / 2, link.axial_stiffness, link.mass_per_length)


def axial_force_at_points(rows: StrainRows, N_left: np.ndarray, w: np.ndarray, ax: np.ndarray) -> np.ndarray:
    """N0 (n, g) at the Gauss points: N_left of the element minus its axial inertia load
    rho A (w^2 x - ax) integrated from x0."""
    return N_left[:, rows.element] - rows.mass_per_length * (np.outer(w**2, rows.load_arm) - np.outer(ax, rows.s))


def foreshortening(rows: StrainRows, v: np.ndarray, v_d: np.ndarray, beta: float) -> np.ndarray:
    """g_u (n, r) = int EA (v'^2 / 2 + beta v' v'') Nu'^T, from the slopes v', v'' (n, g)."""
    return (rows.axial_stiffness * rows.weight * (0.5 * v**2 + beta * v * v_d)) @ rows.du


def axial_force_on_slope(rows: StrainRows, u: np.ndarray, u_d: np.ndarray, v: np.ndarray, beta: float,
                         N0: np.ndarray | None) -> np.ndarray:
    """g_v (n, r) = int (EA (u' + beta u'') - N0) v' Nv'^T (N0 None: not in the linear model)."""
    N1 = rows.axial_stiffness * (u + beta * u_d)
    if N0 is not None:
        N1 = N1 - N0
    return (rows.weight * N1 * v) @ rows.dv


def frame_vector(Rt: tuple[np.ndarray, ...], x: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """R^T x and its first two time derivatives (n, 2) from R^T's (`rotation_transpose`) and x's."""
    mv = lambda A, b: np.einsum("nab,nb->na", A, b)  # noqa: E731
    return (mv(Rt[0], x[0]), mv(Rt[1], x[0]) + mv(Rt[0], x[1]),
            mv(Rt[2], x[0]) + 2 * mv(Rt[1], x[1]) + mv(Rt[0], x[2]))


def platform_offset(eps: tuple[np.ndarray, ...], h: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """c = -1/2 eps^2 h and its rates c', c'' (n, 2): the second-order tip translation."""
    s = (0.5 * eps[0] ** 2, eps[0] * eps[1], eps[1] ** 2 + eps[0] * eps[2])   # eps^2 / 2 and rates
    s = [x[:, None] for x in s]
    return (-s[0] * h[0], -(s[1] * h[0] + s[0] * h[1]), -(s[2] * h[0] + 2 * s[1] * h[1] + s[0] * h[2]))


def platform_kinematics(M: np.ndarray, C: np.ndarray, K: np.ndarray, c: tuple[np.ndarray, ...],
                        tip: slice) -> np.ndarray:
    """M c'' + C c' + K c (n, r): the link residual of the offset c (n, 2) on the tip rows."""
    mv = lambda A, b: np.einsum("nab,nb->na", A[:, :, tip], b)  # noqa: E731
    return mv(M, c[2]) + mv(C, c[1]) + mv(K, c[0])


def constraint_curvature(eps: np.ndarray, h: np.ndarray, r1_tip: np.ndarray) -> np.ndarray:
    """Force (n,) on the eps equation: -(dc/deps)^T r1 = eps h . r1_tip."""
    return eps * np.einsum("na,na->n", h, r1_tip)


def link_states(group: list[LinkModel], T, Td, Tdd, Q, V, A) -> tuple[np.ndarray, ...]:
    """y, y', y'' (k n, r) of the links of a group from Q, Q', Q'' (n, N)."""
    Qc, Vc, Ac = (np.concatenate([X[:, lm.columns] for lm in group]) for X in (Q, V, A))
    mv = lambda A_, b: np.einsum("nrc,nc->nr", A_, b)  # noqa: E731
    return mv(T, Qc), mv(T, Vc) + mv(Td, Qc), mv(T, Ac) + 2 * mv(Td, Vc) + mv(Tdd, Qc)


def second_order_forcing(model: RobotModel, motion: RigidMotion, Q1: np.ndarray, V1: np.ndarray,
                         A1: np.ndarray, idx: np.ndarray | None = None,
                         forces: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """f2 (n, N) at the time indices idx (default all) from the first-order solution Q1, Q1', Q1''
    (full histories, (n_t, N)), in the independent coordinates (forces: the motion's rigid joint
    forces at its every instant when at hand, `axial_force.axial_forces`)."""
    idx = np.arange(len(Q1)) if idx is None else np.asarray(idx)
    terms = model.terms
    Q, V, A = Q1[idx], V1[idx], A1[idx]
    n = len(idx)
    f2 = np.zeros((n, model.size))
    groups = link_groups(model)
    frames = [frame_motion(g, motion, idx, model.gravity) for g in groups]
    N_left = (axial_forces(model, motion, idx, frames, forces=forces) if terms.geometric_stiffness
              else [None] * len(groups))
    ze = model.z_columns[2]
    for group, frame, n_left in zip(groups, frames, N_left):
        T, g, curvature = link_forcing(model, group, motion, idx, frame, n_left, Q, V, A)
        f2[:, ze] += curvature
        load = -np.einsum("nrc,nr->nc", T, g)
        for j, lm in enumerate(group):
            f2[:, lm.columns] += load[j * n:(j + 1) * n]
    for la, lr in rigid_legs(model):
        f2 += rigid_leg_terms(model, la, lr, motion, idx, Q, V, A, forces).forcing
    if constrained_links(model):
        f2 += constraint_terms(model, motion, idx, Q, V, A, dependent_columns(model, motion), forces).forcing
    return f2


def rigid_legs(model: RobotModel) -> list[tuple[LinkModel, LinkModel]]:
    """(active_on_rigid link, rigid link) of each RRR leg with a rigid passive link."""
    by_chain = {}
    for lm in model.links:
        if lm.kind in ("active_on_rigid", "rigid"):
            by_chain.setdefault(lm.chain, []).append(lm)
    return [tuple(pair) for _, pair in sorted(by_chain.items())]


@dataclass(frozen=True)
class RigidLegTerms:
    """The second-order quantities of one RRR leg with a rigid passive link at the instants idx
    (module docstring), from the first-order solution there: the elbow's offset along the link
    sigma (n,) with its rates; the offset's rows in the active link's tip c_a and in the rigid
    link's coordinates c_r, each (c, c', c''); the force conjugate to the elbow's translation along
    the link, Lambda1 (n,), and the link's mean rigid-motion axial force N0_mean (n,); and the
    leg's second-pass forcing in Q (n, N)."""

    sigma: tuple[np.ndarray, ...]
    c_a: tuple[np.ndarray, ...]
    c_r: tuple[np.ndarray, ...]
    Lambda1: np.ndarray
    N0_mean: np.ndarray
    forcing: np.ndarray


def rigid_leg_terms(model: RobotModel, la: LinkModel, lr: LinkModel, motion: RigidMotion, idx: np.ndarray,
                    Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                    forces: tuple[np.ndarray, np.ndarray] | None = None) -> RigidLegTerms:
    """`RigidLegTerms` of the leg of la (its active_on_rigid link) and lr (its rigid link) from the
    first-order solution (Q, V, A at the instants idx, (n, N)), the terms as the model's switches say
    (forces: the motion's rigid joint forces when at hand, `axial_force.axial_forces`)."""
    terms = model.terms
    n = len(idx)
    ze = model.z_columns[2]
    eps = (Q[:, ze], V[:, ze], A[:, ze])
    out = {}
    for lm in (la, lr):
        frame = frame_motion([lm], motion, idx, model.gravity)
        n_left = (axial_forces(model, motion, idx, [frame], groups=[[lm]], forces=forces)[0]
                  if terms.geometric_stiffness else None)
        a, w, e, ax, ay = frame
        T = transformation([lm], motion, idx, a, w, e)
        y = link_states([lm], *T, Q, V, A)
        Mk, Ck, Kk, fk = mf.link_equations(lm.reduced, terms, w, e, ax, ay, model.alpha, model.beta, n_left)
        Mk = np.broadcast_to(Mk, Ck.shape)
        r1 = (np.einsum("nab,nb->na", Mk, y[2]) + np.einsum("nab,nb->na", Ck, y[1])
              + np.einsum("nab,nb->na", Kk, y[0]) - fk)
        out[lm.kind] = (frame, n_left, T, y, (Mk, Ck, Kk), r1)
    (fa, _, Ta, _, mat_a, r1_a) = out["active_on_rigid"]
    (fr, n_left, Tr, yr, mat_r, r1_r) = out["rigid"]
    L = lr.reduced.link.length
    Rt_a, Rt_p = rotation_transpose(*fa[:3]), rotation_transpose(*fr[:3])
    W0 = tuple(x[:, :, 0] for x in elbow_map(Rt_a, Rt_p))          # R_a^T e_p and its rates
    s = tuple(x[:, 3] - x[:, 1] for x in yr)                         # v_t - v_r and its rates
    zero = np.zeros(n)
    sigma = [zero, zero, zero]
    if terms.foreshortening:   # the rigid length: the elbow's offset s^2 / (2L) along the link
        sigma = [s[0] ** 2 / (2 * L), s[0] * s[1] / L, (s[1] ** 2 + s[0] * s[2]) / L]
    arm = tuple(v[idx, lr.chain] - p[idx, :2] for v, p in (
        (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd)))
    h = frame_vector(Rt_p, arm)
    c_tip = [np.zeros((n, 2))] * 3
    if terms.platform_kinematics:  # the platform joint's offset, and its part along the link at the elbow
        c_tip = list(platform_offset(eps, h))
        sigma = [x + c[:, 0] for x, c in zip(sigma, c_tip)]
    c_a = (W0[0] * sigma[0][:, None], W0[1] * sigma[0][:, None] + W0[0] * sigma[1][:, None],
           W0[2] * sigma[0][:, None] + 2 * W0[1] * sigma[1][:, None] + W0[0] * sigma[2][:, None])
    c_r = tuple(np.column_stack([x, zero, c]) for x, c in zip(sigma, c_tip))
    f2 = np.zeros((n, model.size))
    g_a = platform_kinematics(*mat_a, c_a, slice(0, 2))              # M c'' + C c' + K c on the tip rows
    g_r = platform_kinematics(*mat_r, c_r, slice(0, 4))
    f2[:, la.columns] -= np.einsum("nrc,nr->nc", Ta[0], g_a)
    f2[:, lr.columns] -= np.einsum("nrc,nr->nc", Tr[0], g_r)
    Lambda1 = np.einsum("na,na->n", W0[0], r1_a[:, 0:2]) + r1_r[:, 0]
    rows = strain_rows(lr.reduced)
    N0_mean = zero if n_left is None else axial_force_at_points(rows, n_left, fr[1], fr[3]) @ rows.weight / L
    if terms.axial_force_on_slope:   # the axial constraint force beyond N0 on the link's rotation
        ds = Tr[0][:, 3] - Tr[0][:, 1]
        f2[:, lr.columns] -= (s[0] / L * (Lambda1 - N0_mean))[:, None] * ds
    if terms.constraint_curvature:
        f2[:, ze] += eps[0] * (np.einsum("na,na->n", h[0], r1_r[:, 2:4]) + h[0][:, 0] * Lambda1)
    return RigidLegTerms(tuple(sigma), c_a, c_r, Lambda1, N0_mean, f2)


def link_forcing(model: RobotModel, group: list[LinkModel], motion: RigidMotion, idx: np.ndarray,
                 frame: tuple[np.ndarray, ...], n_left: np.ndarray | None, Q: np.ndarray, V: np.ndarray,
                 A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the links of one group at the instants idx, from the first-order solution there (Q, V,
    A: (n, N)): their transformation T (k n, r, c), the quadratic terms g (k n, r) in the links'
    own rows (each link's second-pass equation is L y2 = -g), and the constraint-curvature force
    on the eps equation, summed over the group (n,)."""
    terms = model.terms
    n = len(idx)
    a, w, e, ax, ay = frame
    ze = model.z_columns[2]
    eps = (Q[:, ze], V[:, ze], A[:, ze])
    curvature_sum = np.zeros(n)
    rl = group[0].reduced
    rows = strain_rows(rl)
    T, Td, Tdd = transformation(group, motion, idx, a, w, e)
    y, y_d, y_dd = link_states(group, T, Td, Tdd, Q, V, A)
    g = np.zeros_like(y)
    if group[0].kind == "rigid":  # no strain: its leg's terms are `rigid_leg_terms`
        return T, g, curvature_sum
    strain = group[0].kind != "rigid_pinned"  # a rigid link to the platform: its terms `constraint_terms`
    if terms.foreshortening and strain:
        g += foreshortening(rows, y @ rows.dv.T, y_d @ rows.dv.T, model.beta)
    if terms.axial_force_on_slope and strain:
        N0 = None if n_left is None else axial_force_at_points(rows, n_left, w, ax)
        g += axial_force_on_slope(rows, y @ rows.du.T, y_d @ rows.du.T, y @ rows.dv.T, model.beta, N0)
    active = group[0].active
    if not active and (terms.platform_kinematics or terms.constraint_curvature):
        Mk, Ck, Kk, fk = mf.link_equations(rl, terms, w, e, ax, ay, model.alpha, model.beta,
                                           n_left)
        Mk = np.broadcast_to(Mk, Ck.shape)
        chains = [lm.chain for lm in group]
        arm = tuple(stack_chains(v[idx] - p[idx, None, :2], chains) for v, p in (
            (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d),
            (motion.vertex_dd, motion.pose_dd)))
        h = frame_vector(rotation_transpose(a, w, e), arm)
        eps_k = tuple(np.tile(x, len(group)) for x in eps)
        tip = slice(2, 4)  # the passive link's coordinates [b_root (2), b_tip (2), eta]
        if terms.platform_kinematics:
            g += platform_kinematics(Mk, Ck, Kk, platform_offset(eps_k, h), tip)
        if terms.constraint_curvature:
            r1 = (np.einsum("nab,nb->na", Mk, y_dd) + np.einsum("nab,nb->na", Ck, y_d)
                  + np.einsum("nab,nb->na", Kk, y) - fk)
            curvature = constraint_curvature(eps_k[0], h[0], r1[:, tip])
            curvature_sum += curvature.reshape(len(group), n).sum(axis=0)
    return T, g, curvature_sum


def forcing_history(model: RobotModel, motion: RigidMotion, Q1: np.ndarray, V1: np.ndarray,
                    A1: np.ndarray, chunk: int = 2000) -> np.ndarray:
    """f2 (n_t, N) over the whole first-order history, computed a chunk of steps at a time."""
    n = len(Q1)
    return np.concatenate([second_order_forcing(model, motion, Q1, V1, A1, np.arange(i, min(i + chunk, n)))
                           for i in range(0, n, chunk)])


def platform_residual(model: RobotModel, motion: RigidMotion, idx: np.ndarray, Q: np.ndarray, V: np.ndarray,
                      A: np.ndarray) -> np.ndarray:
    """E_z (n, 3): the rows of z of the linear residual L Q - f, sum_k T_k^T (M y'' + C y' + K y - f)
    over the links that reach the platform plus m_P (z'' + P'' - g): the generalized force on z that
    the constraints of the rigid_pinned links supply (G^T lambda; zero without them)."""
    n = len(idx)
    out = np.zeros((n, 3))
    for group in link_groups(model):
        if group[0].kind == "active":
            continue
        frame = frame_motion(group, motion, idx, model.gravity)
        n_left = (axial_forces(model, motion, idx, [frame], groups=[group])[0] if model.terms.geometric_stiffness
                  else None)
        a, w, e, ax, ay = frame
        T = transformation(group, motion, idx, a, w, e)
        y = link_states(group, *T, Q, V, A)
        Mk, Ck, Kk, fk = mf.link_equations(group[0].reduced, model.terms, w, e, ax, ay, model.alpha, model.beta,
                                           n_left)
        r = y[2] @ Mk.T + np.einsum("nab,nb->na", Ck, y[1]) + np.einsum("nab,nb->na", Kk, y[0]) - fk
        Ez = np.einsum("nrc,nr->nc", T[0][:, :, -3:], r)      # z: the last three of a link's columns
        out += Ez.reshape(len(group), n, 3).sum(axis=0)
    z = model.z_columns
    return out + model.platform_mass * (A[:, z] + motion.pose_dd[idx] - np.array([*model.gravity, 0.0]))


@dataclass(frozen=True)
class ConstraintTerms:
    """The second-order quantities of the rigid_pinned legs at the instants idx (module docstring),
    per constrained leg (n, m): the rigid link's rotation times L, s1 = v_t1, and the offset
    sigma = s1^2 / (2L) + e . c_P along it, each with its rates; the platform's particular
    z_p (n, 3) with its rates, G z_p = -sigma; the linear solution's axial constraint force
    Lambda1 (tension positive: G^T lambda1 = E_z1, Lambda1 = -lambda1) and the link's mean rigid-motion
    axial force N0_mean; and the second pass's forcing on z (n, N)."""

    s: tuple[np.ndarray, ...]
    sigma: tuple[np.ndarray, ...]
    zp: tuple[np.ndarray, ...]
    Lambda1: np.ndarray
    N0_mean: np.ndarray
    forcing: np.ndarray


def constraint_terms(model: RobotModel, motion: RigidMotion, idx: np.ndarray, Q: np.ndarray, V: np.ndarray,
                     A: np.ndarray, dependent: np.ndarray,
                     forces: tuple[np.ndarray, np.ndarray] | None = None) -> ConstraintTerms:
    """`ConstraintTerms` from the first-order solution (Q, V, A at the instants idx, (n, N)), the terms
    as the model's switches say (dependent: `constraints.dependent_columns`; forces: the motion's
    rigid joint forces when at hand, `axial_force.axial_forces`). A rigid link pinned at
    B (prescribed) has |L e + d_C| = L exactly, d_C = [dx, dy] + eps J (C_j - P) + c_P the platform
    joint: e . d_C = -|d_C|^2 / (2L), so to second order G z2 = -sigma(z1),
    sigma = s1^2 / (2L) (foreshortening) + e . c_P (platform_kinematics). Its multiplier
    lambda (the generalized force G^T lambda on z) turns with the link: the virtual work of the
    length's second-order part, (d sigma / dz)^T lambda1, gives on z
        - (s1 / L) (Lambda1 - N0_mean) S^T   (axial_force_on_slope: the linear model's geometric
          stiffness of the rigid link is (N0_mean / L) s ds, so only the excess is second order)
        + eps1 (e . (C_j - P)) Lambda1 on eps   (constraint_curvature: c_P = -eps^2/2 (C_j - P))."""
    terms = model.terms
    n = len(idx)
    links = constrained_links(model)
    m = len(links)
    z = model.z_columns
    pm = null_space_map(model, motion, idx, dependent)
    _, (S, Sd, Sdd) = constraint_rows(model, motion, idx)
    zq, zv, za = Q[:, z], V[:, z], A[:, z]
    mv = lambda X, b: np.einsum("nij,nj->ni", X, b)  # noqa: E731
    s = (mv(S, zq), mv(Sd, zq) + mv(S, zv), mv(Sdd, zq) + 2 * mv(Sd, zv) + mv(S, za))
    eps = (zq[:, 2], zv[:, 2], za[:, 2])
    sigma = [np.zeros((n, m)) for _ in range(3)]
    N0_mean, h0 = np.zeros((n, m)), np.zeros((n, m))
    for j, lm in enumerate(links):
        L = lm.reduced.link.length
        frame = frame_motion([lm], motion, idx, model.gravity)
        arm = tuple(v[idx, lm.chain] - p[idx, :2] for v, p in (
            (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd)))
        h = frame_vector(rotation_transpose(*frame[:3]), arm)
        h0[:, j] = h[0][:, 0]
        if terms.foreshortening:
            sj = [x[:, j] for x in s]
            for x, v in zip(sigma, (sj[0] ** 2 / (2 * L), sj[0] * sj[1] / L, (sj[1] ** 2 + sj[0] * sj[2]) / L)):
                x[:, j] += v
        if terms.platform_kinematics:
            for x, c in zip(sigma, platform_offset(eps, h)):
                x[:, j] += c[:, 0]
        if terms.geometric_stiffness:
            n_left = axial_forces(model, motion, idx, [frame], groups=[[lm]], forces=forces)[0]
            rows = strain_rows(lm.reduced)
            N0_mean[:, j] = axial_force_at_points(rows, n_left, frame[1], frame[3]) @ rows.weight / L
    zp = pm.particular(tuple(-x for x in sigma))
    Lambda1 = -pm.multipliers(platform_residual(model, motion, idx, Q, V, A))
    f2 = np.zeros((n, model.size))
    length = np.array([lm.reduced.link.length for lm in links])
    if terms.axial_force_on_slope:
        f2[:, z] -= np.einsum("nj,nja->na", s[0] / length * (Lambda1 - N0_mean), S)
    if terms.constraint_curvature:
        f2[:, z[2]] += eps[0] * np.einsum("nj,nj->n", h0, Lambda1)
    return ConstraintTerms(s, tuple(sigma), zp, Lambda1, N0_mean, f2)
