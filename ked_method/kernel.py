"""The compiled per-step KED time loop: assembly, structured solve and Newmark update (numba).

Owns the time loop of `simulate_motion`. It integrates, from rest or a given state,

    sum_k T_k^T [ M_k y_k'' + C_k(t) y_k' + K_k(t) y_k - f_k(t) ] + platform terms = 0,
    y_k = T_k(t) Q,   y_k' = T_k Q' + T_k' Q,   y_k'' = T_k Q'' + 2 T_k' Q' + T_k'' Q,

link by link, with the moving-frame link matrices of `ked_method.moving_frame`
    C_k = beta K + alpha M + 2 w S                                    (damping, Coriolis)
    K_k = K - w^2 Mt + e S + sum_e N_left_e G_e + rho A ax G_a + rho A w^2 G_w   (centripetal,
          tangential, geometric stiffness)
    f_k = -(ax F_u + ay F_v - w^2 F_ux + e F_vx + e F_th)              (rigid inertia loads)
and the platform's diag(m, m, I) z'' = -diag(m, m, I) (P'' - g, phi''). Newmark (average
acceleration): Q* = Q + h Q' + h^2/4 Q'', Q'* = Q' + h/2 Q'', then
    [M_Q + h/2 C_Q + h^2/4 K_Q] Q''_{n+1} = f_Q - C_Q Q'* - K_Q Q*,
    Q_{n+1} = Q* + h^2/4 Q''_{n+1},  Q'_{n+1} = Q'* + h/2 Q''_{n+1}.

Structure used (no global matrix is ever formed): T_k is the identity on the link's interior
coordinates eta and a small block T_b (rotation R^T, and the platform lever R^T J (C_j - P)) on
its boundary translations; the effective matrix of a link is condensed onto its boundary columns
of Q (the elbow translation d_B, and z for a passive link); a chain is condensed onto z through
its elbow; the platform's 3 x 3 Schur complement is solved, then back-substitution. All scratch
arrays are allocated once; a step allocates nothing.

A second pass (the second-order model `ked2`) reuses each step's factorization for its own
right-hand side, given by `ked_method.second_order` (see `integrate`).
The plain numpy evaluation of the same equations is `robot.system_equations` with
`newmark.integrate`; the tests compare the two.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from . import numba_cache  # noqa: F401 (before any @njit: the cache folder keyed by the sources)

from .quadratic import quadratic_forcing

GAMMA, BETA = 0.5, 0.25
CHECK_EVERY = 50  # steps between the checks of the solution's range

# columns of the per-step frame array: angle a, w, e, ax, ay
A_, W_, E_, AX_, AY_ = 0, 1, 2, 3, 4


# --- small dense linear algebra, in place --------------------------------------------------

@njit(cache=True)
def lu_factor(A, n, piv):
    """LU with partial pivoting of A[:n, :n] in place; pivots in piv[:n]."""
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big, p = abs(A[i, k]), i
        piv[k] = p
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        d = A[k, k]
        for i in range(k + 1, n):
            A[i, k] /= d
            lik = A[i, k]
            for j in range(k + 1, n):
                A[i, j] -= lik * A[k, j]


@njit(cache=True)
def lu_solve(A, n, piv, b):
    """Solve with the factors of `lu_factor`, b[:n] in place."""
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@njit(cache=True)
def lu_solve_columns(A, n, piv, B, m, col):
    """Solve for the m columns of B[:n, :m] in place (col: scratch of length n)."""
    for c in range(m):
        for i in range(n):
            col[i] = B[i, c]
        lu_solve(A, n, piv, col)
        for i in range(n):
            B[i, c] = col[i]


# --- the link's frame: R^T, its rates, and T_b --------------------------------------------

@njit(cache=True)
def rotation_transpose(a, w, e, Rt, Rt_d, Rt_dd):
    """R(a)^T, (R^T)' = -w R^T J, (R^T)'' = -e R^T J - w^2 R^T (2 x 2 each)."""
    c, s = np.cos(a), np.sin(a)
    Rt[0, 0], Rt[0, 1], Rt[1, 0], Rt[1, 1] = c, s, -s, c
    # R^T J = [[s, -c], [c, s]]
    Rt_d[0, 0], Rt_d[0, 1], Rt_d[1, 0], Rt_d[1, 1] = -w * s, w * c, -w * c, -w * s
    w2 = w * w
    Rt_dd[0, 0] = -e * s - w2 * c
    Rt_dd[0, 1] = e * c - w2 * s
    Rt_dd[1, 0] = -e * c + w2 * s
    Rt_dd[1, 1] = -e * s - w2 * c


@njit(cache=True)
def boundary_transformation(active, a, w, e, arm, Tb, Tb_d, Tb_dd, R):
    """T_b, T_b', T_b'' of a link: rows = its boundary translations in the link frame, columns =
    its boundary columns of Q. Active: [u, v]_tip = R^T d_B. Passive: [u, v]_root = R^T d_B,
    [u, v]_tip = R^T ([dx, dy] + eps J (C_j - P)); arm = (C_j - P, its rate, its acceleration)."""
    Rt, Rt_d, Rt_dd = R[0], R[1], R[2]
    rotation_transpose(a, w, e, Rt, Rt_d, Rt_dd)
    Tb[:, :] = 0.0
    Tb_d[:, :] = 0.0
    Tb_dd[:, :] = 0.0
    for i in range(2):
        for j in range(2):
            Tb[i, j], Tb_d[i, j], Tb_dd[i, j] = Rt[i, j], Rt_d[i, j], Rt_dd[i, j]
    if active:
        return
    for i in range(2):
        for j in range(2):
            Tb[2 + i, 2 + j], Tb_d[2 + i, 2 + j], Tb_dd[2 + i, 2 + j] = Rt[i, j], Rt_d[i, j], Rt_dd[i, j]
    # lever h = R^T J arm and its rates, J arm = (-arm_y, arm_x)
    ja0, ja1 = -arm[1], arm[0]
    jd0, jd1 = -arm[3], arm[2]
    jdd0, jdd1 = -arm[5], arm[4]
    for i in range(2):
        Tb[2 + i, 4] = Rt[i, 0] * ja0 + Rt[i, 1] * ja1
        Tb_d[2 + i, 4] = Rt_d[i, 0] * ja0 + Rt_d[i, 1] * ja1 + Rt[i, 0] * jd0 + Rt[i, 1] * jd1
        Tb_dd[2 + i, 4] = (Rt_dd[i, 0] * ja0 + Rt_dd[i, 1] * ja1 + 2 * (Rt_d[i, 0] * jd0 + Rt_d[i, 1] * jd1)
                           + Rt[i, 0] * jdd0 + Rt[i, 1] * jdd1)


# --- the moving-frame link equations -------------------------------------------------------

@njit(cache=True)
def link_matrices(r, M, K, Mt, S, G, n_g, frame, N_left, rho_a, alpha, beta, switches, C_out, K_out):
    """C_k = beta K + alpha M + 2 w S and K_k = K - w^2 Mt + e S + sum_e N_e G_e + rho A ax G_a
    + rho A w^2 G_w (the moving-frame terms that `switches` keeps: coriolis, centripetal,
    tangential, geometric)."""
    w, e, ax = frame[W_], frame[E_], frame[AX_]
    cw = 2.0 * w if switches[0] else 0.0
    cc = -w * w if switches[1] else 0.0
    ct = e if switches[2] else 0.0
    for i in range(r):
        for j in range(r):
            C_out[i, j] = beta * K[i, j] + alpha * M[i, j] + cw * S[i, j]
            K_out[i, j] = K[i, j] + cc * Mt[i, j] + ct * S[i, j]
    if switches[3]:
        for g in range(n_g):
            if g < n_g - 2:
                c = N_left[g]
            elif g == n_g - 2:
                c = rho_a * ax
            else:
                c = rho_a * w * w
            for i in range(r):
                for j in range(r):
                    K_out[i, j] += c * G[g, i, j]


@njit(cache=True)
def inertia_load(r, F, frame, f_out):
    """f_k = -(ax F_u + ay F_v - w^2 F_ux + e F_vx + e F_th)."""
    w, e, ax, ay = frame[W_], frame[E_], frame[AX_], frame[AY_]
    for i in range(r):
        f_out[i] = -(ax * F[0, i] + ay * F[1, i] - w * w * F[2, i] + e * F[3, i] + e * F[4, i])


# --- the time loop ---------------------------------------------------------------------------

@njit(cache=True)
def link_state(r, nb, cb, Tb, Tb_d, Tb_dd, qb, qe, q, v, a, y, yd, ydd):
    """Link coordinates from Q: y = T Q, y' = T Q' + T' Q, y'' = T Q'' + 2 T' Q' + T'' Q."""
    for i in range(r):
        y[i], yd[i], ydd[i] = 0.0, 0.0, 0.0
    for i in range(nb):
        for j in range(cb):
            c = qb[j]
            y[i] += Tb[i, j] * q[c]
            yd[i] += Tb[i, j] * v[c] + Tb_d[i, j] * q[c]
            ydd[i] += Tb[i, j] * a[c] + 2.0 * Tb_d[i, j] * v[c] + Tb_dd[i, j] * q[c]
    for i in range(r - nb):
        c = qe[i]
        y[nb + i], yd[nb + i], ydd[nb + i] = q[c], v[c], a[c]


@njit(cache=True)
def link_residual(r, M, Ck, Kk, f, y, yd, ydd, res):
    """res = f - M y'' - C_k y' - K_k y."""
    for i in range(r):
        s = f[i]
        for j in range(r):
            s -= M[i, j] * ydd[j] + Ck[i, j] * yd[j] + Kk[i, j] * y[j]
        res[i] = s


@njit(cache=True)
def project(nb, cb, ne, Tb, res, rhs):
    """T^T res in the link's [boundary columns, interior] order."""
    for a in range(cb):
        s = 0.0
        for m in range(nb):
            s += Tb[m, a] * res[m]
        rhs[a] = s
    for i in range(ne):
        rhs[cb + i] = res[nb + i]


@njit(cache=True)
def integrate(h, n_steps, sizes, q_boundary, q_interior, M, K, Mt, S, G, F, rho_a, alpha, beta,
              switches, frames, N_left, arms, platform_mass, platform_load, x0, check_every,
              bound, second_order, quadratic):
    """Q, Q', Q'' (n_steps + 1, N) from x0 = (Q, Q', Q'') at step 0.

    Per link k (6: chain i's active link 2i, passive 2i+1): sizes[k] = (r, n_b, c_b) (reduced
    size, boundary translations, boundary columns of Q), q_boundary[k, :c_b] and
    q_interior[k, :r - n_b] its columns of Q; constant matrices M, K, Mt, S (k, r, r), G
    (k, n_e + 2, r, r), loads F (k, 5, r); per step frames (n, k, 5) = (a, w, e, ax, ay),
    N_left (n, k, n_e), arms (n, k, 6) = (C_j - P, rate, acceleration). Platform: its mass
    diagonal and load -m (P'' - g, phi'') per step.
    second_order: also integrate the second pass L(t) Q2 = f2(Q1, Q1', Q1'') with each step's
    factorization; `quadratic` holds the constant arrays of its forcing (`second_order`
    module). Returns X1, X2 (3, n_steps + 1, N) (X2 zero without the second pass) and the last
    step checked good: the solution (Q1 + Q2) is checked every `check_every` steps against bound
    (|Q_c| <= bound[c], finite); the loop stops at the first failure."""
    N = x0.shape[1]
    n_links = sizes.shape[0]
    r_max = M.shape[1]
    n_g = G.shape[1]
    X = np.zeros((3, n_steps + 1, N))
    X2 = np.zeros((3, n_steps + 1 if second_order else 1, N))  # the second pass, if any
    for c in range(N):
        X[0, 0, c], X[1, 0, c], X[2, 0, c] = x0[0, c], x0[1, c], x0[2, c]
    gq, gv = BETA * h * h, GAMMA * h
    # scratch
    Ck = np.zeros((n_links, r_max, r_max))
    Kk = np.zeros((n_links, r_max, r_max))
    Sk = np.zeros((r_max, r_max))
    fk = np.zeros(r_max)
    R = np.zeros((3, 2, 2))
    Tb = np.zeros((n_links, 4, 5))
    Tb_d = np.zeros((n_links, 4, 5))
    Tb_dd = np.zeros((n_links, 4, 5))
    E = np.zeros((r_max, 5))
    See = np.zeros((n_links, r_max, r_max))   # LU of the interior block, per link
    piv = np.zeros((n_links, r_max), dtype=np.int64)
    Xe = np.zeros((n_links, r_max, 5))        # See^-1 S_eb
    Sbe = np.zeros((n_links, 5, r_max))
    Sc = np.zeros((n_links, 5, 5))            # condensed on the boundary columns
    rhs = np.zeros((n_links, r_max + 5))      # [boundary columns, interior] of each link
    y = np.zeros(r_max)
    yd = np.zeros(r_max)
    ydd = np.zeros(r_max)
    res = np.zeros(r_max)
    f2 = np.zeros(r_max)
    qs = np.zeros(N)
    vs = np.zeros(N)
    zero = np.zeros(N)
    acc = np.zeros(N)
    D = np.zeros((3, 2, 2))                   # elbow blocks, inverted
    Y = np.zeros((3, 2, 3))
    Czd = np.zeros((3, 3, 2))
    schur = np.zeros((3, 3))
    zpiv = np.zeros(3, dtype=np.int64)
    rz = np.zeros(3)
    rd = np.zeros((3, 2))
    last_good = 0
    for n in range(n_steps):
        i1 = n + 1
        for c in range(N):  # predictor
            qs[c] = X[0, n, c] + h * X[1, n, c] + (0.5 - BETA) * h * h * X[2, n, c]
            vs[c] = X[1, n, c] + (1.0 - GAMMA) * h * X[2, n, c]
        for k in range(n_links):
            r, nb, cb = sizes[k, 0], sizes[k, 1], sizes[k, 2]
            ne = r - nb
            frame = frames[i1, k]
            boundary_transformation(nb == 2, frame[A_], frame[W_], frame[E_], arms[i1, k],
                                    Tb[k], Tb_d[k], Tb_dd[k], R)
            link_matrices(r, M[k], K[k], Mt[k], S[k], G[k], n_g, frame, N_left[i1, k], rho_a, alpha,
                          beta, switches, Ck[k], Kk[k])
            inertia_load(r, F[k], frame, fk)
            for i in range(r):
                for j in range(r):
                    Sk[i, j] = M[k, i, j] + gv * Ck[k, i, j] + gq * Kk[k, i, j]
            # the predictor's residual f - M y'' - C y' - K y, with y'' = 2 T' Q'* + T'' Q*
            link_state(r, nb, cb, Tb[k], Tb_d[k], Tb_dd[k], q_boundary[k], q_interior[k], qs, vs, zero,
                       y, yd, ydd)
            link_residual(r, M[k], Ck[k], Kk[k], fk, y, yd, ydd, res)
            project(nb, cb, ne, Tb[k], res, rhs[k])
            # E = S_k T_b + M (2 gv T_b' + gq T_b'') + gq C_k T_b'  on the boundary columns
            for i in range(r):
                for j in range(cb):
                    s = 0.0
                    for m in range(nb):
                        s += (Sk[i, m] * Tb[k, m, j]
                              + M[k, i, m] * (2.0 * gv * Tb_d[k, m, j] + gq * Tb_dd[k, m, j])
                              + gq * Ck[k, i, m] * Tb_d[k, m, j])
                    E[i, j] = s
            # effective matrix in Q: [[T_b^T E_b, T_b^T S_be], [E_e, S_ee]]
            for a in range(cb):
                for b in range(cb):
                    s = 0.0
                    for m in range(nb):
                        s += Tb[k, m, a] * E[m, b]
                    Sc[k, a, b] = s
                for j in range(ne):
                    s = 0.0
                    for m in range(nb):
                        s += Tb[k, m, a] * Sk[m, nb + j]
                    Sbe[k, a, j] = s
            for i in range(ne):
                for j in range(ne):
                    See[k, i, j] = Sk[nb + i, nb + j]
                for b in range(cb):
                    Xe[k, i, b] = E[nb + i, b]
            # condense the interior: Sc -= S_be S_ee^-1 S_eb
            lu_factor(See[k], ne, piv[k])
            lu_solve_columns(See[k], ne, piv[k], Xe[k], cb, y)
            for a in range(cb):
                for b in range(cb):
                    s = 0.0
                    for j in range(ne):
                        s += Sbe[k, a, j] * Xe[k, j, b]
                    Sc[k, a, b] -= s
        # chains: elbow d_B (the active link's 2 columns, the passive link's first 2) onto z
        for a in range(3):
            for b in range(3):
                schur[a, b] = 0.0
            schur[a, a] = platform_mass[a]
        for ch in range(3):
            ka, kp = 2 * ch, 2 * ch + 1
            d00 = Sc[ka, 0, 0] + Sc[kp, 0, 0]
            d01 = Sc[ka, 0, 1] + Sc[kp, 0, 1]
            d10 = Sc[ka, 1, 0] + Sc[kp, 1, 0]
            d11 = Sc[ka, 1, 1] + Sc[kp, 1, 1]
            det = d00 * d11 - d01 * d10
            D[ch, 0, 0], D[ch, 0, 1], D[ch, 1, 0], D[ch, 1, 1] = d11 / det, -d01 / det, -d10 / det, d00 / det
            for a in range(2):
                for b in range(3):
                    Y[ch, a, b] = D[ch, a, 0] * Sc[kp, 0, 2 + b] + D[ch, a, 1] * Sc[kp, 1, 2 + b]
            for a in range(3):
                for b in range(2):
                    Czd[ch, a, b] = Sc[kp, 2 + a, b]
                for b in range(3):
                    schur[a, b] += Sc[kp, 2 + a, 2 + b] - Czd[ch, a, 0] * Y[ch, 0, b] - Czd[ch, a, 1] * Y[ch, 1, b]
        lu_factor(schur, 3, zpiv)
        for c in range(3):
            rz[c] = platform_load[i1, c]
        solve_step(sizes, q_boundary, q_interior, See, piv, Xe, Sbe, D, Y, Czd, schur, zpiv, rhs, rz, rd, acc)
        for c in range(N):
            X[2, i1, c] = acc[c]
            X[0, i1, c] = qs[c] + gq * acc[c]
            X[1, i1, c] = vs[c] + gv * acc[c]
        if second_order:
            # second pass: forcing of the quadratic terms of the first-order solution at t_{n+1}
            for c in range(N):
                qs[c] = X2[0, n, c] + h * X2[1, n, c] + (0.5 - BETA) * h * h * X2[2, n, c]
                vs[c] = X2[1, n, c] + (1.0 - GAMMA) * h * X2[2, n, c]
            for c in range(3):
                rz[c] = 0.0
            for k in range(n_links):
                r, nb, cb = sizes[k, 0], sizes[k, 1], sizes[k, 2]
                link_state(r, nb, cb, Tb[k], Tb_d[k], Tb_dd[k], q_boundary[k], q_interior[k],
                           X[0, i1], X[1, i1], X[2, i1], y, yd, ydd)
                inertia_load(r, F[k], frames[i1, k], fk)
                link_residual(r, M[k], Ck[k], Kk[k], fk, y, yd, ydd, res)   # -r1: the joint forces
                quadratic_forcing(k, r, nb, quadratic, frames[i1, k], N_left[i1, k], arms[i1, k],
                                  switches[3], beta, M[k], Ck[k], Kk[k], Tb[k], Tb_d[k], Tb_dd[k],
                                  X[0, i1], X[1, i1], X[2, i1], q_boundary[k], y, yd, res, f2, rz)
                link_state(r, nb, cb, Tb[k], Tb_d[k], Tb_dd[k], q_boundary[k], q_interior[k], qs, vs, zero,
                           y, yd, ydd)
                link_residual(r, M[k], Ck[k], Kk[k], f2, y, yd, ydd, res)
                project(nb, cb, r - nb, Tb[k], res, rhs[k])
            solve_step(sizes, q_boundary, q_interior, See, piv, Xe, Sbe, D, Y, Czd, schur, zpiv, rhs, rz, rd, acc)
            for c in range(N):
                X2[2, i1, c] = acc[c]
                X2[0, i1, c] = qs[c] + gq * acc[c]
                X2[1, i1, c] = vs[c] + gv * acc[c]
        if i1 % check_every == 0 or i1 == n_steps:
            if not within(X[0, i1], X2[0, i1 if second_order else 0], bound):
                return X, X2, last_good
            last_good = i1
    return X, X2, n_steps


@njit(cache=True)
def within(q1, q2, bound):
    """|q1 + q2| <= bound everywhere, and finite (a NaN fails the comparison)."""
    for c in range(len(bound)):
        if not (abs(q1[c] + q2[c]) <= bound[c]):
            return False
    return True


@njit(cache=True)
def solve_step(sizes, q_boundary, q_interior, See, piv, Xe, Sbe, D, Y, Czd, schur, zpiv, rhs, rz, rd, acc):
    """Q'' of one step from the step's factorization and right-hand sides (rhs per link in
    [boundary columns, interior] order, rz the platform's own load); rhs is overwritten."""
    n_links = sizes.shape[0]
    for k in range(n_links):
        r, nb, cb = sizes[k, 0], sizes[k, 1], sizes[k, 2]
        ne = r - nb
        lu_solve(See[k], ne, piv[k], rhs[k, cb:cb + ne])   # x_e = S_ee^-1 r_e
        for a in range(cb):
            s = 0.0
            for j in range(ne):
                s += Sbe[k, a, j] * rhs[k, cb + j]
            rhs[k, a] -= s                                   # r_b - S_be x_e
    for ch in range(3):
        ka, kp = 2 * ch, 2 * ch + 1
        r0 = rhs[ka, 0] + rhs[kp, 0]
        r1 = rhs[ka, 1] + rhs[kp, 1]
        rd[ch, 0] = D[ch, 0, 0] * r0 + D[ch, 0, 1] * r1
        rd[ch, 1] = D[ch, 1, 0] * r0 + D[ch, 1, 1] * r1
        for a in range(3):
            rz[a] += rhs[kp, 2 + a] - Czd[ch, a, 0] * rd[ch, 0] - Czd[ch, a, 1] * rd[ch, 1]
    lu_solve(schur, 3, zpiv, rz)
    for ch in range(3):
        ka, kp = 2 * ch, 2 * ch + 1
        for a in range(2):
            ad = rd[ch, a] - Y[ch, a, 0] * rz[0] - Y[ch, a, 1] * rz[1] - Y[ch, a, 2] * rz[2]
            acc[q_boundary[ka, a]] = ad
            acc[q_boundary[kp, a]] = ad
    for a in range(3):
        acc[q_boundary[1, 2 + a]] = rz[a]
    for k in range(n_links):
        r, nb, cb = sizes[k, 0], sizes[k, 1], sizes[k, 2]
        for i in range(r - nb):
            s = rhs[k, cb + i]
            for b in range(cb):
                s -= Xe[k, i, b] * acc[q_boundary[k, b]]
            acc[q_interior[k, i]] = s


@njit(cache=True)
def driving_moments(sizes, q_boundary, q_interior, frames, root_row, EI, beta, X, tau):
    """tau_i = -EI (k + beta k') at the root of active link i (the motor's moment is the opposite
    of the one the link exerts on it), k = row . y with y = T Q, y' = T Q' + T' Q; tau (n, 3)."""
    R = np.zeros((3, 2, 2))
    n = X.shape[1]
    for ch in range(3):
        k = 2 * ch
        r, nb = sizes[k, 0], sizes[k, 1]
        for i in range(n):
            fr = frames[i, k]
            rotation_transpose(fr[A_], fr[W_], fr[E_], R[0], R[1], R[2])
            curv, curv_d = 0.0, 0.0
            for a in range(2):
                for b in range(2):
                    qb, vb = X[0, i, q_boundary[k, b]], X[1, i, q_boundary[k, b]]
                    curv += root_row[k, a] * R[0, a, b] * qb
                    curv_d += root_row[k, a] * (R[0, a, b] * vb + R[1, a, b] * qb)
            for j in range(r - nb):
                curv += root_row[k, nb + j] * X[0, i, q_interior[k, j]]
                curv_d += root_row[k, nb + j] * X[1, i, q_interior[k, j]]
            tau[i, ch] = 0.0 - EI * (curv + beta * curv_d)  # (no -0.0 at rest)


# --- inputs of the kernel from the robot model and the rigid motion (plain numpy) -----------

@lru_cache(maxsize=16)
def link_constants(model) -> dict[str, np.ndarray]:
    """The constant per-link arrays of `integrate`, padded to the largest reduced link (cached per
    model: a built model is immutable and itself cached)."""
    links = model.links
    r_max = max(lm.reduced.size for lm in links)
    n_g = links[0].reduced.geometric.shape[0]
    n_links = len(links)
    out = {
        "sizes": np.zeros((n_links, 3), np.int64),
        "q_boundary": np.zeros((n_links, 5), np.int64),
        "q_interior": np.zeros((n_links, r_max), np.int64),
        "M": np.zeros((n_links, r_max, r_max)), "K": np.zeros((n_links, r_max, r_max)),
        "Mt": np.zeros((n_links, r_max, r_max)), "S": np.zeros((n_links, r_max, r_max)),
        "G": np.zeros((n_links, n_g, r_max, r_max)), "F": np.zeros((n_links, 5, r_max)),
        "root_row": np.zeros((n_links, r_max)),  # k at the root of an active link from its y
    }
    for k, lm in enumerate(links):
        rl, r = lm.reduced, lm.reduced.size
        qb, qe = lm.boundary_columns, lm.interior_columns
        out["sizes"][k] = (r, lm.n_boundary, len(qb))
        out["q_boundary"][k, :len(qb)] = qb
        out["q_interior"][k, :len(qe)] = qe
        if lm.active:
            out["root_row"][k, :r] = model.root_curvature[lm.chain]
        for name in ("M", "K", "Mt", "S"):
            out[name][k, :r, :r] = getattr(rl, name)
        out["G"][k, :, :r, :r] = rl.geometric
        for j, name in enumerate(("u", "v", "ux", "vx", "th")):
            out["F"][k, j, :r] = rl.loads[name]
    return out


def frame_inputs(model, motion, frames_by_group: list[tuple], N_left: list[np.ndarray | None]
                 ) -> dict[str, np.ndarray]:
    """Per step and link: the frame (a, w, e, ax, ay) (from `robot.frame_motion` of each link
    group), N_left per element (zero without the geometric stiffness) and the platform arm
    C_j - P with its rates; the platform load."""
    from .robot import link_groups

    n = len(motion.t)
    n_links = len(model.links)
    n_e = model.links[0].reduced.geometric.shape[0] - 2
    frames = np.zeros((n, n_links, 5))
    N = np.zeros((n, n_links, n_e))
    arms = np.zeros((n, n_links, 6))
    for g, (group, (a, w, e, ax, ay)) in enumerate(zip(link_groups(model), frames_by_group)):
        for j, lm in enumerate(group):
            k = model.links.index(lm)
            part = slice(j * n, (j + 1) * n)
            frames[:, k] = np.column_stack([a[part], w[part], e[part], ax[part], ay[part]])
            if N_left[g] is not None:
                N[:, k] = N_left[g][part]
            if not lm.active:
                i = lm.chain
                arms[:, k] = np.column_stack([motion.vertex[:, i] - motion.pose[:, :2],
                                              motion.vertex_d[:, i] - motion.pose_d[:, :2],
                                              motion.vertex_dd[:, i] - motion.pose_dd[:, :2]])
    pose_dd = motion.pose_dd - np.array([*model.gravity, 0.0])
    return {"frames": frames, "N_left": N, "arms": arms, "platform_load": -model.platform_mass * pose_dd}


def run(model, motion, frames_by_group: list[tuple], h: float, N_left: list[np.ndarray | None],
        x0: np.ndarray, bound: np.ndarray, second_order: np.ndarray | None = None
        ) -> tuple[np.ndarray, np.ndarray, int]:
    """X = (Q, Q', Q'') along the rigid motion (uniform step h) from x0 (3, N): the first pass, plus
    the second when `second_order` gives the switches of its terms (`terms.SECOND_ORDER_TERMS`);
    the driving moments (n, 3) of X; and the last step checked good (len(t) - 1 when every step
    stayed finite and within `bound`). frames_by_group: `robot.frame_motion` of each link group."""
    from .quadratic import quadratic_constants

    c = link_constants(model)
    s = frame_inputs(model, motion, frames_by_group, N_left)
    terms = model.terms
    geometric = terms.geometric_stiffness and N_left[0] is not None
    switches = np.array([terms.coriolis, terms.centripetal, terms.tangential, geometric], dtype=np.bool_)
    rho_a = model.links[0].reduced.mass_per_length
    two = second_order is not None
    quad = quadratic_constants(model) + (np.asarray(second_order if two else np.zeros(4), np.bool_),)
    X1, X2, good = integrate(h, len(motion.t) - 1, c["sizes"], c["q_boundary"], c["q_interior"], c["M"],
                             c["K"], c["Mt"], c["S"], c["G"], c["F"], rho_a, model.alpha, model.beta,
                             switches, s["frames"], s["N_left"], s["arms"], model.platform_mass,
                             s["platform_load"], np.ascontiguousarray(x0, float), CHECK_EVERY,
                             np.asarray(bound, float), two, quad)
    X = X1 + X2 if two else X1
    tau = np.zeros((len(motion.t), 3))
    driving_moments(c["sizes"], c["q_boundary"], c["q_interior"], s["frames"], c["root_row"],
                    model.bending_stiffness, model.beta, X, tau)
    return X, tau, good


def warm_up() -> None:
    """Compile the kernel (or load it from numba's on-disk cache) with a short run of both
    passes, so that worker processes started afterwards only load it."""
    from planar3rrr import paper_case
    from planar3rrr.kinematics import commanded_motion

    from .robot import simulate_motion

    scenario = paper_case().with_values({"trajectory.duration": 0.01, "discretization.output_step": 1e-3,
                                         "discretization.time_step": 1e-3})
    simulate_motion(scenario, commanded_motion(scenario, scenario.integration_times()), order=2)
