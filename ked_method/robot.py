"""The flexible 3-RRR in KED form: links, constraint conditions, system equations, outputs.

Independent coordinates Q (the paper's decoupling, SPEC section 7), per chain i:
  [eta_a (active link interior), d_B (elbow translation, global), eta_p (passive link interior)];
then z = (dx, dy, eps) of the platform. Each link's coordinates y_k = [b_k; eta_k] follow as
y_k = T_k(t) Q from the constraint conditions:
  motor:     active root u = v = th = 0 (clamped in the rotating frame, in the link basis);
  elbow:     [u, v]_a,tip = R_a^T d_B,  [u, v]_p,root = R_p^T d_B      (a pin: rotations free);
  platform:  [u, v]_p,tip = R_p^T ([dx, dy] + eps J (C_j - P))         (kinematic condition);
and the platform's Newton-Euler equations (dynamic condition) enter through its kinetic energy.
Virtual work with q = T Q gives the system
  T^T M T Q'' + T^T (2 M T' + C T) Q' + T^T (M T'' + C T' + K T) Q = T^T f,
assembled here for a chunk of time steps at once and integrated by `ked_method.newmark`.
The chains couple only through z, so the effective matrices are inverted by their arrow structure.
Driving moment of chain i: minus the root bending moment EI (k + beta k') of its active link.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from . import link as lk
from . import matrices as mx
from . import moving_frame as mf
from . import newmark
from . import second_order
from .terms import SECOND_ORDER_TERMS, Terms, terms_from_section
from planar_robot.errors import ScenarioError

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion
    from planar_robot.description import Scenario

J = np.array([[0.0, -1.0], [1.0, 0.0]])
DEFAULT_MODES = 2  # fixed-interface modes per link when the scenario does not say


@dataclass(frozen=True)
class KedSolution:
    """KED along a rigid motion, at the integration times t: z = (dx, dy, eps) and its rates,
    the driving moments tau (n, 3) (root bending moments, rigid part included), all coordinates Q
    (with order 2 all of them the totals of both passes, Q1 + Q2), and with order 2 the first
    pass's platform rotation eps1 (n,), which the second pass's platform kinematics
    c = -1/2 eps1^2 (C_j - P) reads (None with order 1)."""

    t: np.ndarray
    z: np.ndarray
    z_d: np.ndarray
    z_dd: np.ndarray
    tau: np.ndarray
    Q: np.ndarray
    eps1: np.ndarray | None = None


@dataclass(frozen=True)
class LinkModel:
    """One link of the robot: its reduced matrices and where it sits in Q."""

    chain: int
    active: bool
    reduced: mf.ReducedLink
    columns: np.ndarray   # columns of Q this link's T_k touches: [eta, d_B] or [d_B, eta, z]
    n_boundary: int

    runs: tuple[tuple[slice, slice], ...] = ()  # columns as contiguous runs (see `column_runs`)

    @property
    def boundary_columns(self) -> np.ndarray:
        """The columns of Q its boundary translations follow through T_b: d_B (active link), or
        d_B then z (passive link)."""
        n_eta = self.reduced.size - self.n_boundary
        return self.columns[n_eta:] if self.active else np.r_[self.columns[:2], self.columns[2 + n_eta:]]

    @property
    def interior_columns(self) -> np.ndarray:
        """The columns of Q of its interior coordinates eta (identity rows of T)."""
        n_eta = self.reduced.size - self.n_boundary
        return self.columns[:n_eta] if self.active else self.columns[2:2 + n_eta]


def column_runs(columns: np.ndarray) -> tuple[tuple[slice, slice], ...]:
    """Columns as contiguous runs: (slice in the link's column list, slice in Q)."""
    breaks = np.flatnonzero(np.diff(columns) != 1) + 1
    starts, ends = np.r_[0, breaks], np.r_[breaks, len(columns)]
    return tuple((slice(int(a), int(b)), slice(int(columns[a]), int(columns[b - 1]) + 1)) for a, b in zip(starts, ends))


def link_model(chain: int, active: bool, reduced: mf.ReducedLink, columns: np.ndarray) -> LinkModel:
    return LinkModel(chain, active, reduced, columns, 2 if active else 4, column_runs(columns))


@dataclass(frozen=True, eq=False)  # compared and hashed by identity: kernel inputs are cached per model
class RobotModel:
    """The assembled robot: its links and the layout of Q ([chain 1, chain 2, chain 3, z])."""

    links: list[LinkModel]
    size: int
    z_columns: np.ndarray
    platform_mass: np.ndarray  # diag(m, m, I)
    terms: Terms
    alpha: float
    beta: float
    gravity: np.ndarray
    root_curvature: list[np.ndarray]  # per chain: row giving k at the active root from y_a
    bending_stiffness: float
    chains: list[slice]               # the columns of each chain (coupled only through z)
    rigid: Scenario                   # the rigid robot of the links' masses (its joint forces give N0)


def check_supported(scenario: Scenario) -> None:
    """Refuse (ScenarioError, naming the leg) a robot this KED model does not build yet: it models
    three RRR legs with flexible links of one length pair and one section (the paper's robot);
    PRR legs and rigid links are the next step (SPEC section 10)."""
    legs = scenario.robot.legs
    for i, leg in enumerate(legs, 1):
        if leg.kind != "RRR":
            raise ScenarioError(f"'robot.legs' leg {i} is {leg.kind}: the KED models (ked, ked2) build RRR legs "
                                "only so far; run it with exudyn-ancf, exudyn-ge, exudyn-rigid or rigid")
        if not all(leg.flexible):
            raise ScenarioError(f"'robot.legs' leg {i}: 'flexible' = {list(leg.flexible)}: the KED models build "
                                "flexible links only so far")
        if leg.link_lengths != legs[0].link_lengths:
            raise ScenarioError(f"'robot.legs' leg {i}: 'link_lengths' = {list(leg.link_lengths)} differ from leg 1's "
                                f"{list(legs[0].link_lengths)}: the KED models build legs of one length pair only so far")
        if any(link != scenario.links for link in leg.links):
            raise ScenarioError(f"'robot.legs' leg {i}: 'widths' or 'heights' differ from the [links] section: the "
                                "KED models build every link with the [links] section only so far")


def section_of(scenario: Scenario) -> mx.Section:
    """The link section from the scenario's derived properties."""
    ln = scenario.links
    return mx.Section(ln.mass_per_length, ln.rotary_inertia_per_length, ln.axial_stiffness,
                      ln.bending_stiffness, ln.shear_stiffness)


_BUILT: dict[str, RobotModel] = {}  # the last few robots built: design loops and iterations rerun them


def build_robot(scenario: Scenario, terms: Terms, modes: int | None = None) -> RobotModel:
    """Links with their bases and the layout of the independent coordinates Q (cached by the
    scenario values it reads, the terms and the modes: a model is immutable)."""
    d = scenario.to_dict()
    key = repr((d["robot"], d["links"], d["discretization"]["elements_per_link"], d["damping"], d["gravity"],
                terms, modes))
    if key not in _BUILT:
        if len(_BUILT) >= 8:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = _build_robot(scenario, terms, modes)
    return _BUILT[key]


def _build_robot(scenario: Scenario, terms: Terms, modes: int | None) -> RobotModel:
    r, n_e = scenario.robot, scenario.discretization.elements_per_link
    section = section_of(scenario)
    masses = (r.lumped_mass, r.lumped_mass)
    check_supported(scenario)
    active_length, passive_length = r.legs[0].link_lengths
    active = lk.assemble_link(section, active_length, n_e, terms, masses)
    passive = lk.assemble_link(section, passive_length, n_e, terms, masses)
    tip = n_e
    ra = mf.reduce_link(active, lk.link_basis(
        active, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")],
        [lk.dof(tip, "u"), lk.dof(tip, "v")], modes))
    rp = mf.reduce_link(passive, lk.link_basis(
        passive, [], [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(tip, "u"), lk.dof(tip, "v")], modes))
    links, col, chains = [], 0, []
    for i in range(3):
        na, np_ = ra.size - 2, rp.size - 4
        # chain layout [eta_a, d_B, eta_p]: each link's columns are then one run (+ z)
        eta_a = np.arange(col, col + na)
        d_b = np.arange(col + na, col + na + 2)
        eta_p = np.arange(col + na + 2, col + na + 2 + np_)
        col += na + np_ + 2
        links.append(link_model(i, True, ra, np.concatenate([eta_a, d_b])))
        links.append(link_model(i, False, rp, np.concatenate([d_b, eta_p])))
        chains.append(slice(int(col - na - np_ - 2), int(col)))
    z = np.arange(col, col + 3)
    links = [lm if lm.active else link_model(lm.chain, False, lm.reduced, np.concatenate([lm.columns, z]))
             for lm in links]
    k_root = ra.Phi[lk.dof(0, "k")]
    # the rigid robot the links' masses make: no end masses when the model leaves them out
    rigid = scenario if terms.lumped_mass else scenario.with_values({"robot.lumped_mass": 0.0})
    return RobotModel(links, col + 3, z, np.array([r.platform_mass, r.platform_mass, r.platform_inertia]),
                      terms, scenario.damping.mass_proportional, scenario.damping.stiffness_proportional,
                      np.asarray(scenario.gravity.vector, float), [k_root] * 3, section.bending_stiffness,
                      chains, rigid)


def rotation_transpose(a: np.ndarray, w: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, ...]:
    """R(a)^T and its first and second time derivatives, each (n, 2, 2)."""
    c, s = np.cos(a), np.sin(a)
    Rt = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
    RtJ = Rt @ J
    Rt_d = -w[:, None, None] * RtJ
    Rt_dd = -e[:, None, None] * RtJ - (w**2)[:, None, None] * Rt
    return Rt, Rt_d, Rt_dd


def link_groups(model: RobotModel) -> list[list[LinkModel]]:
    """The active links and the passive links: each group shares its matrices and is batched."""
    return [[lm for lm in model.links if lm.active], [lm for lm in model.links if not lm.active]]


def _stack(x: np.ndarray, chains: list[int]) -> np.ndarray:
    """(n, 3, ...) -> (len(chains) n, ...), chain after chain."""
    x = np.moveaxis(x[:, chains], 1, 0)
    return x.reshape((-1,) + x.shape[2:])


def frame_motion(links: list[LinkModel], motion, idx: np.ndarray, gravity: np.ndarray):
    """Angle, w, e and origin acceleration in the link frame (ax, ay) of links of one type,
    each stacked chain after chain ((k n,))."""
    chains = [lm.chain for lm in links]
    if links[0].active:
        a, w, e = (_stack(x[idx], chains) for x in (motion.theta, motion.theta_d, motion.theta_dd))
        O_dd = np.zeros((len(a), 2))
    else:
        a, w, e = (_stack(x[idx], chains) for x in (motion.beta, motion.beta_d, motion.beta_dd))
        O_dd = _stack(motion.elbow_dd[idx], chains)
    Rt, _, _ = rotation_transpose(a, w, e)
    acc = np.einsum("nab,nb->na", Rt, O_dd - gravity)
    return a, w, e, acc[:, 0], acc[:, 1]


def transformation(links: list[LinkModel], motion, idx: np.ndarray, a, w, e) -> tuple[np.ndarray, ...]:
    """T_k, T_k', T_k'' (k n, r, c) of links of one type: their coordinates [b; eta] from their
    columns of Q ([eta, d_B] active, [d_B, eta, z] passive)."""
    lm = links[0]
    n, r, c = len(a), lm.reduced.size, len(lm.columns)
    nb = lm.n_boundary
    n_eta = r - nb
    eta, elbow = (0, n_eta) if lm.active else (2, 0)  # where eta and d_B sit in the columns
    T, Td, Tdd = (np.zeros((n, r, c)) for _ in range(3))
    T[:, nb:, eta:eta + n_eta] = np.eye(n_eta)
    Rt = rotation_transpose(a, w, e)
    for X, R in zip((T, Td, Tdd), Rt):  # elbow translation d_B
        X[:, 0:2, elbow:elbow + 2] = R
    if not lm.active:  # platform joint: [dx, dy] + eps J (C_j - P)
        chains = [lm.chain for lm in links]
        arm, arm_d, arm_dd = (_stack(v[idx] - p[idx, None, :2], chains) for v, p in (
            (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd)))
        Ja, Ja_d, Ja_dd = arm @ J.T, arm_d @ J.T, arm_dd @ J.T
        lever = (np.einsum("nab,nb->na", Rt[0], Ja),
                 np.einsum("nab,nb->na", Rt[1], Ja) + np.einsum("nab,nb->na", Rt[0], Ja_d),
                 np.einsum("nab,nb->na", Rt[2], Ja) + 2 * np.einsum("nab,nb->na", Rt[1], Ja_d)
                 + np.einsum("nab,nb->na", Rt[0], Ja_dd))
        for X, R, h in zip((T, Td, Tdd), Rt, lever):
            X[:, 2:4, n_eta + 2:n_eta + 4] = R   # z = (dx, dy, eps) follows eta
            X[:, 2:4, n_eta + 4] = h
    return T, Td, Tdd


def system_equations(model: RobotModel, motion, idx: np.ndarray, static: bool = False):
    """M, C, K (n, N, N) and f (n, N) of the robot at the time indices idx.

    static=True gives the quasi-static problem (K and f only, no frame rates; its solution's axial
    forces are the check of `axial_forces`)."""
    n, N = len(idx), model.size
    # accumulate with time last: the link blocks then add into contiguous rows
    M, C, K = (np.zeros((N, N, n)) for _ in range(3))
    f = np.zeros((n, N))
    groups = link_groups(model)
    frames = [frame_motion(g, motion, idx, model.gravity) for g in groups]
    N0 = [None] * len(groups)
    if model.terms.geometric_stiffness and not static:
        N0 = axial_forces(model, motion, idx, frames)
    for group, (a, w, e, ax, ay), n0 in zip(groups, frames, N0):
        rl = group[0].reduced
        T, Td, Tdd = transformation(group, motion, idx, a, w, e)
        Tt = T.transpose(0, 2, 1)
        if static:
            blocks = [(K, Tt @ rl.K @ T)]
            load = np.einsum("nrc,nr->nc", T, mf.inertia_load(rl, w, e, ax, ay))
        else:
            Mk, Ck, Kk, fk = mf.link_equations(rl, model.terms, w, e, ax, ay, model.alpha, model.beta, n0)
            blocks = [(M, Tt @ (Mk @ T)), (C, Tt @ (2 * (Mk @ Td) + Ck @ T)),
                      (K, Tt @ (Mk @ Tdd + Ck @ Td + Kk @ T))]
            load = np.einsum("nrc,nr->nc", T, fk)
        for j, lm in enumerate(group):
            part = slice(j * n, (j + 1) * n)
            for A, block in blocks:
                scatter(A, block[part], lm)
            f[:, lm.columns] += load[part]
    z = model.z_columns
    pose_dd = motion.pose_dd[idx] - np.array([*model.gravity, 0.0])
    if not static:
        M[z, z, :] += model.platform_mass[:, None]
    f[:, z] -= model.platform_mass * pose_dd
    M, C, K = (np.ascontiguousarray(A.transpose(2, 0, 1)) for A in (M, C, K))
    return M, C, K, f


def scatter(A: np.ndarray, block: np.ndarray, lm: LinkModel) -> None:
    """A[cols, cols, :] += block (n, c, c), by contiguous runs of the link's columns."""
    block = block.transpose(1, 2, 0)
    for la, qa in lm.runs:
        for lb, qb in lm.runs:
            A[qa, qb, :] += block[la, lb, :]


def arrow_inverse(model: RobotModel, S: np.ndarray) -> np.ndarray:
    """Inverse of a stack of system matrices by their arrow structure: the chains couple only
    through the platform z, so invert the chain blocks and the Schur complement on z."""
    z = slice(model.z_columns[0], model.z_columns[-1] + 1)
    inv = np.zeros_like(S)
    Dinv = [np.linalg.inv(S[:, c, c]) for c in model.chains]
    X = [Di @ S[:, c, z] for Di, c in zip(Dinv, model.chains)]     # D^-1 B
    Y = [S[:, z, c] @ Di for Di, c in zip(Dinv, model.chains)]     # C D^-1
    schur = S[:, z, z] - sum(S[:, z, c] @ Xc for c, Xc in zip(model.chains, X))
    Sz = np.linalg.inv(schur)
    inv[:, z, z] = Sz
    for c, Di, Xc, Yc in zip(model.chains, Dinv, X, Y):
        XS = Xc @ Sz
        inv[:, c, z] = -XS
        inv[:, z, c] = -Sz @ Yc
        inv[:, c, c] = Di
        for d, Yd in zip(model.chains, Y):
            inv[:, c, d] += XS @ Yd
    return inv


def motion_at(motion: RigidMotion, idx: np.ndarray) -> RigidMotion:
    """The rigid motion at the time indices idx."""
    return replace(motion, **{f.name: getattr(motion, f.name)[idx] for f in fields(motion) if f.name != "base"})


def axial_forces(model: RobotModel, motion, idx: np.ndarray, frames) -> list[np.ndarray]:
    """N0 of the rigid motion per link group ((k n, n_e), N_left per element), exactly: the axial
    component of the force at the link's tip joint (rigid inverse dynamics, `joint_forces`) plus
    the axial inertia load of the part of the link beyond each element's left node x0,
        N0(x0) = F_tip . e1 - m_tip (ax - w^2 L) - rho A [ax (L - x0) - w^2 (L^2 - x0^2) / 2].
    """
    from planar_robot.dynamics import joint_forces

    rho_i = model.rigid.links.rotary_inertia_per_length if model.terms.rotary_inertia else 0.0
    F, G = joint_forces(model.rigid, motion_at(motion, idx), rotary_inertia=rho_i)
    m_tip = model.rigid.robot.lumped_mass
    out = []
    for group, (a, w, e, ax, ay) in zip(link_groups(model), frames):
        rl = group[0].reduced
        tip = _stack(-G if group[0].active else -F, [lm.chain for lm in group])  # force on the link
        e1 = np.stack([np.cos(a), np.sin(a)], -1)
        L = rl.link.length
        x0 = np.arange(rl.link.n_elements) * rl.link.element_length
        beyond = np.outer(ax, L - x0) - np.outer(w**2, (L**2 - x0**2) / 2)
        N0 = np.einsum("na,na->n", tip, e1) - m_tip * (ax - w**2 * L)
        out.append(N0[:, None] - rl.mass_per_length * beyond)
    return out


def quasi_static_axial_forces(model: RobotModel, motion, idx: np.ndarray, frames) -> list[np.ndarray]:
    """N0 as `axial_forces` gives it, from the quasi-static KED solution instead (the robot with
    motors locked is statically determinate): exact with the full FE model, the check of
    `axial_forces`; the reduced basis gets it wrong by up to 3 %."""
    _, _, Ks, fs = system_equations(model, motion, idx, static=True)
    Qs = np.linalg.solve(Ks, fs[..., None])[..., 0]
    out = []
    for group, (a, w, e, ax, ay) in zip(link_groups(model), frames):
        T, _, _ = transformation(group, motion, idx, a, w, e)
        Qc = np.concatenate([Qs[:, lm.columns] for lm in group])
        ys = np.einsum("nrc,nc->nr", T, Qc)
        out.append(mf.axial_force(group[0].reduced, ys, w, e, ax, ay))
    return out


def driving_moments(model: RobotModel, motion, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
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


def simulate_motion(scenario: Scenario, motion: RigidMotion, terms: Terms | None = None,
                    modes: int | None = None, order: int = 1) -> KedSolution:
    """Run KED along a given rigid motion (uniform times motion.t, from rest).

    modes: fixed-interface modes per link (negative: full FE model; None: the scenario's).
    order: 1 is the paper's linear KED (`ked`); 2 adds the second pass of `ked2` (the quadratic
    terms of `ked_method.quadratic` that the scenario's `[ked]` switches keep); the solution is
    then Q1 + Q2. Raises SolverError naming the time at which the solution left the physically
    meaningful range (`elastic_bounds`) or stopped being finite."""
    if order not in (1, 2):
        raise ValueError(f"KED order must be 1 (ked) or 2 (ked2), not {order!r}")
    terms = terms_from_section(scenario.ked) if terms is None else terms
    modes = modes_of(scenario) if modes is None else modes
    model = build_robot(scenario, terms, modes)
    t = np.asarray(motion.t, float)
    h = t[1] - t[0]
    if not np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12):
        raise ValueError("simulate_motion needs uniform time steps")
    second = np.array([getattr(terms, name) for name in SECOND_ORDER_TERMS]) if order == 2 else None
    X, tau, X1 = integrate(model, motion, h, elastic_bounds(scenario, model), second)
    z = model.z_columns
    eps1 = X1[0][:, z[2]].copy() if order == 2 else None
    return KedSolution(t, X[0][:, z], X[1][:, z], X[2][:, z], tau, X[0], eps1)


def elastic_bounds(scenario: Scenario, model: RobotModel) -> np.ndarray:
    """Per coordinate of Q, the largest magnitude inside the physically meaningful range that the
    kernel checks as it goes (`planar_robot.limits.elastic_range`: no joint moved by more than its
    fraction of the shorter link): the elbow and platform translations within that distance, the
    platform's elastic rotation within it over the circumradius; modal coordinates only finite.
    The response's own check (`limits.check_response`) then applies the exact rule."""
    from planar_robot.limits import elastic_range

    reach = elastic_range(scenario).max_joint_displacement
    bound = np.full(model.size, np.inf)
    for lm in model.links:
        bound[lm.boundary_columns[:2]] = reach  # the elbow translation d_B
    z = model.z_columns
    bound[z[:2]] = reach
    bound[z[2]] = reach / np.linalg.norm(scenario.robot.platform_vertices_local, axis=1).max()
    return bound


def time_loop(model: RobotModel, motion, h: float, bound: np.ndarray,
              second_order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Q, Q', Q'') (3, n, N) and the driving moments (n, 3) at the times of the motion from rest,
    by the compiled kernel (`ked_method.kernel`); with `second_order` (the switches of its terms)
    the sum of both passes. SolverError when the solution leaves `bound`."""
    X, tau, _ = integrate(model, motion, h, bound, second_order)
    return X, tau


def integrate(model: RobotModel, motion, h: float, bound: np.ndarray,
              second_order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`time_loop`'s X and moments, and the first pass X1 alone (X itself with one pass)."""
    from planar_robot.errors import SolverError

    from . import kernel

    X, tau, good, X1 = kernel.run(model, motion, h, initial_state(model, motion), bound, second_order)
    if good < len(motion.t) - 1:
        bad = min(good + kernel.CHECK_EVERY, len(motion.t) - 1)
        raise SolverError(f"KED left the physically meaningful range (an elbow or platform joint moved by more "
                          f"than {bound[model.z_columns[0]]:.3g} m, or a value not finite) at t = "
                          f"{motion.t[bad]:.6g} s (checked inside at t = {motion.t[good]:.6g} s)",
                          float(motion.t[good]))
    return X, tau, X1


def initial_state(model: RobotModel, motion) -> np.ndarray:
    """(Q, Q', Q'') at t_0: at rest, with the consistent acceleration (least squares: massless
    coordinates have none); zero when the motion starts at rest and unloaded."""
    x0 = np.zeros((3, model.size))
    start = [x[0] for x in (motion.theta_d, motion.theta_dd, motion.beta_d, motion.beta_dd,
                            motion.elbow_dd, motion.pose_dd)]
    if not np.any(model.gravity) and not any(np.any(x) for x in start):
        return x0
    M0, C0, K0, f0 = system_equations(model, motion, np.array([0]))
    x0[2] = np.linalg.lstsq(M0[0], f0[0], rcond=None)[0]
    return x0


def reference_time_loop(model: RobotModel, motion, h: float, order: int = 1
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same time loop in plain numpy (`system_equations` and `newmark.integrate`; order 2 adds
    the second pass forced by `second_order.forcing_history`): the check of the kernel."""
    def solve(assemble):
        return newmark.integrate(assemble, len(motion.t) - 1, h, inverse=lambda S: arrow_inverse(model, S))

    Q, V, A = solve(lambda idx: system_equations(model, motion, idx))
    if order == 2:  # pass 2: the same system, forced by the quadratic terms of pass 1
        f2 = second_order.forcing_history(model, motion, Q, V, A)
        Q2, V2, A2 = solve(lambda idx: (*system_equations(model, motion, idx)[:3], f2[idx]))
        Q, V, A = Q + Q2, V + V2, A + A2
    return Q, V, A


def modes_of(scenario: Scenario) -> int:
    """Fixed-interface modes kept per link (negative: the full FE model), from the `[ked]` section."""
    return int(getattr(scenario.ked, "modes_per_link", DEFAULT_MODES))


def natural_modes(scenario: Scenario, t: float = 0.0, count: int = 10, terms: Terms | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Natural frequencies (Hz, ascending) and modes of the robot frozen at the pose of time t,
    motors locked (full FE model): the mode vectors in Q (columns) and the columns of z in Q."""
    from planar_robot.kinematics import commanded_motion

    terms = terms_from_section(scenario.ked) if terms is None else terms
    model = build_robot(scenario, terms, modes=None)
    motion = commanded_motion(scenario, np.array([float(t)]))
    M, K = np.zeros((model.size,) * 2), np.zeros((model.size,) * 2)
    idx = np.array([0])
    for group in link_groups(model):
        a, w, e, _, _ = frame_motion(group, motion, idx, model.gravity)
        T = transformation(group, motion, idx, a, w, e)[0]
        for lm, Tk in zip(group, T):
            ix = np.ix_(lm.columns, lm.columns)
            M[ix] += Tk.T @ lm.reduced.M @ Tk
            K[ix] += Tk.T @ lm.reduced.K @ Tk
    M[model.z_columns, model.z_columns] += model.platform_mass
    # largest 1/w^2 of (M, K): K is definite with the motors locked, M need not be
    count = min(count, model.size)
    mu, X = lk.largest_modes(M, K, count)
    return 1.0 / np.sqrt(mu[::-1]) / (2 * np.pi), X[:, ::-1], model.z_columns


def natural_frequencies(scenario: Scenario, t: float = 0.0, count: int = 10, terms: Terms | None = None) -> np.ndarray:
    """Natural frequencies (Hz) of the robot frozen at the pose of time t, motors locked (full FE)."""
    return natural_modes(scenario, t, count, terms)[0]
