"""The kinematic constraint conditions of the KED model: y_k = T_k(t) Q (SPEC section 7).

Owns the link frames of the rigid motion (`rotation_transpose`, `frame_motion`) and the
transformation T_k(t) with its two time derivatives (`transformation`), which give each link's
coordinates y_k = [b_k; eta_k] from its columns of Q:
  motor:     active root u = v = th = 0 (clamped in the rotating frame, in the link basis);
  elbow:     [u, v]_a,tip = R_a^T d_B,  [u, v]_p,root = R_p^T d_B      (a pin: rotations free);
  pinned:    [u, v]_root = 0 (a slider, or a rigid active link's elbow, follows its prescribed
             motion; a pin);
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

from typing import TYPE_CHECKING

import numpy as np

from .layout import LinkModel, stack_chains

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion

J = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotation by +90 degrees: d/dphi R(phi) = R(phi) J


def rotation_transpose(a: np.ndarray, w: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, ...]:
    """R(a)^T and its first and second time derivatives, each (n, 2, 2)."""
    c, s = np.cos(a), np.sin(a)
    Rt = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
    RtJ = Rt @ J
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
    Rt, _, _ = rotation_transpose(a, w, e)
    acc = np.einsum("nab,nb->na", Rt, O_dd - gravity)
    return a, w, e, acc[:, 0], acc[:, 1]


def transformation(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray, a: np.ndarray, w: np.ndarray,
                   e: np.ndarray) -> tuple[np.ndarray, ...]:
    """T_k, T_k', T_k'' (k n, r, c) of links of one kind: their coordinates [b; eta] from their
    columns of Q ([eta, d_B] active, [d_B, eta, z] passive, [eta, z] pinned, [eta, nu, z]
    active_on_rigid, [nu, z] rigid)."""
    lm = links[0]
    if lm.kind in ("active_on_rigid", "rigid"):
        return rigid_leg_transformation(links, motion, idx, rotation_transpose(a, w, e))
    n, r, c = len(a), lm.reduced.size, len(lm.columns)
    nb = lm.n_boundary
    n_eta = r - nb
    eta = 2 if lm.kind == "passive" else 0   # where eta and d_B sit in the columns
    elbow = {"active": n_eta, "passive": 0, "pinned": None}[lm.kind]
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
        Ja, Ja_d, Ja_dd = arm @ J.T, arm_d @ J.T, arm_dd @ J.T
        lever = (np.einsum("nab,nb->na", Rt[0], Ja),
                 np.einsum("nab,nb->na", Rt[1], Ja) + np.einsum("nab,nb->na", Rt[0], Ja_d),
                 np.einsum("nab,nb->na", Rt[2], Ja) + 2 * np.einsum("nab,nb->na", Rt[1], Ja_d)
                 + np.einsum("nab,nb->na", Rt[0], Ja_dd))
        for X, R, h in zip((T, Td, Tdd), Rt, lever):
            X[:, 2:4, platform:platform + 2] = R   # z = (dx, dy, eps) follows eta
            X[:, 2:4, platform + 2] = h
    return T, Td, Tdd


def platform_map(links: list[LinkModel], motion: RigidMotion, idx: np.ndarray, Rt: tuple[np.ndarray, ...]
                 ) -> tuple[np.ndarray, ...]:
    """P = R^T [I | J (C_j - P)] (k n, 2, 3) and its two time derivatives: R^T d_C from z, for
    the frames R (R^T and its rates in Rt) and the platform joints of the links' legs."""
    chains = [lm.chain for lm in links]
    arm = [stack_chains(v[idx] - p[idx, None, :2], chains) for v, p in (
        (motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d), (motion.vertex_dd, motion.pose_dd))]
    Ja = [x @ J.T for x in arm]
    mv = lambda A, b: np.einsum("nab,nb->na", A, b)  # noqa: E731
    lever = (mv(Rt[0], Ja[0]), mv(Rt[1], Ja[0]) + mv(Rt[0], Ja[1]),
             mv(Rt[2], Ja[0]) + 2 * mv(Rt[1], Ja[1]) + mv(Rt[0], Ja[2]))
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
