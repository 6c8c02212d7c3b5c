"""The kinematic constraint conditions of the KED model: y_k = T_k(t) Q (docs/models.md).

Owns the link frames of the rigid motion (`rotation_transpose`, `frame_motion`) and the
transformation T_k(t) with its two time derivatives (`transformation`), which give each link's
coordinates y_k = [b_k; eta_k] from its columns of Q:
  motor:     active root u = v = th = 0 (clamped in the rotating frame, in the link basis);
  elbow:     [u, v]_a,tip = R_a^T d_B,  [u, v]_p,root = R_p^T d_B      (a pin: rotations free);
  pinned:    [u, v]_root = 0 (a slider, or a rigid active link's elbow, follows its prescribed
             motion; a pin); on a servo slider [u, v]_root = R^T d e (its deviation e along the
             rail d, a column of Q after z, `ked_method.servo`);
  platform:  [u, v]_p,tip = R_p^T ([dx, dy] + eps J (C_j - P))         (kinematic condition),
             the same at the tip of a pinned link;
  rigid passive link (an RRR leg's, on a flexible active link): its rigid length L,
             |L e_p + d_C - d_B| = L, ties the elbow to the platform joint d_C = [dx, dy] + eps J (C_j - P):
             e_p . d_B = e_p . d_C to first order (`elbow_on_rigid_link` gives the second-order
             offset), and with nu = n_p . d_B (a coordinate of Q)
                 d_B = e_p (e_p . d_C) + n_p nu,
             the rigid link's [u_r, v_r, u_t, v_t] = [e_p . d_C, nu, R_p^T d_C] and the active link's
             tip R_a^T d_B = W_0 (e_p . d_C) + W_1 nu, W = R_a^T R_p.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.errors import SolverError
from planar_robot.kinematics import perpendicular

from .layout import LinkModel, stack_chains

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion

J = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotation by +90 degrees: d/dphi R(phi) = R(phi) J


def transposed_rotation(a: np.ndarray) -> np.ndarray:
    """R(a)^T (n, 2, 2)."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)


def turned(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R x (n, 2) for 2 x 2 matrices R (n, 2, 2) and vectors x (n, 2), written out (an einsum over
    so short an axis costs three times as much; from 0.0 as the einsum sums, so the same bits)."""
    return np.stack([0.0 + R[:, 0, 0] * x[:, 0] + R[:, 0, 1] * x[:, 1],
                     0.0 + R[:, 1, 0] * x[:, 0] + R[:, 1, 1] * x[:, 1]], -1)


def rotation_transpose(a: np.ndarray, w: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, ...]:
    """R(a)^T and its first and second time derivatives, each (n, 2, 2)."""
    Rt = transposed_rotation(a)
    RtJ = np.stack([Rt[..., 1], -Rt[..., 0]], -1)   # Rt @ J written out (the stacked matmul costs ten times as much)
    Rt_d = -w[:, None, None] * RtJ
    Rt_dd = -e[:, None, None] * RtJ - (w**2)[:, None, None] * Rt
    return Rt, Rt_d, Rt_dd


def frame_motion(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray, gravity: np.ndarray
                 ) -> tuple[np.ndarray, ...]:
    """Angle, w, e and origin acceleration in the link frame (ax, ay) of links of one type,
    each stacked chain after chain ((k n,))."""
    chains = [lm.chain for lm in links]
    if links[0].active:
        a, w, e = (stack_chains(x[idx], chains) for x in (motion.theta, motion.theta_d, motion.theta_dd))
        O_dd = np.zeros((len(a), 2))
    else:
        a, w, e = (stack_chains(x[idx], chains) for x in (motion.beta, motion.beta_d, motion.beta_dd))
        O_dd = stack_chains(motion.elbow_dd[idx], chains)
    acc = turned(transposed_rotation(a), O_dd - gravity)   # its rates are not needed here
    return a, w, e, acc[:, 0], acc[:, 1]


def transformation(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray, a: np.ndarray, w: np.ndarray,
                   e: np.ndarray) -> tuple[np.ndarray, ...]:
    """T_k, T_k', T_k'' (k n, r, c) of links of one kind: their coordinates [b; eta] from their
    columns of Q ([eta, d_B] active, [d_B, eta, z] passive, [eta, z] pinned, [eta, nu, z]
    active_on_rigid, [nu, z] rigid, [z] rigid_pinned)."""
    lm = links[0]
    if lm.kind in ("active_on_rigid", "rigid"):
        return rigid_leg_transformation(links, motion, idx, rotation_transpose(a, w, e))
    n, r, c = len(a), lm.reduced.size, len(lm.columns)
    nb = lm.n_boundary
    n_eta = r - nb
    eta = 2 if lm.kind == "passive" else 0   # where eta and d_B sit in the columns
    elbow = {"active": n_eta, "passive": 0, "pinned": None, "rigid_pinned": None}[lm.kind]
    platform = eta + n_eta                   # where z starts (passive and pinned links)
    T, Td, Tdd = (np.zeros((n, r, c)) for _ in range(3))
    T[:, nb:, eta:eta + n_eta] = np.eye(n_eta)
    Rt = rotation_transpose(a, w, e)
    if elbow is not None:
        for X, R in zip((T, Td, Tdd), Rt):  # elbow translation d_B
            X[:, 0:2, elbow:elbow + 2] = R
    if not lm.active:  # platform joint: [dx, dy] + eps J (C_j - P)
        chains = [lm.chain for lm in links]
        arm, arm_d, arm_dd = (stack_chains(v[idx] - p[idx, None, :2], chains) for v, p in (
            (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd)))
        Ja, Ja_d, Ja_dd = perpendicular(arm), perpendicular(arm_d), perpendicular(arm_dd)
        lever = (turned(Rt[0], Ja), turned(Rt[1], Ja) + turned(Rt[0], Ja_d),
                 turned(Rt[2], Ja) + 2 * turned(Rt[1], Ja_d) + turned(Rt[0], Ja_dd))
        for X, R, h in zip((T, Td, Tdd), Rt, lever):
            X[:, 2:4, platform:platform + 2] = R   # z = (dx, dy, eps) follows eta
            X[:, 2:4, platform + 2] = h
    if lm.kind == "pinned" and c == platform + 4:  # a servo slider's e after z: the root moves by d e
        rail = stack_chains(motion.theta[idx], [lm.chain for lm in links])   # a PRR leg's rail angle
        d = np.stack([np.cos(rail), np.sin(rail)], axis=-1)
        for X, R in zip((T, Td, Tdd), Rt):
            X[:, 0:2, platform + 3] = turned(R, d)
    return T, Td, Tdd


def platform_map(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray, Rt: tuple[np.ndarray, ...]
                 ) -> tuple[np.ndarray, ...]:
    """P = R^T [I | J (C_j - P)] (k n, 2, 3) and its two time derivatives: R^T d_C from z, for
    the frames R (R^T and its rates in Rt) and the platform joints of the links' legs."""
    chains = [lm.chain for lm in links]
    arm = [stack_chains(v[idx] - p[idx, None, :2], chains) for v, p in (
        (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd))]
    Ja = [perpendicular(x) for x in arm]
    lever = (turned(Rt[0], Ja[0]), turned(Rt[1], Ja[0]) + turned(Rt[0], Ja[1]),
             turned(Rt[2], Ja[0]) + 2 * turned(Rt[1], Ja[1]) + turned(Rt[0], Ja[2]))
    return tuple(np.concatenate([R, h[:, :, None]], axis=2) for R, h in zip(Rt, lever))


def rigid_link_frames(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray) -> tuple[np.ndarray, ...]:
    """R_p^T and its two rates (k n, 2, 2): the frames of the rigid passive links of the links' legs."""
    chains = [lm.chain for lm in links]
    return rotation_transpose(*(stack_chains(x[idx], chains) for x in (motion.beta, motion.beta_d, motion.beta_dd)))


def elbow_map(Rt_a: tuple[np.ndarray, ...], Rt_p: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """W = R_a^T R_p (k n, 2, 2) and its two rates: an elbow translation given in the rigid link's
    frame, seen in the active link's."""
    R_p = [x.transpose(0, 2, 1) for x in Rt_p]
    return (Rt_a[0] @ R_p[0], Rt_a[1] @ R_p[0] + Rt_a[0] @ R_p[1],
            Rt_a[2] @ R_p[0] + 2 * Rt_a[1] @ R_p[1] + Rt_a[0] @ R_p[2])


def rigid_leg_transformation(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray,
                             Rt_own: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """T, T', T'' of the links of RRR legs with a rigid passive link (module docstring): the rigid
    link's [u_r, v_r, u_t, v_t] from [nu, z], the active link's [tip; eta] from [eta, nu, z]."""
    lm = links[0]
    n, r, c = len(Rt_own[0]), lm.reduced.size, len(lm.columns)
    Rt_p = Rt_own if lm.kind == "rigid" else rigid_link_frames(links, motion, idx)
    P = platform_map(links, motion, idx, Rt_p)          # R_p^T d_C = P z
    T = [np.zeros((n, r, c)) for _ in range(3)]
    if lm.kind == "rigid":  # columns [nu, z]
        T[0][:, 1, 0] = 1.0
        for X, Pk in zip(T, P):
            X[:, 0, 1:] = Pk[:, 0]
            X[:, 2:4, 1:] = Pk
        return tuple(T)
    # active_on_rigid, columns [eta, nu, z]: tip = W_0 (P_0 z) + W_1 nu
    n_eta = r - 2
    T[0][:, 2:, :n_eta] = np.eye(n_eta)
    W = elbow_map(Rt_own, Rt_p)
    outer = lambda u, v: u[:, :, None] * v[:, None, :]  # noqa: E731
    tip_z = (outer(W[0][:, :, 0], P[0][:, 0]),
             outer(W[1][:, :, 0], P[0][:, 0]) + outer(W[0][:, :, 0], P[1][:, 0]),
             outer(W[2][:, :, 0], P[0][:, 0]) + 2 * outer(W[1][:, :, 0], P[1][:, 0])
             + outer(W[0][:, :, 0], P[2][:, 0]))
    for X, Wk, Zk in zip(T, W, tip_z):
        X[:, :2, n_eta] = Wk[:, :, 1]
        X[:, :2, n_eta + 1:] = Zk
    return tuple(T)


# --- rigid links from a point of prescribed motion: constraints on the platform's z -------------

def constrained_links(model) -> list[LinkModel]:
    """The rigid_pinned links of the model (a PRR leg's rigid link, the rigid passive link of an
    all-rigid RRR leg), leg by leg: each is one constraint row on z."""
    return [lm for lm in model.links if lm.kind == "rigid_pinned"]


def constraint_rows(model, motion: RigidMotion, idx: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """(G, G', G'') and (S, S', S''), each (n, m, 3): per constrained leg the rows of its rigid link's
    tip translations on z, u_t = G z (along the link: e^T [I | J (C_j - P)]) and v_t = S z (across it,
    n^T [I | J (C_j - P)]), with their time derivatives."""
    n = len(idx)
    G = [np.zeros((n, 0, 3)) for _ in range(3)]
    S = [np.zeros((n, 0, 3)) for _ in range(3)]
    for lm in constrained_links(model):
        a, w, e, _, _ = frame_motion([lm], motion, idx, model.gravity)
        T = transformation([lm], motion, idx, a, w, e)
        G = [np.concatenate([X, Tk[:, None, 2, :]], axis=1) for X, Tk in zip(G, T)]
        S = [np.concatenate([X, Tk[:, None, 3, :]], axis=1) for X, Tk in zip(S, T)]
    return tuple(G), tuple(S)


def dependent_columns(model, motion: RigidMotion) -> np.ndarray:
    """The components of z (0 dx, 1 dy, 2 eps) that the constraints G z = g give, one per constrained
    leg (none without rigid_pinned links): of the subsets of that size, the one whose block G_D of
    the rows (the rotation scaled by the platform's circumradius, each row normalised) stays best
    conditioned along the motion (largest smallest |det|). SolverError when the constraints are
    dependent somewhere along it (two rigid links in line with one platform motion)."""
    m = len(constrained_links(model))
    if m == 0:
        return np.zeros(0, np.int64)
    (G, _, _), _ = constraint_rows(model, motion, np.arange(len(motion.t)))
    radius = np.linalg.norm(motion.vertex[0] - motion.pose[0, None, :2], axis=1).max()
    Gs = G * np.array([1.0, 1.0, 1.0 / radius])
    Gs = Gs / np.linalg.norm(Gs, axis=2, keepdims=True)
    best, score = None, -1.0
    for D in combinations(range(3), m):
        s = np.abs(np.linalg.det(Gs[:, :, list(D)])).min()
        if s > score:
            best, score = D, s
    if score < 1e-6:
        raise SolverError("KED: the rigid links' constraints on the platform are singular along the motion "
                          f"(the best-conditioned determinant {score:.2g})", float(motion.t[0]))
    return np.array(best, np.int64)


@dataclass(frozen=True)
class NullSpace:
    """z = N(t) zeta + z_p(t) at the instants idx: the null space of the constraints G z = g (each
    (n, 3, 3), N and its two rates) in coordinate partitioning, zeta = z on the independent
    components I (N[I, I] = 1) and the dependent ones D given by the constraints
    (N[D, I] = -G_D^-1 G_I; N[:, D] = 0: a dependent column of Q carries no unknown); the rows G and
    rates (n, m, 3); D."""

    N: tuple[np.ndarray, ...]
    G: tuple[np.ndarray, ...]
    dependent: np.ndarray

    def particular(self, g: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """z_p and its two rates (n, 3) with G z_p = g (g (n, m) and rates), zero on I."""
        G, Gd, Gdd = self.G
        D = self.dependent
        GD = G[:, :, D]
        zp = [np.zeros(G.shape[0:1] + (3,)) for _ in range(3)]
        mv = lambda A, b: np.einsum("nij,nj->ni", A, b)  # noqa: E731
        zp[0][:, D] = np.linalg.solve(GD, g[0][..., None])[..., 0]
        zp[1][:, D] = np.linalg.solve(GD, (g[1] - mv(Gd, zp[0]))[..., None])[..., 0]
        zp[2][:, D] = np.linalg.solve(GD, (g[2] - 2 * mv(Gd, zp[1]) - mv(Gdd, zp[0]))[..., None])[..., 0]
        return tuple(zp)

    def multipliers(self, residual: np.ndarray) -> np.ndarray:
        """lambda (n, m) with G^T lambda = residual (n, 3) on the dependent components (the generalized
        constraint force on z; exact when N^T residual = 0, as the solution makes it)."""
        GD = self.G[0][:, :, self.dependent]
        return np.linalg.solve(GD.transpose(0, 2, 1), residual[:, self.dependent, None])[..., 0]


def null_space_map(model, motion: RigidMotion, idx: np.ndarray, dependent: np.ndarray) -> NullSpace:
    """`NullSpace` of the model's constraints at the instants idx (dependent: `dependent_columns`).
    With G N = 0 differentiated: G_D N'[D] = -G' N, G_D N''[D] = -(G'' N + 2 G' N')."""
    n = len(idx)
    (G, Gd, Gdd), _ = constraint_rows(model, motion, idx)
    D = np.asarray(dependent, np.int64)
    I = np.setdiff1d(np.arange(3), D)
    N = np.zeros((n, 3, 3))
    N[:, I, I] = 1.0
    Nd, Ndd = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
    if len(D):
        GD = G[:, :, D]
        N[:, D[:, None], I[None, :]] = -np.linalg.solve(GD, G[:, :, I])
        Nd[:, D, :] = -np.linalg.solve(GD, Gd @ N)
        Ndd[:, D, :] = -np.linalg.solve(GD, Gdd @ N + 2 * Gd @ Nd)
    return NullSpace((N, Nd, Ndd), (G, Gd, Gdd), D)


def reduce_system(model, pm: NullSpace, M: np.ndarray, C: np.ndarray, K: np.ndarray, f: np.ndarray
                  ) -> tuple[np.ndarray, ...]:
    """The system (n, Nq, Nq) and (n, Nq) in the coordinates Q_new of Q = B(t) Q_new, B the identity
    but N(t) on z: B^T M B, B^T (2 M B' + C B), B^T (M B'' + C B' + K B), B^T f (as each link's
    q = T Q). A dependent column of z carries a unit mass and no load (its Q_new stays zero; its z
    follows from the others, `expand`)."""
    z = model.z_columns
    N, Nd, Ndd = pm.N
    Mz, Cz, Kz = M[:, :, z], C[:, :, z], K[:, :, z]
    M, C, K, f = M.copy(), C.copy(), K.copy(), f.copy()
    M[:, :, z] = Mz @ N
    C[:, :, z] = Cz @ N + 2 * Mz @ Nd
    K[:, :, z] = Kz @ N + Cz @ Nd + Mz @ Ndd
    Nt = N.transpose(0, 2, 1)
    for X in (M, C, K):
        X[:, z, :] = Nt @ X[:, z, :]
    f[:, z] = np.einsum("nij,nj->ni", Nt, f[:, z])
    d = z[pm.dependent]
    M[:, d, d] = 1.0
    return M, C, K, f


def expand(model, pm: NullSpace, X: tuple[np.ndarray, ...], zp: tuple[np.ndarray, ...] | None = None
           ) -> tuple[np.ndarray, ...]:
    """(Q, Q', Q'') of the robot from those of Q_new (`reduce_system`) and the particular z_p:
    z = N zeta + z_p, z' = N zeta' + N' zeta + z_p', z'' = N zeta'' + 2 N' zeta' + N'' zeta + z_p''."""
    z = model.z_columns
    N, Nd, Ndd = pm.N
    mv = lambda A, b: np.einsum("nij,nj->ni", A, b)  # noqa: E731
    q, v, a = (x.copy() for x in X)
    zeta = [x[:, z] for x in X]
    q[:, z] = mv(N, zeta[0])
    v[:, z] = mv(N, zeta[1]) + mv(Nd, zeta[0])
    a[:, z] = mv(N, zeta[2]) + 2 * mv(Nd, zeta[1]) + mv(Ndd, zeta[0])
    if zp is not None:
        for x, p in zip((q, v, a), zp):
            x[:, z] += p
    return q, v, a
