"""The physical motion of the KED model's displacement field, built without its moving-frame algebra
(a test helper for `test_ked_terms` and `test_ked_robot`).

The KED model describes every material point of link k by its rigid frame (origin O, angle a of the
nominal rigid motion) and its elastic displacement in that frame, y_k = T_k(t) Q:

    r(x, t) = O(t) + R(a(t)) ([x, 0] + N(x) Phi y_k),     section angle  a(t) + N_th(x) Phi y_k,

and the platform's pose is the nominal pose plus z. Here r = r0(t) + A(t) Q at the Gauss points of
every element (weights rho A dx) and at the lumped masses, and the section angle is
angle0(t) + B(t) Q (weights rho I dx). Only the element's shape functions, each link's basis Phi
and the transformation T(t) itself are taken from `ked_method`; every time derivative is a finite
difference in time at fixed Q, so none of the model's Coriolis, centripetal, tangential,
rigid-body-load, T' or T'' terms is used. From it:

- `exact_inertia`: the inertia terms of Lagrange's equations of the exact kinetic energy,
  M = sum m A^T A, G = 2 sum m A^T A' (on Q'), K = sum m A^T A'' (on Q), f = -sum m A^T r0''
  (plus the section rotations and the platform);
- `exact_damping`: the Rayleigh force sum T^T beta K (T Q' + T' Q) as matrices on Q' and Q;
- `jacobi_power`: the power balance of those equations along a solution;
- `geometric_stiffness_reference`: sum T^T (int N0 v'^T v') T with the axial force N0 of the rigid
  motion by Newton-Euler (`rigid_axial_forces`), not by the model's quasi-static solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ked_method import element as el
from ked_method import link as lk
from ked_method import matrices as mx
from ked_method.constraints import frame_motion, transformation
from ked_method.layout import RobotModel, link_groups, section_of
from planar_robot.kinematics import RigidMotion, commanded_motion, cross, dot, normal, unit

# five-point central differences: first and second derivative weights for offsets -2..2
OFFSETS = np.arange(-2, 3)
D1 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
D2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


@dataclass(frozen=True)
class LinkPoints:
    """Mass points of one link type in its frame: translational (Gauss points and lumped masses)
    and rotational (Gauss points), with their displacement rows on the reduced coordinates y."""

    x: np.ndarray         # (p,) position along the link
    mass: np.ndarray      # (p,)
    disp: np.ndarray      # (p, 2, r): [u, v] = disp @ y
    inertia: np.ndarray   # (g,) rho I dx
    angle: np.ndarray     # (g, r): th = angle @ y


def link_points(scenario, model: RobotModel, active: bool) -> LinkPoints:
    """Gauss points (8 per element) and end masses of the active or passive link."""
    r, n_e = scenario.robot, scenario.discretization.elements_per_link
    section, terms = section_of(scenario.links), model.terms
    length = r.legs[0].link_lengths[0] if active else r.legs[0].link_lengths[1]
    Phi = next(lm for lm in model.links if lm.active == active).reduced.Phi
    Le, phi = length / n_e, mx.shear_flexibility(section, terms.shear)
    n_dof = Phi.shape[0]
    xs, masses, rows_u, rows_v, rows_th, rot = [], [], [], [], [], []
    for e in range(n_e):
        d = lk.element_dofs(e)
        for shape, rows in ((el.shape_u, rows_u), (el.shape_v, rows_v), (el.shape_th, rows_th)):
            full = np.zeros((len(mx.XI), n_dof))
            full[:, d] = shape(mx.XI, Le, phi) if shape is el.shape_v else shape(mx.XI, Le)
            rows.append(full)
        xs.append(e * Le + mx.XI * Le)
        masses.append(section.mass_per_length * mx.W * Le)
        rot.append((section.rotary_inertia_per_length if terms.rotary_inertia else 0.0) * mx.W * Le)
    Nu, Nv, Nth = (np.concatenate(rows) for rows in (rows_u, rows_v, rows_th))
    x, mass = np.concatenate(xs), np.concatenate(masses)
    if terms.lumped_mass:
        for node in (0, n_e):
            eu, ev = np.zeros((1, n_dof)), np.zeros((1, n_dof))
            eu[0, lk.dof(node, "u")], ev[0, lk.dof(node, "v")] = 1.0, 1.0
            Nu, Nv = np.vstack([Nu, eu]), np.vstack([Nv, ev])
            x, mass = np.r_[x, node * Le], np.r_[mass, r.lumped_mass]
    disp = np.stack([Nu @ Phi, Nv @ Phi], axis=1)
    return LinkPoints(x, mass, disp, np.concatenate(rot), Nth @ Phi)


def rotation(a: np.ndarray) -> np.ndarray:
    """R(a), (n, 2, 2)."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@dataclass(frozen=True)
class Placement:
    """Absolute positions r = r0 + A Q of all mass points and section angles angle0 + B Q at times n."""

    mass: np.ndarray      # (P,)
    r0: np.ndarray        # (n, P, 2)
    A: np.ndarray         # (n, P, 2, N)
    inertia: np.ndarray   # (G,), the platform's I last
    angle0: np.ndarray    # (n, G)
    B: np.ndarray         # (n, G, N)


def link_frames(model: RobotModel, motion: RigidMotion, idx: np.ndarray):
    """Per link (model.links order within each type): the link, its frame angle a (n,), origin
    (n, 2) and transformation T (n, r, c) at the time indices idx."""
    n = len(idx)
    for group in link_groups(model):
        a, w, e, _, _ = frame_motion(group, motion, idx, model.gravity)
        T, _, _ = transformation(group, motion, idx, a, w, e)
        for j, lm in enumerate(group):
            part = slice(j * n, (j + 1) * n)
            origin = motion.base[lm.chain][None] if lm.active else motion.elbow[idx, lm.chain]
            yield lm, a[part], np.broadcast_to(origin, (n, 2)), T[part]


def placement(model: RobotModel, motion: RigidMotion, idx: np.ndarray,
              points: tuple[LinkPoints, LinkPoints]) -> Placement:
    """Where the mass points are for the coordinates Q at the time indices idx of the motion."""
    n, N = len(idx), model.size
    mass, r0, A, inertia, angle0, B = [], [], [], [], [], []
    for lm, a, origin, Tk in link_frames(model, motion, idx):
        pts = points[0 if lm.active else 1]
        R = rotation(a)
        local = np.stack([pts.x, np.zeros_like(pts.x)], -1)
        r0.append(origin[:, None] + np.einsum("nab,pb->npa", R, local))
        Ak = np.zeros((n, len(pts.x), 2, N))
        Ak[..., lm.columns] = np.einsum("nab,npbc->npac", R, np.einsum("pbr,nrc->npbc", pts.disp, Tk))
        A.append(Ak)
        mass.append(pts.mass)
        Bk = np.zeros((n, len(pts.inertia), N))
        Bk[..., lm.columns] = np.einsum("gr,nrc->ngc", pts.angle, Tk)
        B.append(Bk)
        angle0.append(np.repeat(a[:, None], len(pts.inertia), axis=1))
        inertia.append(pts.inertia)
    z = model.z_columns
    m, _, I = model.platform_mass
    Az = np.zeros((n, 1, 2, N))
    Az[:, 0, 0, z[0]], Az[:, 0, 1, z[1]] = 1.0, 1.0
    r0.append(motion.pose[idx, None, :2])
    A.append(Az)
    mass.append(np.array([m]))
    Bz = np.zeros((n, 1, N))
    Bz[:, 0, z[2]] = 1.0
    B.append(Bz)
    angle0.append(motion.pose[idx, 2:3])
    inertia.append(np.array([I]))
    return Placement(np.concatenate(mass), np.concatenate(r0, 1), np.concatenate(A, 1),
                     np.concatenate(inertia), np.concatenate(angle0, 1), np.concatenate(B, 1))


def positions(model: RobotModel, motion: RigidMotion, Q: np.ndarray,
              points: tuple[LinkPoints, LinkPoints]) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, P, 2) and section angles (n, G) of the mass points (same order as
    `placement`) for the coordinates Q (n, N) at the motion's times."""
    idx = np.arange(len(Q))
    r, angle = [], []
    for lm, a, origin, Tk in link_frames(model, motion, idx):
        pts = points[0 if lm.active else 1]
        y = np.einsum("nrc,nc->nr", Tk, Q[:, lm.columns])
        local = np.stack([pts.x, np.zeros_like(pts.x)], -1) + np.einsum("pbr,nr->npb", pts.disp, y)
        r.append(origin[:, None] + np.einsum("nab,npb->npa", rotation(a), local))
        angle.append(a[:, None] + y @ pts.angle.T)
    z = model.z_columns
    r.append(motion.pose[:, None, :2] + Q[:, None, z[:2]])
    angle.append(motion.pose[:, 2:3] + Q[:, z[2:]])
    return np.concatenate(r, 1), np.concatenate(angle, 1)


def point_masses(model: RobotModel, points: tuple[LinkPoints, LinkPoints]) -> tuple[np.ndarray, np.ndarray]:
    """Masses (P,) and rotary inertias (G,) in the order of `positions`."""
    order = [lm for g in link_groups(model) for lm in g]
    m = [points[0 if lm.active else 1].mass for lm in order] + [model.platform_mass[:1]]
    I = [points[0 if lm.active else 1].inertia for lm in order] + [model.platform_mass[2:]]
    return np.concatenate(m), np.concatenate(I)


def shifted_placements(scenario, model: RobotModel, t: np.ndarray, delta: float,
                       points: tuple[LinkPoints, LinkPoints]) -> list[Placement]:
    """Placements at t + k delta, k = -2..2, of the scenario's commanded motion."""
    out = []
    for k in OFFSETS:
        motion = commanded_motion(scenario, t + k * delta)
        out.append(placement(model, motion, np.arange(len(t)), points))
    return out


def _rate(values: list[np.ndarray], weights: np.ndarray, delta: float, order: int) -> np.ndarray:
    return sum(wk * v for wk, v in zip(weights, values)) / delta**order


def exact_inertia(scenario, model: RobotModel, t: np.ndarray, delta: float = 1e-3):
    """Inertia matrices M, G (on Q'), K (on Q) and the rigid-motion load f (on the right-hand side)
    of the exact kinetic energy at times t, (n, N, N) and (n, N)."""
    points = (link_points(scenario, model, True), link_points(scenario, model, False))
    P = shifted_placements(scenario, model, t, delta, points)
    mid = P[2]
    A, A_d, A_dd = mid.A, _rate([p.A for p in P], D1, delta, 1), _rate([p.A for p in P], D2, delta, 2)
    B, B_d, B_dd = mid.B, _rate([p.B for p in P], D1, delta, 1), _rate([p.B for p in P], D2, delta, 2)
    r0_dd = _rate([p.r0 for p in P], D2, delta, 2)
    a0_dd = _rate([p.angle0 for p in P], D2, delta, 2)
    m, I = mid.mass, mid.inertia

    def gram(X, Y, Bx, By):
        return np.einsum("p,npai,npaj->nij", m, X, Y) + np.einsum("g,ngi,ngj->nij", I, Bx, By)

    M = gram(A, A, B, B)
    G = 2 * gram(A, A_d, B, B_d)
    K = gram(A, A_dd, B, B_dd)
    f = -np.einsum("p,npai,npa->ni", m, A, r0_dd) - np.einsum("g,ngi,ng->ni", I, B, a0_dd)
    return M, G, K, f


def elastic_coordinates(model: RobotModel, motion: RigidMotion, Q: np.ndarray) -> list[np.ndarray]:
    """y_k = T_k Q (n, r) of every link, in model.links order."""
    out = {id(lm): np.einsum("nrc,nc->nr", Tk, Q[:, lm.columns])
           for lm, _, _, Tk in link_frames(model, motion, np.arange(len(Q)))}
    return [out[id(lm)] for lm in model.links]


def elastic_energy(model: RobotModel, motion: RigidMotion, Q: np.ndarray) -> np.ndarray:
    """U = sum_k 1/2 y_k^T K_k y_k (n,)."""
    return sum(0.5 * np.einsum("ni,ij,nj->n", y, lm.reduced.K, y)
               for y, lm in zip(elastic_coordinates(model, motion, Q), model.links))


def newmark_rates(Q: np.ndarray, h: float) -> np.ndarray:
    """Q' of an average-acceleration solution from rest, from its trapezoidal rule
    Q_{n+1} - Q_n = h/2 (Q'_n + Q'_{n+1})."""
    V = np.zeros_like(Q)
    for n in range(len(Q) - 1):
        V[n + 1] = 2 * (Q[n + 1] - Q[n]) / h - V[n]
    return V


def jacobi_power(scenario, model: RobotModel, t: np.ndarray, Q: np.ndarray, V: np.ndarray,
                 delta: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """The power balance of the model as Lagrange's equations of L = T(Q, Q', t) - U(Q, t) with
    Rayleigh damping: the Jacobi energy h = T2 - T0 + U (T2 = 1/2 Q'^T M Q', T0 = T(Q, 0, t)) changes
    at the rate

        dh/dt = -dT/dt|_(Q, Q') + dU/dt|_Q - Q'^T F_d,    F_d = sum_k T_k^T beta K_k y_k',

    the power the prescribed rigid motion feeds into the elastic motion (T and U depend on t at
    fixed Q through the frames) minus the damping's. Returns h and that rate, both (n,), from the
    exact kinetic energy and finite differences in time at fixed Q (nothing of the model's
    moving-frame terms)."""
    points = (link_points(scenario, model, True), link_points(scenario, model, False))
    mass, inertia = point_masses(model, points)
    motions = {m: commanded_motion(scenario, t + m * delta) for m in range(-4, 5)}
    at = {m: positions(model, motion, Q, points) for m, motion in motions.items()}

    def energy(vel, spin):
        return 0.5 * (np.einsum("p,npa,npa->n", mass, vel, vel) + np.einsum("g,ng,ng->n", inertia, spin, spin))

    def fixed_q_rates(sh):  # dr/dt and d(angle)/dt at fixed Q, time t + sh delta
        return [_rate([at[sh + k][i] for k in OFFSETS], D1, delta, 1) for i in (0, 1)]

    T, T0, T2 = [], None, None
    for sh in OFFSETS:
        moved = positions(model, motions[sh], Q + V, points)  # r(Q + V) - r(Q) = (dr/dQ) V
        along_v = [moved[i] - at[sh][i] for i in (0, 1)]
        frame = fixed_q_rates(sh)
        T.append(energy(frame[0] + along_v[0], frame[1] + along_v[1]))
        if sh == 0:
            T0, T2 = energy(*frame), energy(*along_v)
    dT = D1 @ np.array(T) / delta
    shifted = [motions[k] for k in OFFSETS]
    dU = sum(w * elastic_energy(model, m, Q) for w, m in zip(D1, shifted)) / delta
    y_at_fixed_q = [elastic_coordinates(model, m, Q) for m in shifted]
    y_of_v = elastic_coordinates(model, motions[0], V)
    damping = 0.0
    for k, lm in enumerate(model.links):
        y_d = sum(w * y[k] for w, y in zip(D1, y_at_fixed_q)) / delta + y_of_v[k]
        damping = damping + model.beta * np.einsum("ni,ij,nj->n", y_of_v[k], lm.reduced.K, y_d)
    h = T2 - T0 + elastic_energy(model, motions[0], Q)
    return h, -dT + dU - damping


def exact_damping(scenario, model: RobotModel, t: np.ndarray, delta: float = 1e-4):
    """The Rayleigh damping force sum_k T_k^T beta K_k y_k' with y_k' = T_k Q' + T_k' Q as the
    matrices on Q' and on Q, (n, N, N) each, T_k' by finite differences in time."""
    n, N = len(t), model.size
    frames = [list(link_frames(model, commanded_motion(scenario, t + k * delta), np.arange(n))) for k in OFFSETS]
    C, K = np.zeros((n, N, N)), np.zeros((n, N, N))
    for j, (lm, _, _, Tk) in enumerate(frames[2]):
        Tk_d = sum(w * f[j][3] for w, f in zip(D1, frames)) / delta
        ix = np.ix_(np.arange(n), lm.columns, lm.columns)
        TtK = model.beta * Tk.transpose(0, 2, 1) @ lm.reduced.K
        C[ix] += TtK @ Tk
        K[ix] += TtK @ Tk_d
    return C, K


def rigid_axial_forces(scenario, terms, motion: RigidMotion, x_active: np.ndarray, x_passive: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Axial force N0 (tension positive) of the rigid motion in the active and passive links at the
    positions x along them, (n, 3, len(x)), by Newton-Euler from the platform's end: the robot
    with its motors locked is statically determinate, so the joint forces follow from
    equilibrium alone. Per chain, the passive link's moment about its elbow gives the platform
    joint force normal to it, the platform's three equations the three axial components, the
    passive link's force balance the elbow force; N0(x) is then the axial force carrying the
    link's part beyond x (its distributed mass, rho A, and the lumped mass at its tip)."""
    r, ln = scenario.robot, scenario.links
    l1, l2, rA, rI, m = (r.legs[0].link_lengths[0], r.legs[0].link_lengths[1], ln.mass_per_length,
                         ln.rotary_inertia_per_length, r.lumped_mass)
    rI = rI if terms.rotary_inertia else 0.0
    m = m if terms.lumped_mass else 0.0
    e_a, e_b, n_b = unit(motion.theta), unit(motion.beta), normal(motion.beta)
    td, bd, bdd = motion.theta_d[..., None], motion.beta_d[..., None], motion.beta_dd[..., None]
    B_dd = motion.elbow_dd                                      # (n, 3, 2)
    tip_dd = B_dd + l2 * (bdd * n_b - bd**2 * e_b)              # the passive tip's acceleration
    # passive link with its two end masses: total force and moment about the elbow
    force = rA * l2 * B_dd + rA * l2**2 / 2 * (bdd * n_b - bd**2 * e_b) + m * (B_dd + tip_dd)
    moment = ((rA * l2**2 / 2 + m * l2) * cross(e_b, B_dd)
              + (rA * l2**3 / 3 + m * l2**2 + rI * l2) * motion.beta_dd)
    normal_part = moment / l2                                   # F_C . n_b, F_C on the link
    arm = motion.vertex - motion.pose[:, None, :2]
    # the platform: -sum F_C = m_P P'', -sum arm x F_C = I_P phi'' for the axial parts s_i
    A = np.concatenate([np.swapaxes(e_b, 1, 2), cross(arm, e_b)[:, None, :]], axis=1)  # (n, 3, 3)
    rhs = -np.concatenate([r.platform_mass * motion.pose_dd[:, :2], r.platform_inertia * motion.pose_dd[:, 2:]], 1)
    rhs -= np.concatenate([np.einsum("ni,nia->na", normal_part, n_b), np.sum(normal_part * cross(arm, n_b), 1)[:, None]], 1)
    axial = np.linalg.solve(A, rhs[..., None])[..., 0]         # F_C . e_b
    F_C = axial[..., None] * e_b + normal_part[..., None] * n_b
    F_B = force - F_C                                           # on the passive link at the elbow
    xp, xa = x_passive[None, None], x_active[None, None]
    along_b = dot(e_b, B_dd)[..., None]
    N_passive = (dot(e_b, F_C)[..., None] - rA * ((l2 - xp) * along_b - bd**2 * (l2**2 - xp**2) / 2)
                 - m * dot(e_b, tip_dd)[..., None])
    elbow_acc = dot(e_a, B_dd)[..., None]                       # = -l1 theta'^2
    N_active = (dot(e_a, -F_B)[..., None] + rA * td**2 * (l1**2 - xa**2) / 2 - m * elbow_acc)
    return N_active, N_passive


def geometric_stiffness_reference(scenario, model: RobotModel, t: np.ndarray) -> np.ndarray:
    """sum_k T_k^T (int N0 v'^T v' dx) T_k (n, N, N) with N0 from `rigid_axial_forces`."""
    motion = commanded_motion(scenario, t)
    r, n_e = scenario.robot, scenario.discretization.elements_per_link
    section = section_of(scenario.links)
    phi = mx.shear_flexibility(section, model.terms.shear)
    slopes, xs, weights = [], [], []
    for active, length in ((True, r.legs[0].link_lengths[0]), (False, r.legs[0].link_lengths[1])):
        Phi = next(lm for lm in model.links if lm.active == active).reduced.Phi
        Le = length / n_e
        rows = np.zeros((n_e * len(mx.XI), Phi.shape[0]))
        for e in range(n_e):
            rows[e * len(mx.XI):(e + 1) * len(mx.XI), lk.element_dofs(e)] = el.shape_v_dx(mx.XI, Le, phi)
        slopes.append(rows @ Phi)
        xs.append(np.concatenate([e * Le + mx.XI * Le for e in range(n_e)]))
        weights.append(np.tile(mx.W * Le, n_e))
    N_active, N_passive = rigid_axial_forces(scenario, model.terms, motion, xs[0], xs[1])
    n, N = len(t), model.size
    K = np.zeros((n, N, N))
    for lm, _, _, Tk in link_frames(model, motion, np.arange(n)):
        k = 0 if lm.active else 1
        N0 = (N_active if lm.active else N_passive)[:, lm.chain]
        G = np.einsum("p,np,pi,pj->nij", weights[k], N0, slopes[k], slopes[k])
        K[np.ix_(np.arange(n), lm.columns, lm.columns)] += Tk.transpose(0, 2, 1) @ G @ Tk
    return K
