# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled KED time loop (Cython, built ahead of time at install): from the rigid motion and
the constant link data alone, per step the link frames, the moving-frame link matrices, the
structured solve and the Newmark update, for both passes of `ked2`.

It integrates, from rest or a given state,

    sum_k T_k^T [ M_k y_k'' + C_k(t) y_k' + K_k(t) y_k - f_k(t) ] + platform terms = 0,
    y_k = T_k(t) Q,   y_k' = T_k Q' + T_k' Q,   y_k'' = T_k Q'' + 2 T_k' Q' + T_k'' Q,

link by link, with the moving-frame link matrices of `ked_method.moving_frame`
    C_k = beta K + alpha M + 2 w S                                    (damping, Coriolis)
    K_k = K - w^2 Mt + e S + sum_e N_left_e G_e + rho A ax G_a + rho A w^2 G_w   (centripetal,
          tangential, geometric stiffness)
    f_k = -(ax F_u + ay F_v - w^2 F_ux + e F_vx + e F_th)              (rigid inertia loads)
and the platform's diag(m, m, I) z'' = -diag(m, m, I) (P'' - g, phi''). The frame of link k at a
step is its angle a and rates w, e and the acceleration of its origin in its own axes
(ax, ay) = R(a)^T (O'' - g); the rigid motion's axial force at the left node x0 of each element is
    N0(x0) = F_tip . e1 - m_tip (ax - w^2 L) - rho A [ax (L - x0) - w^2 (L^2 - x0^2) / 2]
(F_tip: the force on the link at its tip joint, from the rigid inverse dynamics). N0 is affine in
(F_tip . e1, ax, w^2), so the geometric stiffness sum_e N_left_e G_e + rho A ax G_a + rho A w^2 G_w
is (F_tip . e1) G_F + ax G_ax + w^2 G_w2 with three constant matrices (`ked_method.kernel`
combines them once per model); N0 itself is evaluated per element only for the second pass. Newmark
(average acceleration): Q* = Q + h Q' + h^2/4 Q'', Q'* = Q' + h/2 Q'', then
    [M_Q + h/2 C_Q + h^2/4 K_Q] Q''_{n+1} = f_Q - C_Q Q'* - K_Q Q*,
    Q_{n+1} = Q* + h^2/4 Q''_{n+1},  Q'_{n+1} = Q'* + h/2 Q''_{n+1}.

Structure used (no global matrix is ever formed): T_k is the identity on the link's interior
coordinates eta and a small block T_b (rotation R^T, and the platform lever R^T J (C_j - P)) on
its boundary translations; the effective matrix of a link is condensed onto its boundary columns
of Q (the elbow translation d_B, and z for a passive link; nu and z for both links of a leg whose
passive link is rigid, `ked_method.constraints`); a chain is condensed onto z through its elbow
(d_B's 2 x 2 block, or nu's 1 x 1 on a rigid passive link); the platform's 3 x 3 Schur complement
is solved, then back-substitution. A robot with rigid links from points of prescribed motion to the
platform (RIGID_PINNED) is integrated on the null space of their constraints on z, z = N(t) zeta + z_p
(`null_space`: coordinate partitioning, the dependent components of z written from the others after
each step, `fill_dependent`): each link's T_b on z is composed with N and its rates
(`compose_platform`, the T_b as built kept beside it), the platform's mass with N (`platform_schur`,
`platform_rhs`); the second pass adds the particular z_p of the constraints' second-order part and
their multipliers' forces (`constraint_offsets`, `constraint_link`, `constraint_forcing`). Scratch
arrays are allocated once per run; a step allocates nothing. The products with T_b's exact zeros
(`boundary_pattern`: per boundary column its nonzero rows) are skipped, every sum kept in its order.

The second pass (`ked2`) reuses each step's factorization for its right-hand side, the quadratic
forcing of the first-order solution (`quadratic_forcing`, and on a leg with a rigid passive link
`rigid_leg_offset`, `rigid_leg_forcing` and `rigid_leg_curvature`, whose terms `ked_method.quadratic`
documents and `ked_method.second_order` evaluates in plain numpy for the tests).

Besides the loop, `richardson`: the Richardson extrapolation of a run at h and one at 2 h
(`ked_method.extrapolation`, whose numpy `reference_extrapolate` it reproduces bit for bit) in one
pass, without the large temporaries whose fresh pages cost most of its time in numpy.

Arrays are C-contiguous float64 (int64 for indices); a link's matrices are padded to the largest
link's size R, so link k's (r x r) block of M starts at M + k R R with leading dimension R.
This module imports nothing from the model code: it sees arrays only.
"""

import numpy as np

from libc.math cimport cos, sin, fabs

cdef extern from *:
    """
    #ifndef TIME_LOOP_SOURCE_DIGEST
    #define TIME_LOOP_SOURCE_DIGEST ""
    #endif
    """
    const char* TIME_LOOP_SOURCE_DIGEST

# SHA-256 of this file when it was compiled (setup.py): `ked_method.kernel` refuses a stale build
SOURCE_DIGEST = TIME_LOOP_SOURCE_DIGEST.decode()

cdef double GAMMA = 0.5
cdef double BETA = 0.25

# columns of the per-link frame: angle a, w, e, ax, ay
DEF A_ = 0
DEF W_ = 1
DEF E_ = 2
DEF AX_ = 3
DEF AY_ = 4

ctypedef long long idx_t


# --- small dense linear algebra, in place (leading dimension ld) ------------------------------

cdef inline void lu_factor(double* A, int n, int ld, idx_t* piv) noexcept nogil:
    """LU with partial pivoting of A[:n, :n] in place; pivots in piv[:n]."""
    cdef int k, i, j, p
    cdef double big, d, lik, tmp
    for k in range(n):
        p = k
        big = fabs(A[k * ld + k])
        for i in range(k + 1, n):
            if fabs(A[i * ld + k]) > big:
                big = fabs(A[i * ld + k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = A[k * ld + j]
                A[k * ld + j] = A[p * ld + j]
                A[p * ld + j] = tmp
        d = A[k * ld + k]
        for i in range(k + 1, n):
            A[i * ld + k] /= d
            lik = A[i * ld + k]
            for j in range(k + 1, n):
                A[i * ld + j] -= lik * A[k * ld + j]


cdef inline void lu_solve(const double* A, int n, int ld, const idx_t* piv, double* b) noexcept nogil:
    """Solve with the factors of `lu_factor`, b[:n] in place."""
    cdef int k, i, j, p
    cdef double s, tmp
    for k in range(n):
        p = <int>piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i * ld + j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i * ld + j] * b[j]
        b[i] = s / A[i * ld + i]


cdef inline void lu_solve_columns(const double* A, int n, int ld, const idx_t* piv, double* B, int ldb,
                                  int m) noexcept nogil:
    """`lu_solve` of the m columns of B[:n, :m] (row-major, leading dimension ldb) in place, each
    with the same operations as alone."""
    cdef int k, i, j, p, c
    cdef double tmp, d
    for k in range(n):
        p = <int>piv[k]
        if p != k:
            for c in range(m):
                tmp = B[k * ldb + c]
                B[k * ldb + c] = B[p * ldb + c]
                B[p * ldb + c] = tmp
    for i in range(n):
        for j in range(i):
            for c in range(m):
                B[i * ldb + c] -= A[i * ld + j] * B[j * ldb + c]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            for c in range(m):
                B[i * ldb + c] -= A[i * ld + j] * B[j * ldb + c]
        d = A[i * ld + i]
        for c in range(m):
            B[i * ldb + c] /= d


# --- the link's frame: R^T, its rates, T_b, N0 ----------------------------------------------

cdef inline void rotation_transpose(double a, double w, double e, double* Rt, double* Rt_d,
                                    double* Rt_dd) noexcept nogil:
    """R(a)^T, (R^T)' = -w R^T J, (R^T)'' = -e R^T J - w^2 R^T (2 x 2 each, row-major)."""
    cdef double c = cos(a), s = sin(a), w2 = w * w
    Rt[0] = c
    Rt[1] = s
    Rt[2] = -s
    Rt[3] = c
    # R^T J = [[s, -c], [c, s]]
    Rt_d[0] = -w * s
    Rt_d[1] = w * c
    Rt_d[2] = -w * c
    Rt_d[3] = -w * s
    Rt_dd[0] = -e * s - w2 * c
    Rt_dd[1] = e * c - w2 * s
    Rt_dd[2] = -e * c + w2 * s
    Rt_dd[3] = -e * s - w2 * c


cdef inline void link_frame(const double* angle, const double* origin_acc, const double* gravity,
                            double* fr, double* Rt, double* Rt_d, double* Rt_dd) noexcept nogil:
    """fr = (a, w, e, ax, ay) of a link from its angle and rates and its origin's acceleration
    (global), (ax, ay) = R^T (O'' - g); R^T and its rates."""
    fr[A_] = angle[0]
    fr[W_] = angle[1]
    fr[E_] = angle[2]
    rotation_transpose(angle[0], angle[1], angle[2], Rt, Rt_d, Rt_dd)
    cdef double gx = origin_acc[0] - gravity[0], gy = origin_acc[1] - gravity[1]
    fr[AX_] = Rt[0] * gx + Rt[1] * gy
    fr[AY_] = Rt[2] * gx + Rt[3] * gy


cdef inline void axial_force(const double* fr, double tip_axial, double length, double element_length,
                             int n_e, double rho_a, double m_tip, double* N_left) noexcept nogil:
    """N0 at the left node of each element: the tip joint's axial force F_tip . e1 plus the axial
    inertia load of the tip mass and of the rod beyond the node."""
    cdef double w2 = fr[W_] * fr[W_], ax = fr[AX_]
    cdef double N_tip = tip_axial - m_tip * (ax - w2 * length)
    cdef double x0
    cdef int j
    for j in range(n_e):
        x0 = j * element_length
        N_left[j] = N_tip - rho_a * (ax * (length - x0) - w2 * ((length * length - x0 * x0) / 2.0))


cdef enum:  # link kinds
    ACTIVE = 0    # root clamped to the motor, tip at the elbow d_B
    PASSIVE = 1   # root at the elbow d_B, tip at the platform joint
    PINNED = 2    # root pinned at a point of prescribed motion (a slider, a rigid active link's elbow), tip at C
    ACTIVE_ON_RIGID = 3   # an active link whose tip, the elbow d_B = e_p (e_p . d_C) + n_p nu, rides a rigid link
    RIGID = 4     # a rigid passive link, [u_r, v_r, u_t, v_t] = [e_p . d_C, nu, R_p^T d_C] on [nu, z]
    RIGID_PINNED = 5  # a rigid link from a point of prescribed motion to C: [0, 0, R^T d_C] on z, a
                      # constraint on z (u_t = G z = 0 to first order)


cdef inline int platform_column(int kind) noexcept nogil:
    """Where z = (dx, dy, eps) starts among a link's boundary columns (passive: after d_B; rigid and
    active on rigid: after nu)."""
    if kind == PASSIVE:
        return 2
    return 1 if kind == RIGID or kind == ACTIVE_ON_RIGID else 0


cdef inline void platform_block(int pc, const double* Rt, const double* Rt_d, const double* Rt_dd,
                                const double* arm, double* Tb, double* Tb_d, double* Tb_dd) noexcept nogil:
    """The tip rows of T_b, T_b', T_b'' (rows 2, 3) on the columns of z, which start at pc:
    [u, v]_tip = R^T ([dx, dy] + eps J (C_j - P)). Called with a constant pc, which the compiler
    folds into the indices."""
    cdef int i, j
    for i in range(2):
        for j in range(2):
            Tb[(2 + i) * 5 + pc + j] = Rt[i * 2 + j]
            Tb_d[(2 + i) * 5 + pc + j] = Rt_d[i * 2 + j]
            Tb_dd[(2 + i) * 5 + pc + j] = Rt_dd[i * 2 + j]
    # lever h = R^T J arm and its rates, J arm = (-arm_y, arm_x)
    cdef double ja0 = -arm[1], ja1 = arm[0]
    cdef double jd0 = -arm[3], jd1 = arm[2]
    cdef double jdd0 = -arm[5], jdd1 = arm[4]
    for i in range(2):
        Tb[(2 + i) * 5 + pc + 2] = Rt[i * 2] * ja0 + Rt[i * 2 + 1] * ja1
        Tb_d[(2 + i) * 5 + pc + 2] = Rt_d[i * 2] * ja0 + Rt_d[i * 2 + 1] * ja1 + Rt[i * 2] * jd0 + Rt[i * 2 + 1] * jd1
        Tb_dd[(2 + i) * 5 + pc + 2] = (Rt_dd[i * 2] * ja0 + Rt_dd[i * 2 + 1] * ja1
                                       + 2 * (Rt_d[i * 2] * jd0 + Rt_d[i * 2 + 1] * jd1)
                                       + Rt[i * 2] * jdd0 + Rt[i * 2 + 1] * jdd1)


cdef inline void elbow_map(const double* Ra, const double* Rp, double* W) noexcept nogil:
    """W = R_a^T R_p and its two rates (3 x 4, row-major 2 x 2 each) from R_a^T, R_p^T and their
    rates (12 each): an elbow translation in the rigid link's frame, seen in the active link's."""
    cdef int i, j, m
    for i in range(2):
        for j in range(2):
            W[i * 2 + j] = 0.0
            W[4 + i * 2 + j] = 0.0
            W[8 + i * 2 + j] = 0.0
            for m in range(2):
                W[i * 2 + j] += Ra[i * 2 + m] * Rp[j * 2 + m]
                W[4 + i * 2 + j] += Ra[4 + i * 2 + m] * Rp[j * 2 + m] + Ra[i * 2 + m] * Rp[4 + j * 2 + m]
                W[8 + i * 2 + j] += (Ra[8 + i * 2 + m] * Rp[j * 2 + m] + 2.0 * Ra[4 + i * 2 + m] * Rp[4 + j * 2 + m]
                                     + Ra[i * 2 + m] * Rp[8 + j * 2 + m])


cdef void rigid_leg_transformation(int kind, const double* Rt, const double* Rt_d, const double* Rt_dd,
                                   const double* arm, const double* Rp, double* Tb, double* Tb_d,
                                   double* Tb_dd) noexcept nogil:
    """`boundary_transformation` of the links of a leg with a rigid passive link.
    Rigid (R = R_p, columns [nu, z]): [u_r, v_r] = [e_p . d_C, nu], [u_t, v_t] = R_p^T d_C.
    Active on rigid (columns [nu, z]; Rp: R_p^T and its rates, arm: its leg's): [u, v]_tip =
    R^T d_B = W_0 (e_p . d_C) + W_1 nu, W = R^T R_p."""
    cdef int i, j
    cdef double P[20]
    cdef double Pd[20]
    cdef double Pdd[20]
    cdef double W[12]
    if kind == RIGID:
        platform_block(1, Rt, Rt_d, Rt_dd, arm, Tb, Tb_d, Tb_dd)
        Tb[5] = 1.0                                  # v_r = nu
        for j in range(1, 4):                        # u_r = u_t = e_p . d_C
            Tb[j] = Tb[10 + j]
            Tb_d[j] = Tb_d[10 + j]
            Tb_dd[j] = Tb_dd[10 + j]
        return
    platform_block(1, Rp, Rp + 4, Rp + 8, arm, P, Pd, Pdd)   # row 2: e_p . d_C on [nu, z] (all that is read)
    elbow_map(Rt, Rp, W)
    for i in range(2):
        Tb[i * 5] = W[i * 2 + 1]
        Tb_d[i * 5] = W[4 + i * 2 + 1]
        Tb_dd[i * 5] = W[8 + i * 2 + 1]
        for j in range(1, 4):
            Tb[i * 5 + j] = W[i * 2] * P[10 + j]
            Tb_d[i * 5 + j] = W[4 + i * 2] * P[10 + j] + W[i * 2] * Pd[10 + j]
            Tb_dd[i * 5 + j] = (W[8 + i * 2] * P[10 + j] + 2.0 * W[4 + i * 2] * Pd[10 + j]
                                + W[i * 2] * Pdd[10 + j])


cdef void rigid_leg_boundary(int kind, int k, const idx_t* legs, const double* angles, const double* origin_acc,
                             const double* gravity, const double* arms, double* fr, double* Rt, double* Tb) noexcept nogil:
    """T_b, T_b', T_b'' (Tb, Tb + 20, Tb + 40) of link k of a leg with a rigid passive link at one step
    (angles (L, 3), origin_acc (L, 2), arms (L, 6), the frames fr (L, 5) and Rt (L, 12) of the step;
    legs (3, 2)): an active link on a rigid link reads that link's frame, computed here first, and its arm."""
    cdef int kq = k, ch
    if kind == RIGID_PINNED:   # a pinned link's T_b (its root held, its tip at C)
        boundary_transformation(PINNED, Rt + 12 * k, Rt + 12 * k + 4, Rt + 12 * k + 8, arms + 6 * k, Tb, Tb + 20,
                                Tb + 40)
        return
    for ch in range(3):
        if kind == ACTIVE_ON_RIGID and legs[2 * ch] == k:
            kq = <int>legs[2 * ch + 1]
    if kq != k:
        link_frame(angles + 3 * kq, origin_acc + 2 * kq, gravity, fr + 5 * kq, Rt + 12 * kq, Rt + 12 * kq + 4,
                   Rt + 12 * kq + 8)
    rigid_leg_transformation(kind, Rt + 12 * k, Rt + 12 * k + 4, Rt + 12 * k + 8, arms + 6 * kq, Rt + 12 * kq,
                             Tb, Tb + 20, Tb + 40)


cdef inline void boundary_transformation(int kind, const double* Rt, const double* Rt_d, const double* Rt_dd,
                                         const double* arm, double* Tb, double* Tb_d, double* Tb_dd) noexcept nogil:
    """T_b, T_b', T_b'' (4 x 5, row-major) of a link: rows = its boundary translations in the link
    frame, columns = its boundary columns of Q. Active: [u, v]_tip = R^T d_B. Passive:
    [u, v]_root = R^T d_B, [u, v]_tip = R^T ([dx, dy] + eps J (C_j - P)); arm = (C_j - P, its
    rate, its acceleration). Pinned: [u, v]_root = 0, [u, v]_tip as a passive link's (on z alone).
    The links of a leg with a rigid passive link: `rigid_leg_transformation`. Like it, it writes
    the same entries at every step, those its kind makes nonzero: the others stay the zeros the
    caller allocated (`integrate`'s T_b are zeroed once per run)."""
    cdef int i, j
    if kind == PINNED:
        platform_block(0, Rt, Rt_d, Rt_dd, arm, Tb, Tb_d, Tb_dd)
        return
    for i in range(2):
        for j in range(2):
            Tb[i * 5 + j] = Rt[i * 2 + j]
            Tb_d[i * 5 + j] = Rt_d[i * 2 + j]
            Tb_dd[i * 5 + j] = Rt_dd[i * 2 + j]
    if kind == PASSIVE:
        platform_block(2, Rt, Rt_d, Rt_dd, arm, Tb, Tb_d, Tb_dd)


# --- the moving-frame link equations ---------------------------------------------------------

cdef inline void link_matrices(int r, int R, const double* M, const double* C0, const double* K, const double* Mt,
                               const double* S, const double* G3, const double* fr, double tip_axial,
                               const char* switches, double gv, double gq, double* C_out, double* K_out,
                               double* S_out) noexcept nogil:
    """C_k = C0 + 2 w S (C0 = beta K + alpha M) and K_k = K - w^2 Mt + e S + (F_tip . e1) G_F + ax G_ax
    + w^2 G_w2 (the moving-frame terms that `switches` keeps: coriolis, centripetal, tangential,
    geometric; G3 = G_F, G_ax, G_w2), and the effective matrix S_k = M + gv C_k + gq K_k."""
    cdef double w = fr[W_], e = fr[E_], ax = fr[AX_]
    cdef double cw = 2.0 * w if switches[0] else 0.0
    cdef double cc = -w * w if switches[1] else 0.0
    cdef double ct = e if switches[2] else 0.0
    cdef double gF = tip_axial, ga = ax, gw = w * w
    cdef int i, j, ij, RR = R * R
    cdef double c, kk
    if not switches[3]:
        gF, ga, gw = 0.0, 0.0, 0.0
    for i in range(r):
        for j in range(r):
            ij = i * R + j
            c = C0[ij] + cw * S[ij]
            kk = (K[ij] + cc * Mt[ij] + ct * S[ij]
                  + gF * G3[ij] + ga * G3[RR + ij] + gw * G3[2 * RR + ij])
            C_out[ij] = c
            K_out[ij] = kk
            S_out[ij] = M[ij] + gv * c + gq * kk


cdef inline void inertia_load(int r, int R, const double* F, const double* fr, double* f_out) noexcept nogil:
    """f_k = -(ax F_u + ay F_v - w^2 F_ux + e F_vx + e F_th)."""
    cdef double w = fr[W_], e = fr[E_], ax = fr[AX_], ay = fr[AY_]
    cdef int i
    for i in range(r):
        f_out[i] = -(ax * F[i] + ay * F[R + i] - w * w * F[2 * R + i] + e * F[3 * R + i] + e * F[4 * R + i])


cdef inline void servo_load_on(int kind, int cb, int nb, double load, const double* Tb, double* f) noexcept nogil:
    """The feedforward on e: on an active link's root rotation (local row nb), or on a servo
    slider's root translation along the rail n = R^T d (T_b's column 3)."""
    if kind == PINNED and cb == 4:
        f[0] += Tb[3] * load
        f[1] += Tb[5 + 3] * load
    elif kind == ACTIVE or kind == ACTIVE_ON_RIGID:
        f[nb] += load


cdef inline void servo_terms(int kind, int cb, int nb, int R, const double* sv, double load, const double* Tb,
                             double* Ck, double* Kk, double* f) noexcept nogil:
    """The servo's damping sv[0] and stiffness sv[1] on e and its feedforward: on an active link
    at its root rotation; on a servo slider's root rows as n n^T (n = R^T d: T^T (k n n^T) T = k on e,
    and n . n' = 0 adds nothing through T')."""
    cdef int i, j
    cdef double n[2]
    if kind == PINNED and cb == 4:
        n[0] = Tb[3]
        n[1] = Tb[5 + 3]
        for i in range(2):
            for j in range(2):
                Ck[i * R + j] += sv[0] * n[i] * n[j]
                Kk[i * R + j] += sv[1] * n[i] * n[j]
    elif kind == ACTIVE or kind == ACTIVE_ON_RIGID:
        Ck[nb * R + nb] += sv[0]
        Kk[nb * R + nb] += sv[1]
    servo_load_on(kind, cb, nb, load, Tb, f)


cdef struct Pattern:
    # a link's boundary columns j < c_b: the rows m < n_b where T_b, T_b' or T_b'' is nonzero,
    # row[4 j : 4 j + n[j]]; the products with the other entries are exact zeros and are skipped
    int n[5]
    int row[20]


cdef inline void boundary_pattern(int nb, int cb, const double* Tb, Pattern* p) noexcept nogil:
    """The nonzero rows of each boundary column of T_b, T_b', T_b'' (Tb[0:60])."""
    cdef int j, m
    for j in range(cb):
        p.n[j] = 0
        for m in range(nb):
            if Tb[m * 5 + j] != 0.0 or Tb[20 + m * 5 + j] != 0.0 or Tb[40 + m * 5 + j] != 0.0:
                p.row[4 * j + p.n[j]] = m
                p.n[j] += 1


cdef inline void link_state(int r, int nb, int cb, const double* Tb, const Pattern* p,
                            const idx_t* qb, const idx_t* qe, const double* q, const double* v, const double* a,
                            double* y, double* yd, double* ydd) noexcept nogil:
    """Link coordinates from Q: y = T Q, y' = T Q' + T' Q, y'' = T Q'' + 2 T' Q' + T'' Q (T_b, T_b',
    T_b'' at Tb, Tb + 20, Tb + 40, their nonzero rows p)."""
    cdef int i, j, t, m
    cdef idx_t c
    cdef double qc, vc, ac, T0, T1, T2
    for i in range(nb):
        y[i] = 0.0
        yd[i] = 0.0
        ydd[i] = 0.0
    for j in range(cb):
        c = qb[j]
        qc, vc, ac = q[c], v[c], a[c]
        for t in range(p.n[j]):
            m = p.row[4 * j + t]
            T0, T1, T2 = Tb[m * 5 + j], Tb[20 + m * 5 + j], Tb[40 + m * 5 + j]
            y[m] += T0 * qc
            yd[m] += T0 * vc + T1 * qc
            ydd[m] += T0 * ac + 2.0 * T1 * vc + T2 * qc
    for i in range(r - nb):
        c = qe[i]
        y[nb + i] = q[c]
        yd[nb + i] = v[c]
        ydd[nb + i] = a[c]


cdef inline void link_residual(int r, int rows, int R, const double* M, const double* Ck, const double* Kk,
                               const double* f, const double* y, const double* yd, const double* ydd,
                               double* res) noexcept nogil:
    """res = f - M y'' - C_k y' - K_k y, its first `rows` rows."""
    cdef int i, j
    cdef double s
    for i in range(rows):
        s = f[i]
        for j in range(r):
            s -= M[i * R + j] * ydd[j] + Ck[i * R + j] * yd[j] + Kk[i * R + j] * y[j]
        res[i] = s


cdef inline void project(int nb, int cb, int ne, const double* Tb, const Pattern* p, const double* res,
                         double* rhs) noexcept nogil:
    """T^T res in the link's [boundary columns, interior] order."""
    cdef int a, t, m, i
    cdef double s
    for a in range(cb):
        s = 0.0
        for t in range(p.n[a]):
            m = p.row[4 * a + t]
            s += Tb[m * 5 + a] * res[m]
        rhs[a] = s
    for i in range(ne):
        rhs[cb + i] = res[nb + i]


cdef inline bint within(int N, const double* q1, const double* q2, const double* bound) noexcept nogil:
    """|q1 + q2| <= bound everywhere, and finite (a NaN fails the comparison)."""
    cdef int c
    for c in range(N):
        if not (fabs(q1[c] + q2[c]) <= bound[c]):
            return False
    return True


# --- the second pass's forcing ---------------------------------------------------------------

cdef inline void strain_forcing(int r, int R, int n_gp, const double* Du, const double* Dv,
                                const double* weight, const idx_t* elem, const double* s1, const double* s2,
                                double EA, double rho_a, const char* on, const double* fr, const double* N_left,
                                bint geometric, double beta, const double* y1, const double* yd1, double* gp,
                                double* f2) noexcept nogil:
    """f2 -= sum_g (Du_g fu_g + Dv_g fv_g) (g in order) over the Gauss points: the foreshortening,
    the axial force of v'^2 / 2 (fu, on[0]), and the elastic axial force beyond N0 on the slope
    (fv, on[1]), from u', v' and their rates at each point. fu, fv of every point first (scratch
    gp: 2 n_gp), then each f2[j]'s sum, two j at a time in registers."""
    cdef int j, g
    cdef double up, vp, upd, vpd, wg, N0, a0, a1
    cdef double w = fr[W_], ax = fr[AX_]
    cdef double* fu = gp
    cdef double* fv = gp + n_gp
    for g in range(n_gp):
        up = 0.0
        vp = 0.0
        upd = 0.0
        vpd = 0.0
        for j in range(r):
            up += Du[g * R + j] * y1[j]
            vp += Dv[g * R + j] * y1[j]
            upd += Du[g * R + j] * yd1[j]
            vpd += Dv[g * R + j] * yd1[j]
        wg = weight[g]
        fu[g] = wg * EA * (0.5 * vp * vp + beta * vp * vpd)
        N0 = 0.0
        if geometric:
            N0 = N_left[elem[g]] + rho_a * ax * s1[g] - rho_a * w * w * s2[g]
        fv[g] = wg * (EA * (up + beta * upd) - N0) * vp
    j = 0
    while j < r:
        a0 = f2[j]
        a1 = f2[j + 1] if j + 1 < r else 0.0
        if on[0] and on[1]:
            for g in range(n_gp):
                a0 -= Du[g * R + j] * fu[g]
                a0 -= Dv[g * R + j] * fv[g]
                a1 -= Du[g * R + j + 1] * fu[g]
                a1 -= Dv[g * R + j + 1] * fv[g]
        elif on[0]:
            for g in range(n_gp):
                a0 -= Du[g * R + j] * fu[g]
                a1 -= Du[g * R + j + 1] * fu[g]
        else:
            for g in range(n_gp):
                a0 -= Dv[g * R + j] * fv[g]
                a1 -= Dv[g * R + j + 1] * fv[g]
        f2[j] = a0
        if j + 1 < r:
            f2[j + 1] = a1
        j += 2


cdef inline void quadratic_forcing(int r, int R, int kind, int n_gp, const double* Du, const double* Dv,
                                   const double* weight, const idx_t* elem, const double* s1, const double* s2,
                                   double EA, double rho_a, const char* on, const double* fr,
                                   const double* N_left, const double* arm, bint geometric, double beta,
                                   const double* M, const double* Ck, const double* Kk,
                                   const double* Rt,
                                   const double* q1, const double* v1, const double* a1, const idx_t* qb,
                                   const double* y1, const double* yd1, const double* res1,
                                   double* gp, double* f2, double* rz) noexcept nogil:
    """f2 (r) of a link from its first-order state y1, y1' (and the platform's eps1, its rates);
    res1 = f - M y1'' - C y1' - K y1 = -r1 on the boundary rows (the only ones this and the rigid
    leg's and constraints' terms read); adds the constraint-curvature term to rz[2].
    The terms (`ked_method.quadratic`): on = foreshortening, axial force on the slope, platform
    kinematics, constraint curvature (the first two: `strain_forcing`, scratch gp)."""
    cdef int i, j, m
    for i in range(r):
        f2[i] = 0.0
    if kind == RIGID:   # no strain: its leg's terms are `rigid_leg_offset` and `rigid_leg_forcing`
        return
    if (on[0] or on[1]) and kind != RIGID_PINNED:   # (a rigid link to C: `constraint_forcing`)
        strain_forcing(r, R, n_gp, Du, Dv, weight, elem, s1, s2, EA, rho_a, on, fr, N_left, geometric, beta, y1,
                       yd1, gp, f2)
    if kind == ACTIVE or kind == ACTIVE_ON_RIGID or not (on[2] or on[3]):
        return
    cdef int pc = platform_column(kind)
    cdef idx_t zc = qb[pc + 2]
    cdef double eps = q1[zc], ed = v1[zc], edd = a1[zc]
    # g = -eps^2/2 arm (global) and its rates; c = R^T g on the tip rows (Rt: the link's R^T and rates)
    cdef double g0 = -0.5 * eps * eps * arm[0], g1 = -0.5 * eps * eps * arm[1]
    cdef double gd0 = -eps * ed * arm[0] - 0.5 * eps * eps * arm[2]
    cdef double gd1 = -eps * ed * arm[1] - 0.5 * eps * eps * arm[3]
    cdef double gdd0 = -(ed * ed + eps * edd) * arm[0] - 2.0 * eps * ed * arm[2] - 0.5 * eps * eps * arm[4]
    cdef double gdd1 = -(ed * ed + eps * edd) * arm[1] - 2.0 * eps * ed * arm[3] - 0.5 * eps * eps * arm[5]
    cdef double Rt0, Rt1, c, cd, cdd
    for m in range(2):
        i = 2 + m
        Rt0 = Rt[m * 2]
        Rt1 = Rt[m * 2 + 1]
        c = Rt0 * g0 + Rt1 * g1
        cd = Rt[4 + m * 2] * g0 + Rt[4 + m * 2 + 1] * g1 + Rt0 * gd0 + Rt1 * gd1
        cdd = (Rt[8 + m * 2] * g0 + Rt[8 + m * 2 + 1] * g1
               + 2.0 * (Rt[4 + m * 2] * gd0 + Rt[4 + m * 2 + 1] * gd1)
               + Rt0 * gdd0 + Rt1 * gdd1)
        if on[2]:
            for j in range(r):
                f2[j] -= M[j * R + i] * cdd + Ck[j * R + i] * cd + Kk[j * R + i] * c
        if on[3]:   # eps1 (R^T arm) . r1_tip, r1 = -res1
            rz[2] -= eps * (Rt0 * arm[0] + Rt1 * arm[1]) * res1[i]


cdef inline void rigid_leg_offset(int ka, int kp, int R, const idx_t* sizes, const idx_t* q_boundary,
                                  const double* Rt_v, const double* Tb_v, const double* arm, double length,
                                  const char* on, idx_t ze, const double* q1, const double* v1, const double* a1,
                                  double* leg) noexcept nogil:
    """The second-order offset of the elbow of an RRR leg with a rigid passive link (`ked_method.
    second_order`): with s = v_t - v_r of the rigid link kp's first-order state, sigma = s^2 / (2L)
    (foreshortening's rigid counterpart, on[0]) plus e_p . c_P (platform kinematics, on[2]). Writes
    leg[0:3] = sigma and rates, leg[3:9] = the platform joint's offset c_P in the rigid link's frame
    (c, c', c'' on its tip rows), leg[9:12] = s and rates, leg[12:18] = W_0 = R_a^T e_p and rates
    (the offset's direction in the active link ka's frame), leg[18] = 0 (Lambda1, summed later)."""
    cdef int i, m, j
    cdef double y[4]
    cdef double yd[4]
    cdef double ydd[4]
    cdef const double* Tb = Tb_v + kp * 120
    cdef const double* Ra = Rt_v + ka * 12
    cdef const double* Rp = Rt_v + kp * 12
    cdef idx_t c
    for i in range(4):
        y[i] = 0.0
        yd[i] = 0.0
        ydd[i] = 0.0
        for j in range(4):
            c = q_boundary[5 * kp + j]
            y[i] += Tb[i * 5 + j] * q1[c]
            yd[i] += Tb[i * 5 + j] * v1[c] + Tb[20 + i * 5 + j] * q1[c]
            ydd[i] += Tb[i * 5 + j] * a1[c] + 2.0 * Tb[20 + i * 5 + j] * v1[c] + Tb[40 + i * 5 + j] * q1[c]
    leg[9] = y[3] - y[1]
    leg[10] = yd[3] - yd[1]
    leg[11] = ydd[3] - ydd[1]
    for i in range(9):
        leg[i] = 0.0
    if on[0]:
        leg[0] = leg[9] * leg[9] / (2.0 * length)
        leg[1] = leg[9] * leg[10] / length
        leg[2] = (leg[10] * leg[10] + leg[9] * leg[11]) / length
    cdef double eps = q1[ze], ed = v1[ze], edd = a1[ze]
    cdef double g0, g1, gd0, gd1, gdd0, gdd1
    if on[2]:   # c_P = -eps^2/2 arm (global) and rates, in the rigid link's frame
        g0, g1 = -0.5 * eps * eps * arm[0], -0.5 * eps * eps * arm[1]
        gd0 = -eps * ed * arm[0] - 0.5 * eps * eps * arm[2]
        gd1 = -eps * ed * arm[1] - 0.5 * eps * eps * arm[3]
        gdd0 = -(ed * ed + eps * edd) * arm[0] - 2.0 * eps * ed * arm[2] - 0.5 * eps * eps * arm[4]
        gdd1 = -(ed * ed + eps * edd) * arm[1] - 2.0 * eps * ed * arm[3] - 0.5 * eps * eps * arm[5]
        for m in range(2):
            leg[3 + m] = Rp[m * 2] * g0 + Rp[m * 2 + 1] * g1
            leg[5 + m] = Rp[4 + m * 2] * g0 + Rp[4 + m * 2 + 1] * g1 + Rp[m * 2] * gd0 + Rp[m * 2 + 1] * gd1
            leg[7 + m] = (Rp[8 + m * 2] * g0 + Rp[8 + m * 2 + 1] * g1
                          + 2.0 * (Rp[4 + m * 2] * gd0 + Rp[4 + m * 2 + 1] * gd1) + Rp[m * 2] * gdd0
                          + Rp[m * 2 + 1] * gdd1)
        leg[0] += leg[3]
        leg[1] += leg[5]
        leg[2] += leg[7]
    for i in range(2):   # W_0 = R_a^T e_p, e_p the first row of R_p^T
        leg[12 + i] = Ra[i * 2] * Rp[0] + Ra[i * 2 + 1] * Rp[1]
        leg[14 + i] = Ra[4 + i * 2] * Rp[0] + Ra[4 + i * 2 + 1] * Rp[1] + Ra[i * 2] * Rp[4] + Ra[i * 2 + 1] * Rp[5]
        leg[16 + i] = (Ra[8 + i * 2] * Rp[0] + Ra[8 + i * 2 + 1] * Rp[1]
                       + 2.0 * (Ra[4 + i * 2] * Rp[4] + Ra[4 + i * 2 + 1] * Rp[5])
                       + Ra[i * 2] * Rp[8] + Ra[i * 2 + 1] * Rp[9])
    leg[18] = 0.0


cdef void rigid_leg_offsets(const idx_t* legs, const char* kinds, int R, const idx_t* sizes, const idx_t* q_boundary,
                            const double* Rt_v, const double* Tb_v, const double* arms, const double* length,
                            const char* on, idx_t ze, const double* q1, const double* v1, const double* a1,
                            double* leg) noexcept nogil:
    """`rigid_leg_offset` of every leg with a rigid passive link (arms (L, 6) of the step, leg (3, 24):
    per leg its 20 values, then 4 for its curvature force on [nu, z])."""
    cdef int ch, ka, kp
    for ch in range(3):
        ka, kp = <int>legs[2 * ch], <int>legs[2 * ch + 1]
        if ka >= 0 and kinds[ka] == ACTIVE_ON_RIGID:
            rigid_leg_offset(ka, kp, R, sizes, q_boundary, Rt_v, Tb_v, arms + 6 * kp, length[kp], on, ze, q1, v1,
                             a1, leg + 24 * ch)


cdef void rigid_leg_forcing(int kind, int r, int R, const double* M, const double* Ck, const double* Kk,
                                   const double* res1, double* leg, double* f2) noexcept nogil:
    """The offset's residual on a link of a rigid leg, f2 -= M c'' + C c' + K c: the active link's tip
    rows c_a = W_0 sigma, the rigid link's rows c_r = [sigma, 0, c_P]; and that link's part of
    Lambda1 = W_0 . r1_a,tip + r1_r[u_r] into leg[18] (res1 = -r1)."""
    cdef double c[4]
    cdef double cd[4]
    cdef double cdd[4]
    cdef int i, j, nc
    if kind == ACTIVE_ON_RIGID:
        nc = 2
        for i in range(2):
            c[i] = leg[12 + i] * leg[0]
            cd[i] = leg[14 + i] * leg[0] + leg[12 + i] * leg[1]
            cdd[i] = leg[16 + i] * leg[0] + 2.0 * leg[14 + i] * leg[1] + leg[12 + i] * leg[2]
        leg[18] -= leg[12] * res1[0] + leg[13] * res1[1]
    else:
        nc = 4
        c[0], cd[0], cdd[0] = leg[0], leg[1], leg[2]
        c[1], cd[1], cdd[1] = 0.0, 0.0, 0.0
        for i in range(2):
            c[2 + i], cd[2 + i], cdd[2 + i] = leg[3 + i], leg[5 + i], leg[7 + i]
        leg[18] -= res1[0]
    for j in range(r):
        for i in range(nc):
            f2[j] -= M[j * R + i] * cdd[i] + Ck[j * R + i] * cd[i] + Kk[j * R + i] * c[i]


cdef void rigid_leg_curvature(int n_gp, const double* weight, const idx_t* elem, const double* s1,
                                     const double* s2, double rho_a, double length, const double* fr,
                                     const double* N_left, bint geometric, const double* Tb, const double* Traw,
                                     const double* arm, const char* on, double eps, const double* res1,
                                     const double* leg, double* rhs, double* rz) noexcept nogil:
    """The curvature terms of a rigid leg, on its rigid link's boundary columns [nu, z] (rhs, after
    `project`) and on eps (rz[2]): the axial constraint force beyond the rigid motion's,
    Lambda1 - N0_mean, on the link's rotation (on[1]): rhs -= (s/L) (Lambda1 - N0_mean) (T[v_t] - T[v_r]);
    the platform's (on[3]): rz[2] += eps (h . r1_tip + h_0 Lambda1), h = R_p^T (C_j - P) (res1 = -r1)."""
    cdef int a, g
    cdef double N0 = 0.0, lam, h0, h1
    cdef double w = fr[W_], ax = fr[AX_]
    if on[1]:
        if geometric:
            for g in range(n_gp):
                N0 += weight[g] * (N_left[elem[g]] + rho_a * ax * s1[g] - rho_a * w * w * s2[g])
            N0 /= length
        lam = leg[9] / length * (leg[18] - N0)
        for a in range(4):
            rhs[a] -= lam * (Tb[15 + a] - Tb[5 + a])
    if on[3]:
        h0 = Traw[10 + 1] * arm[0] + Traw[10 + 2] * arm[1]    # R_p^T (C_j - P): the tip rows' R_p^T
        h1 = Traw[15 + 1] * arm[0] + Traw[15 + 2] * arm[1]
        rz[2] += eps * (h0 * leg[18] - h0 * res1[2] - h1 * res1[3])


cdef int leg_of(int k, const idx_t* legs) noexcept nogil:
    """The leg of link k (legs (3, 2))."""
    cdef int ch
    for ch in range(3):
        if legs[2 * ch] == k or legs[2 * ch + 1] == k:
            return ch
    return 0


cdef void rigid_leg_link(int kind, int k, const idx_t* legs, int r, int R, const double* M, const double* Ck,
                         const double* Kk, const double* res1, int n_gp, const double* weight, const idx_t* elem,
                         const double* s1, const double* s2, double rho_a, double length, const double* fr,
                         const double* N_left, bint geometric, const double* Tb, const double* Traw, const double* arm,
                         const char* on, double eps, double* legs_scratch, double* f2, double* rz) noexcept nogil:
    """The second pass's terms of link k of a rigid leg (`rigid_leg_forcing`; for the rigid link also
    `rigid_leg_curvature`, its force on [nu, z] kept in the leg's scratch for `add_curvature`). Tb: its
    T_b as the loop solves with it (on the null space of z's constraints, if any), Traw as built."""
    if kind == RIGID_PINNED:   # not a rigid passive link's leg: `constraint_link`
        return
    cdef double* leg = legs_scratch + 24 * leg_of(k, legs)
    cdef int a
    rigid_leg_forcing(kind, r, R, M, Ck, Kk, res1, leg, f2)
    if kind == RIGID:
        for a in range(4):
            leg[20 + a] = 0.0
        rigid_leg_curvature(n_gp, weight, elem, s1, s2, rho_a, length, fr, N_left, geometric, Tb, Traw, arm, on,
                            eps, res1, leg, leg + 20, rz)


cdef void add_curvature(int k, const idx_t* legs, const double* legs_scratch, double* rhs) noexcept nogil:
    """rhs[0:4] += the rigid link k's curvature force on [nu, z] (after `project`)."""
    cdef const double* leg = legs_scratch + 24 * leg_of(k, legs)
    cdef int a
    for a in range(4):
        rhs[a] += leg[20 + a]


cdef void link_equations(int r, int nb, int cb, int R, int kind, const double* M, const double* C0, const double* K,
                         const double* Mt, const double* S, const double* G3, const double* F, const double* fr,
                         double tip_axial, const char* switches, double gv, double gq, const double* sv, double load,
                         const double* Tb, const Pattern* p, const idx_t* qb, const idx_t* qe, const double* qs,
                         const double* vs, const double* zero, double* Ck, double* Kk, double* Sk, double* fk,
                         double* vec, double* rhs) noexcept nogil:
    """A link's equations at a step of the first pass: C_k, K_k, S_k and its load f_k (`link_matrices`,
    `inertia_load`; with its servo's terms when sv is not NULL, `servo_terms`), and the predictor's
    residual f - M y'' - C y' - K y (y'' = 2 T' Q'* + T'' Q*) projected, T^T res, into rhs. Scratch
    vec: y, y', y'', res (R each). (Its own function: inside `integrate` its loops ran short of
    registers.)"""
    cdef int i, j
    cdef double* y = vec
    cdef double* yd = vec + R
    cdef double* ydd = vec + 2 * R
    cdef double* res = vec + 3 * R
    link_matrices(r, R, M, C0, K, Mt, S, G3, fr, tip_axial, switches, gv, gq, Ck, Kk, Sk)
    inertia_load(r, R, F, fr, fk)
    if sv != NULL:   # the servo's spring-damper and feedforward on e, then S_k again
        servo_terms(kind, cb, nb, R, sv, load, Tb, Ck, Kk, fk)
        for i in range(r):
            for j in range(r):
                Sk[i * R + j] = M[i * R + j] + gv * Ck[i * R + j] + gq * Kk[i * R + j]
    link_state(r, nb, cb, Tb, p, qb, qe, qs, vs, zero, y, yd, ydd)
    link_residual(r, r, R, M, Ck, Kk, fk, y, yd, ydd, res)
    project(nb, cb, r - nb, Tb, p, res, rhs)


cdef void condense_link(int r, int nb, int cb, int R, const double* M, const double* Ck, const double* Sk,
                        const double* Tb, const Pattern* p, double gv, double gq, double* E, double* Sc, double* See,
                        idx_t* piv, double* Xe, double* Sbe) noexcept nogil:
    """A link's effective matrix in Q, [[T_b^T E_b, T_b^T S_be], [E_e, S_ee]] with E = S_k T_b +
    M (2 gv T_b' + gq T_b'') + C_k (gq T_b') on the boundary columns (scratch E: r x 5), condensed
    onto its boundary columns: Sc (c_b x c_b, ld 5) = T_b^T E_b - S_be S_ee^-1 E_e, kept for the
    solve: the LU of S_ee (See, piv, ld R), Xe = S_ee^-1 E_e (ld 5), Sbe = T_b^T S_be (ld R).
    (Its own function: inside `integrate` its loops ran short of registers.)"""
    cdef int ne = r - nb, i, j, m, a, b, t
    cdef double s, tb, ta, tc
    cdef double Ta[20]
    cdef double Tc[20]
    cdef const double* Tb_d = Tb + 20
    cdef const double* Tb_dd = Tb + 40
    for m in range(nb):
        for j in range(cb):
            Ta[m * 5 + j] = 2.0 * gv * Tb_d[m * 5 + j] + gq * Tb_dd[m * 5 + j]
            Tc[m * 5 + j] = gq * Tb_d[m * 5 + j]
    for i in range(r):
        for j in range(cb):
            E[i * 5 + j] = 0.0
    for j in range(cb):   # E[i, j] summed over m in order, each column's nonzero rows only
        for t in range(p.n[j]):
            m = p.row[4 * j + t]
            tb, ta, tc = Tb[m * 5 + j], Ta[m * 5 + j], Tc[m * 5 + j]
            for i in range(r):
                E[i * 5 + j] += Sk[i * R + m] * tb + M[i * R + m] * ta + Ck[i * R + m] * tc
    for a in range(cb):
        for b in range(cb):
            s = 0.0
            for t in range(p.n[a]):
                m = p.row[4 * a + t]
                s += Tb[m * 5 + a] * E[m * 5 + b]
            Sc[a * 5 + b] = s
        for j in range(ne):
            s = 0.0
            for t in range(p.n[a]):
                m = p.row[4 * a + t]
                s += Tb[m * 5 + a] * Sk[m * R + nb + j]
            Sbe[a * R + j] = s
    for i in range(ne):
        for j in range(ne):
            See[i * R + j] = Sk[(nb + i) * R + nb + j]
        for b in range(cb):
            Xe[i * 5 + b] = E[(nb + i) * 5 + b]
    # condense the interior: Sc -= S_be S_ee^-1 S_eb
    lu_factor(See, ne, R, piv)
    lu_solve_columns(See, ne, R, piv, Xe, 5, cb)
    for a in range(cb):
        for b in range(cb):
            s = 0.0
            for j in range(ne):
                s += Sbe[a * R + j] * Xe[j * 5 + b]
            Sc[a * 5 + b] -= s


# --- one step's solve from its factorization --------------------------------------------------

cdef struct Factors:
    # per link (L links, R the padded size): LU of the interior block and its pivots,
    # See^-1 S_eb, S_be; per chain: the inverted elbow block D, Y = D^-1 S_dz, C_zd; the Schur
    # complement on z and its pivots
    int L
    int R
    double* See
    idx_t* piv
    double* Xe
    double* Sbe
    double* D
    double* Y
    double* Czd
    double* schur
    idx_t* zpiv


cdef void condense_rigid_leg(Factors* fa, int ch, const double* Sa, const double* Sp) noexcept nogil:
    """Leg ch with a rigid passive link: both links' condensed blocks Sa, Sp (5 x 5, on [nu, z]) onto
    z through the elbow's one column nu (its 1 x 1 block inverted into D[4 ch], Y = D S_nu,z,
    C_z,nu), added to the platform's Schur complement."""
    cdef int a, b
    fa.D[4 * ch] = 1.0 / (Sa[0] + Sp[0])
    for b in range(3):
        fa.Y[6 * ch + b] = fa.D[4 * ch] * (Sa[1 + b] + Sp[1 + b])
    for a in range(3):
        fa.Czd[6 * ch + 2 * a] = Sa[(1 + a) * 5] + Sp[(1 + a) * 5]
        for b in range(3):
            fa.schur[a * 3 + b] += (Sa[(1 + a) * 5 + 1 + b] + Sp[(1 + a) * 5 + 1 + b]
                                    - fa.Czd[6 * ch + 2 * a] * fa.Y[6 * ch + b])


cdef inline void rail_column(const double* Rt, const double* Rt_d, const double* Rt_dd, const double* d,
                             double* Tb, double* Tb_d, double* Tb_dd) noexcept nogil:
    """A servo slider's column of a pinned link's T_b (its 4th boundary column, after z): the root
    translation R^T d e along the rail d (global), and its rates."""
    cdef int m
    for m in range(2):
        Tb[m * 5 + 3] = Rt[m * 2] * d[0] + Rt[m * 2 + 1] * d[1]
        Tb_d[m * 5 + 3] = Rt_d[m * 2] * d[0] + Rt_d[m * 2 + 1] * d[1]
        Tb_dd[m * 5 + 3] = Rt_dd[m * 2] * d[0] + Rt_dd[m * 2 + 1] * d[1]


cdef void condense_slider(Factors* fa, int ch, const double* Sp) noexcept nogil:
    """Leg ch, a pinned link on a servo slider: its condensed block Sp (on [z, e], ld 5) onto z
    through the slider's column e (1 x 1, inverted into D[4 ch]; Y = D S_e,z, C_z,e), added to the
    platform's Schur complement."""
    cdef int a, b
    fa.D[4 * ch] = 1.0 / Sp[3 * 5 + 3]
    for b in range(3):
        fa.Y[6 * ch + b] = fa.D[4 * ch] * Sp[3 * 5 + b]
    for a in range(3):
        fa.Czd[6 * ch + 2 * a] = Sp[a * 5 + 3]
        for b in range(3):
            fa.schur[a * 3 + b] += Sp[a * 5 + b] - fa.Czd[6 * ch + 2 * a] * fa.Y[6 * ch + b]


cdef void solve_step(Factors* fa, const idx_t* sizes, const idx_t* q_boundary, const idx_t* q_interior,
                     const idx_t* legs, const idx_t* zcol, const char* kinds, double* rhs, double* rz, double* rd,
                     double* acc) noexcept nogil:
    """Q'' of one step from the step's factorization and right-hand sides (rhs per link in
    [boundary columns, interior] order, rz the platform's own load); rhs is overwritten. legs
    (3, 2): per leg its active link (-1: none, a PRR leg) and its link to the platform; zcol the
    columns of z; kinds: the links' kinds (a leg whose active link rides a rigid link has the one
    elbow column nu, its links' boundary columns [nu, z])."""
    cdef int L = fa.L, R = fa.R, RB = R + 5
    cdef int k, r, nb, cb, ne, a, j, i, b, ch, ka, kp
    cdef double s, r0, r1, ad
    for k in range(L):
        r, nb, cb = <int>sizes[3 * k], <int>sizes[3 * k + 1], <int>sizes[3 * k + 2]
        ne = r - nb
        lu_solve(fa.See + k * R * R, ne, R, fa.piv + k * R, rhs + k * RB + cb)   # x_e = S_ee^-1 r_e
        for a in range(cb):
            s = 0.0
            for j in range(ne):
                s += fa.Sbe[k * 5 * R + a * R + j] * rhs[k * RB + cb + j]
            rhs[k * RB + a] -= s                                                  # r_b - S_be x_e
    for ch in range(3):
        ka, kp = legs[2 * ch], legs[2 * ch + 1]
        if ka < 0:  # a pinned link: its boundary columns are z itself (and a servo slider's e after it)
            if sizes[3 * kp + 2] == 4:
                rd[2 * ch] = fa.D[4 * ch] * rhs[kp * RB + 3]
                for a in range(3):
                    rz[a] += rhs[kp * RB + a] - fa.Czd[6 * ch + 2 * a] * rd[2 * ch]
                continue
            for a in range(3):
                rz[a] += rhs[kp * RB + a]
            continue
        if kinds[ka] == ACTIVE_ON_RIGID:  # the elbow's one column nu, then z, in both links
            rd[2 * ch] = fa.D[4 * ch] * (rhs[ka * RB] + rhs[kp * RB])
            for a in range(3):
                rz[a] += rhs[ka * RB + 1 + a] + rhs[kp * RB + 1 + a] - fa.Czd[6 * ch + 2 * a] * rd[2 * ch]
            continue
        r0 = rhs[ka * RB] + rhs[kp * RB]
        r1 = rhs[ka * RB + 1] + rhs[kp * RB + 1]
        rd[2 * ch] = fa.D[4 * ch] * r0 + fa.D[4 * ch + 1] * r1
        rd[2 * ch + 1] = fa.D[4 * ch + 2] * r0 + fa.D[4 * ch + 3] * r1
        for a in range(3):
            rz[a] += (rhs[kp * RB + 2 + a] - fa.Czd[6 * ch + 2 * a] * rd[2 * ch]
                      - fa.Czd[6 * ch + 2 * a + 1] * rd[2 * ch + 1])
    lu_solve(fa.schur, 3, 3, fa.zpiv, rz)
    for ch in range(3):
        ka, kp = legs[2 * ch], legs[2 * ch + 1]
        if ka < 0:
            if sizes[3 * kp + 2] == 4:  # a servo slider's e
                acc[q_boundary[5 * kp + 3]] = (rd[2 * ch] - fa.Y[6 * ch] * rz[0] - fa.Y[6 * ch + 1] * rz[1]
                                               - fa.Y[6 * ch + 2] * rz[2])
            continue
        if kinds[ka] == ACTIVE_ON_RIGID:
            ad = rd[2 * ch] - fa.Y[6 * ch] * rz[0] - fa.Y[6 * ch + 1] * rz[1] - fa.Y[6 * ch + 2] * rz[2]
            acc[q_boundary[5 * ka]] = ad
            continue
        for a in range(2):
            ad = (rd[2 * ch + a] - fa.Y[6 * ch + 3 * a] * rz[0] - fa.Y[6 * ch + 3 * a + 1] * rz[1]
                  - fa.Y[6 * ch + 3 * a + 2] * rz[2])
            acc[q_boundary[5 * ka + a]] = ad
            acc[q_boundary[5 * kp + a]] = ad
    for a in range(3):
        acc[zcol[a]] = rz[a]
    for k in range(L):
        r, nb, cb = <int>sizes[3 * k], <int>sizes[3 * k + 1], <int>sizes[3 * k + 2]
        for i in range(r - nb):
            s = rhs[k * RB + cb + i]
            for b in range(cb):
                s -= fa.Xe[k * R * 5 + i * 5 + b] * acc[q_boundary[5 * k + b]]
            acc[q_interior[k * R + i]] = s



# --- rigid links from a point of prescribed motion: constraints on z, its null space ------------
# Scratch `cs` of a step (doubles): N, N', N'' (3 x 3 each) at 0, 9, 18; per constrained leg j the
# rows G (u_t = G z, along its link) and S (v_t = S z, across), with rates, at 27 + 9 r + 3 j and
# 54 + 9 r + 3 j (r: value, rate, second rate); z_p, z_p', z_p'' at 90, 93, 96; E_z1 at 99; per leg s1
# and its rates at 102 + 3 j.

cdef void small_solve(int m, const idx_t* dep, const double* G, bint transpose, double* x) noexcept nogil:
    """x[:m] <- G_D^-1 x (or G_D^-T x), G_D = the rows G (m x 3, ld 3) on the dependent columns."""
    cdef double A[9]
    cdef idx_t piv[3]
    cdef int r, s
    for r in range(m):
        for s in range(m):
            A[r * 3 + s] = G[s * 3 + dep[r]] if transpose else G[r * 3 + dep[s]]
    lu_factor(A, m, 3, piv)
    lu_solve(A, m, 3, piv, x)


cdef void null_space(int m, const idx_t* con, const idx_t* dep, const double* angles, const double* arms,
                     double* cs) noexcept nogil:
    """N, N', N'' of the step into cs (see above), from the constrained links' rows G (their frames
    and platform arms: angles (L, 3), arms (L, 6) of the step): N = 1 on the independent components,
    N[D, I] = -G_D^-1 G_I, N[:, D] = 0; G_D N'[D] = -G' N, G_D N''[D] = -(G'' N + 2 G' N')."""
    cdef double Rt[12]
    cdef double Tb[60]
    cdef double x[3]
    cdef int j, i, r, c, a, s
    cdef idx_t kc
    cdef int dependent[3]
    for j in range(m):
        kc = con[j]
        rotation_transpose(angles[3 * kc], angles[3 * kc + 1], angles[3 * kc + 2], Rt, Rt + 4, Rt + 8)
        platform_block(0, Rt, Rt + 4, Rt + 8, arms + 6 * kc, Tb, Tb + 20, Tb + 40)   # all that is read
        for r in range(3):
            for c in range(3):
                cs[27 + 9 * r + 3 * j + c] = Tb[20 * r + 10 + c]
                cs[54 + 9 * r + 3 * j + c] = Tb[20 * r + 15 + c]
    for i in range(27):
        cs[i] = 0.0
    for c in range(3):
        dependent[c] = 0
    for s in range(m):
        dependent[dep[s]] = 1
    for c in range(3):
        if dependent[c]:
            continue
        cs[c * 3 + c] = 1.0
        for r in range(m):
            x[r] = cs[27 + 3 * r + c]
        small_solve(m, dep, cs + 27, False, x)
        for s in range(m):
            cs[dep[s] * 3 + c] = -x[s]
    for c in range(3):
        for r in range(m):
            x[r] = 0.0
            for a in range(3):
                x[r] += cs[36 + 3 * r + a] * cs[a * 3 + c]
        small_solve(m, dep, cs + 27, False, x)
        for s in range(m):
            cs[9 + dep[s] * 3 + c] = -x[s]
    for c in range(3):
        for r in range(m):
            x[r] = 0.0
            for a in range(3):
                x[r] += cs[45 + 3 * r + a] * cs[a * 3 + c] + 2.0 * cs[36 + 3 * r + a] * cs[9 + a * 3 + c]
        small_solve(m, dep, cs + 27, False, x)
        for s in range(m):
            cs[18 + dep[s] * 3 + c] = -x[s]


cdef void compose_platform(int kind, double* Tb, const double* cs) noexcept nogil:
    """A link's T_b, T_b', T_b'' (Tb[0:60]) on the columns of z composed with z = N zeta: T N,
    T' N + T N', T'' N + 2 T' N' + T N''; the T_b as built kept in Tb[60:120]."""
    cdef int i, c, a, pc = platform_column(kind)
    cdef double v0, v1, v2, T0, T1, T2
    for i in range(60):
        Tb[60 + i] = Tb[i]
    if kind == ACTIVE:
        return
    for i in range(4):
        for c in range(3):
            v0 = 0.0
            v1 = 0.0
            v2 = 0.0
            for a in range(3):
                T0 = Tb[60 + i * 5 + pc + a]
                T1 = Tb[80 + i * 5 + pc + a]
                T2 = Tb[100 + i * 5 + pc + a]
                v0 += T0 * cs[a * 3 + c]
                v1 += T1 * cs[a * 3 + c] + T0 * cs[9 + a * 3 + c]
                v2 += T2 * cs[a * 3 + c] + 2.0 * T1 * cs[9 + a * 3 + c] + T0 * cs[18 + a * 3 + c]
            Tb[i * 5 + pc + c] = v0
            Tb[20 + i * 5 + pc + c] = v1
            Tb[40 + i * 5 + pc + c] = v2


cdef void platform_schur(int m, const idx_t* dep, const double* mass, const double* cs, double gv, double gq,
                         double* schur) noexcept nogil:
    """The platform's share of the Schur complement on z = N zeta: N^T diag(m) (N + 2 gv N' + gq N'')
    in place of diag(m); a unit on each dependent component (its zeta stays zero)."""
    cdef int a, b, c
    cdef double s
    for a in range(3):
        schur[a * 3 + a] -= mass[a]
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += cs[c * 3 + a] * mass[c] * (cs[c * 3 + b] + 2.0 * gv * cs[9 + c * 3 + b] + gq * cs[18 + c * 3 + b])
            schur[a * 3 + b] += s
    for a in range(m):
        schur[dep[a] * 4] = 1.0


cdef void platform_rhs(const double* mass, const double* cs, const double* qs, const double* vs, const idx_t* zc,
                       const double* zpdd, double* rz) noexcept nogil:
    """rz (the forces on z) <- N^T (rz - diag(m) (2 N' zeta'* + N'' zeta* + z_p'')): the platform's
    predictor residual and the projection on the null space."""
    cdef double g[3]
    cdef int a, c
    cdef double s
    for a in range(3):
        s = zpdd[a]
        for c in range(3):
            s += 2.0 * cs[9 + a * 3 + c] * vs[zc[c]] + cs[18 + a * 3 + c] * qs[zc[c]]
        g[a] = rz[a] - mass[a] * s
    for a in range(3):
        rz[a] = cs[a] * g[0] + cs[3 + a] * g[1] + cs[6 + a] * g[2]


cdef void fill_dependent(int m, const idx_t* dep, const idx_t* zc, const double* cs, const double* zp, double* q,
                         double* v, double* a) noexcept nogil:
    """The dependent components of z (and rates) from the others: z_D = N[D] zeta + z_p[D],
    z_D' = N[D] zeta' + N'[D] zeta + z_p'[D], z_D'' = N[D] zeta'' + 2 N'[D] zeta' + N''[D] zeta + z_p''[D]."""
    cdef int j, c, d
    cdef double z0, z1, z2
    for j in range(m):
        d = <int>dep[j]
        z0 = zp[d]
        z1 = zp[3 + d]
        z2 = zp[6 + d]
        for c in range(3):
            z0 += cs[d * 3 + c] * q[zc[c]]
            z1 += cs[d * 3 + c] * v[zc[c]] + cs[9 + d * 3 + c] * q[zc[c]]
            z2 += cs[d * 3 + c] * a[zc[c]] + 2.0 * cs[9 + d * 3 + c] * v[zc[c]] + cs[18 + d * 3 + c] * q[zc[c]]
        q[zc[d]] = z0
        v[zc[d]] = z1
        a[zc[d]] = z2


cdef void constraint_offsets(int m, const idx_t* dep, const idx_t* con, const idx_t* zc, const double* length,
                             const double* arms, const char* on, const double* q1, const double* v1,
                             const double* a1, double* cs) noexcept nogil:
    """The second pass's particular z_p (`second_order.constraint_terms`): per constrained leg
    s1 = S z1 and rates, sigma = s1^2 / (2L) (on[0]) + e . c_P (on[2], c_P = -eps1^2 / 2 (C_j - P)),
    G z_p = -sigma with z_p zero on the independent components; E_z1 reset."""
    cdef double sig[9]
    cdef double x[3]
    cdef double z0[3]
    cdef double z1[3]
    cdef double z2[3]
    cdef int j, c, r, a
    cdef idx_t kc
    cdef double s0, s1, s2, L, g0, g1, gd0, gd1, gdd0, gdd1
    cdef const double* arm
    cdef double eps = q1[zc[2]], ed = v1[zc[2]], edd = a1[zc[2]]
    for c in range(3):
        z0[c] = q1[zc[c]]
        z1[c] = v1[zc[c]]
        z2[c] = a1[zc[c]]
    for j in range(m):
        kc = con[j]
        L = length[kc]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for c in range(3):
            s0 += cs[54 + 3 * j + c] * z0[c]
            s1 += cs[63 + 3 * j + c] * z0[c] + cs[54 + 3 * j + c] * z1[c]
            s2 += cs[72 + 3 * j + c] * z0[c] + 2.0 * cs[63 + 3 * j + c] * z1[c] + cs[54 + 3 * j + c] * z2[c]
        cs[102 + 3 * j] = s0
        cs[103 + 3 * j] = s1
        cs[104 + 3 * j] = s2
        sig[j] = 0.0
        sig[3 + j] = 0.0
        sig[6 + j] = 0.0
        if on[0]:
            sig[j] = s0 * s0 / (2.0 * L)
            sig[3 + j] = s0 * s1 / L
            sig[6 + j] = (s1 * s1 + s0 * s2) / L
        if on[2]:   # e . c_P, e = the first two entries of G's row, with rates
            arm = arms + 6 * kc
            g0, g1 = -0.5 * eps * eps * arm[0], -0.5 * eps * eps * arm[1]
            gd0 = -eps * ed * arm[0] - 0.5 * eps * eps * arm[2]
            gd1 = -eps * ed * arm[1] - 0.5 * eps * eps * arm[3]
            gdd0 = -(ed * ed + eps * edd) * arm[0] - 2.0 * eps * ed * arm[2] - 0.5 * eps * eps * arm[4]
            gdd1 = -(ed * ed + eps * edd) * arm[1] - 2.0 * eps * ed * arm[3] - 0.5 * eps * eps * arm[5]
            sig[j] += cs[27 + 3 * j] * g0 + cs[28 + 3 * j] * g1
            sig[3 + j] += cs[36 + 3 * j] * g0 + cs[37 + 3 * j] * g1 + cs[27 + 3 * j] * gd0 + cs[28 + 3 * j] * gd1
            sig[6 + j] += (cs[45 + 3 * j] * g0 + cs[46 + 3 * j] * g1
                           + 2.0 * (cs[36 + 3 * j] * gd0 + cs[37 + 3 * j] * gd1)
                           + cs[27 + 3 * j] * gdd0 + cs[28 + 3 * j] * gdd1)
    for c in range(12):
        cs[90 + c] = 0.0
    for r in range(m):
        x[r] = -sig[r]
    small_solve(m, dep, cs + 27, False, x)
    for j in range(m):
        cs[90 + dep[j]] = x[j]
    for r in range(m):
        x[r] = -sig[3 + r]
        for a in range(3):
            x[r] -= cs[36 + 3 * r + a] * cs[90 + a]
    small_solve(m, dep, cs + 27, False, x)
    for j in range(m):
        cs[93 + dep[j]] = x[j]
    for r in range(m):
        x[r] = -sig[6 + r]
        for a in range(3):
            x[r] -= 2.0 * cs[36 + 3 * r + a] * cs[93 + a] + cs[45 + 3 * r + a] * cs[90 + a]
    small_solve(m, dep, cs + 27, False, x)
    for j in range(m):
        cs[96 + dep[j]] = x[j]


cdef void constraint_link(int kind, int r, int R, const double* M, const double* Ck, const double* Kk,
                          const double* Traw, const double* res1, double* cs, double* f2) noexcept nogil:
    """A link's part of the second pass on a robot with constraints on z: its share of
    E_z1 = sum T_z^T r1 (res1 = -r1; T_b as built), and the residual of z_p on its boundary rows,
    f2 -= M c'' + C c' + K c with c = T_z z_p (and rates by the product rule)."""
    if kind == ACTIVE:
        return
    cdef int i, a, j, pc = platform_column(kind)
    cdef int nb = 2 if kind == ACTIVE_ON_RIGID else 4
    cdef double c0[4]
    cdef double c1[4]
    cdef double c2[4]
    cdef double T0, T1, T2
    for i in range(nb):
        c0[i] = 0.0
        c1[i] = 0.0
        c2[i] = 0.0
        for a in range(3):
            T0 = Traw[i * 5 + pc + a]
            T1 = Traw[20 + i * 5 + pc + a]
            T2 = Traw[40 + i * 5 + pc + a]
            cs[99 + a] -= T0 * res1[i]
            c0[i] += T0 * cs[90 + a]
            c1[i] += T1 * cs[90 + a] + T0 * cs[93 + a]
            c2[i] += T2 * cs[90 + a] + 2.0 * T1 * cs[93 + a] + T0 * cs[96 + a]
    for j in range(r):
        for i in range(nb):
            f2[j] -= M[j * R + i] * c2[i] + Ck[j * R + i] * c1[i] + Kk[j * R + i] * c0[i]


cdef void constraint_forcing(int m, const idx_t* dep, const idx_t* con, const idx_t* zc, const double* mass,
                             const double* load, const double* a1, const double* length, const double* arms,
                             const double* weight, const idx_t* elem, const double* s1g, const double* s2g,
                             int n_gp, const double* rho_a, const double* fr_v, const double* Nl_v, int nl,
                             bint geometric, const char* on, double eps, double* cs, double* rz) noexcept nogil:
    """The constraints' second-order forces on z (`second_order.constraint_terms`), added to rz: the
    multipliers of the linear solution, G^T lambda1 = E_z1 (+ the platform's m z1'' - load),
    Lambda1 = -lambda1 (each rigid link's axial tension); -(s1/L) (Lambda1 - N0_mean) S on z (on[1]),
    eps1 (e . (C_j - P)) Lambda1 on eps (on[3])."""
    cdef double x[3]
    cdef int j, a, g
    cdef idx_t kc
    cdef double N0, lam, L, w, ax
    cdef const double* arm
    for a in range(3):
        cs[99 + a] += mass[a] * a1[zc[a]] - load[a]
    for j in range(m):
        x[j] = cs[99 + dep[j]]
    small_solve(m, dep, cs + 27, True, x)
    for j in range(m):
        kc = con[j]
        L = length[kc]
        if on[1]:
            N0 = 0.0
            if geometric:
                w, ax = fr_v[5 * kc + W_], fr_v[5 * kc + AX_]
                for g in range(n_gp):
                    N0 += weight[kc * n_gp + g] * (Nl_v[kc * nl + elem[g]] + rho_a[kc] * ax * s1g[kc * n_gp + g]
                                                  - rho_a[kc] * w * w * s2g[kc * n_gp + g])
                N0 /= L
            lam = cs[102 + 3 * j] / L * (-x[j] - N0)
            for a in range(3):
                rz[a] -= lam * cs[54 + 3 * j + a]
        if on[3]:
            arm = arms + 6 * kc
            rz[2] -= eps * (cs[27 + 3 * j] * arm[0] + cs[28 + 3 * j] * arm[1]) * x[j]


# --- the time loop ---------------------------------------------------------------------------

def integrate(double h, int n_steps,
              const idx_t[:, ::1] sizes, const idx_t[:, ::1] q_boundary, const idx_t[:, ::1] q_interior,
              const double[:, :, ::1] M, const double[:, :, ::1] K, const double[:, :, ::1] Mt,
              const double[:, :, ::1] S, const double[:, :, :, ::1] G3, const double[:, :, ::1] F, int n_e,
              const double[::1] length, const double[::1] element_length, const double[::1] rho_a, double m_tip,
              double alpha, double beta, const char[::1] switches,
              const double[:, :, ::1] angles, const double[:, :, ::1] origin_acc, const double[::1] gravity,
              const double[:, :, ::1] tip_force, const double[:, :, ::1] arms,
              const double[::1] platform_mass, const double[:, ::1] platform_load,
              const double[:, ::1] x0, int check_every, const double[::1] bound,
              bint second_order, const double[:, :, ::1] Du, const double[:, :, ::1] Dv,
              const double[:, ::1] weight, const idx_t[::1] elem, const double[:, ::1] s1,
              const double[:, ::1] s2, const double[::1] EA, const char[::1] on,
              const char[::1] kinds, const idx_t[:, ::1] legs, const idx_t[::1] z_columns, int ncon,
              const idx_t[::1] constraints, const idx_t[::1] dependent,
              bint servo_on=False, const double[:, ::1] servo=None, const double[:, ::1] servo_load=None):
    """Q, Q', Q'' (3, n_steps + 1, N) from x0 = (Q, Q', Q'') at step 0, and the second pass.

    The robot: per link its kind (ACTIVE, PASSIVE, PINNED, ACTIVE_ON_RIGID, RIGID), per leg (3, 2)
    its active link (-1 on a PRR leg) and its link to the platform, the columns of z in Q.
    Per link k (L of them, leg by leg, base to platform): sizes[k] = (r, n_b, c_b) (reduced
    size, boundary translations, boundary columns of Q), q_boundary[k, :c_b] and
    q_interior[k, :r - n_b] its columns of Q; constant matrices M, K, Mt, S (L, R, R), the
    geometric stiffness combined G3 (L, 3, R, R), loads F (L, 5, R), the elements per link n_e,
    length, element length and rho A (L,), the tip mass.
    The rigid motion, per step and link: angles (n, L, 3) = (a, a', a''), origin_acc (n, L, 2)
    (global, gravity not subtracted), tip_force (n, L, 2) (global, on the link at its tip joint),
    arms (n, L, 6) = (C_j - P, its rate, its acceleration) (links to the platform; an active link on
    a rigid link reads its partner's arm and frame); the platform's mass
    diagonal and load -m (P'' - g, phi'') (n, 3).
    second_order: also integrate the second pass L(t) Q2 = f2(Q1, Q1', Q1'') with each step's
    factorization, from the constant arrays of its forcing (Du, Dv, weight, elem, s1, s2, EA (L,); the
    term switches `on`). Returns X1, X2 (3, n_steps + 1, N) (X2 one step long without the second
    pass) and the last step checked good: the solution (Q1 + Q2) is checked every `check_every`
    steps against bound (|Q_c| <= bound[c], finite); the loop stops at the first failure.
    servo_on: the actuators are servos (`ked_method.servo`): servo (L, 4) per link the damping,
    stiffness and (a PRR leg's link) rail direction d of its servo, servo_load (n, L) the
    feedforward: on an active link's first interior coordinate (its root rotation e, local row n_b);
    on a pinned link with a 4th boundary column (a servo slider's e after z), its root translation
    R^T d e, the servo on its root rows (`servo_terms`), e condensed onto z with the leg."""
    cdef int N = x0.shape[1]
    cdef int L = sizes.shape[0]
    cdef int R = M.shape[1]
    cdef int n_gp = Du.shape[1]
    cdef int RB = R + 5
    X_arr = np.zeros((3, n_steps + 1, N))
    X2_arr = np.zeros((3, n_steps + 1 if second_order else 1, N))  # the second pass, if any
    cdef double[:, :, ::1] X = X_arr
    cdef double[:, :, ::1] X2 = X2_arr
    cdef int c, n, i1, k, r, nb, cb, ne, i, j, m, a, b, ch, ka, kp, t
    cdef double s, d00, d01, d10, d11, det, tip_axial
    for c in range(N):
        X[0, 0, c] = x0[0, c]
        X[1, 0, c] = x0[1, c]
        X[2, 0, c] = x0[2, c]
    cdef double gq = BETA * h * h, gv = GAMMA * h
    # scratch
    Ck_a = np.zeros((L, R, R)); Kk_a = np.zeros((L, R, R)); Sk_a = np.zeros((R, R))
    fk_a = np.zeros((L, R)); Rt_a = np.zeros((L, 3, 4)); fr_a = np.zeros((L, 5)); Nl_a = np.zeros((L, max(n_e, 1)))
    Tb_a = np.zeros((L, 6, 20)); E_a = np.zeros((R, 5))   # T_b as solved with, then as built
    pat_a = np.zeros((L, 25), np.int32)   # per link its T_b's `Pattern`
    C0_a = np.asarray(K) * beta + np.asarray(M) * alpha   # the constant damping beta K + alpha M
    gp_a = np.zeros((2, max(n_gp, 1)))   # `strain_forcing`'s scratch
    See_a = np.zeros((L, R, R)); piv_a = np.zeros((L, R), dtype=np.int64); Xe_a = np.zeros((L, R, 5))
    Sbe_a = np.zeros((L, 5, R)); Sc_a = np.zeros((L, 5, 5)); rhs_a = np.zeros((L, RB))
    vec_a = np.zeros((6, R)); state_a = np.zeros((6, max(N, 120)))   # [5]: the constraints' scratch
    D_a = np.zeros(12); Y_a = np.zeros(18); Czd_a = np.zeros(18); schur_a = np.zeros(9)
    zpiv_a = np.zeros(3, dtype=np.int64); rz_a = np.zeros(3); rd_a = np.zeros(6)
    cdef double[:, :, ::1] Ck_v = Ck_a, Kk_v = Kk_a, Rt_v = Rt_a, Tb_v = Tb_a, See_v = See_a, Xe_v = Xe_a
    cdef double[:, :, ::1] Sbe_v = Sbe_a, Sc_v = Sc_a, C0_v = C0_a
    cdef int[:, ::1] pat_v = pat_a
    cdef double[:, ::1] gp_v = gp_a
    cdef Pattern* pk
    cdef double[:, ::1] Sk_v = Sk_a, fr_v = fr_a, Nl_v = Nl_a, E_v = E_a, rhs_v = rhs_a, vec_v = vec_a
    cdef double[:, ::1] state_v = state_a
    cdef idx_t[:, ::1] piv_v = piv_a
    cdef double[:, ::1] fk_v = fk_a
    cdef double[::1] D_v = D_a, Y_v = Y_a, Czd_v = Czd_a, schur_v = schur_a, rz_v = rz_a, rd_v = rd_a
    cdef idx_t[::1] zpiv_v = zpiv_a
    cdef double* Sk = &Sk_v[0, 0]
    cdef double* fk
    cdef double* E = &E_v[0, 0]
    cdef double* y = &vec_v[0, 0]
    cdef double* yd = &vec_v[1, 0]
    cdef double* ydd = &vec_v[2, 0]
    cdef double* res = &vec_v[3, 0]
    cdef double* f2 = &vec_v[4, 0]
    cdef double* qs = &state_v[0, 0]
    cdef double* vs = &state_v[1, 0]
    cdef double* zero = &state_v[2, 0]
    cdef double* acc = &state_v[3, 0]
    cdef double* rz = &rz_v[0]
    cdef double* rd = &rd_v[0]
    cdef Factors fa
    fa.L, fa.R = L, R
    fa.See, fa.piv, fa.Xe, fa.Sbe = &See_v[0, 0, 0], &piv_v[0, 0], &Xe_v[0, 0, 0], &Sbe_v[0, 0, 0]
    fa.D, fa.Y, fa.Czd, fa.schur, fa.zpiv = &D_v[0], &Y_v[0], &Czd_v[0], &schur_v[0], &zpiv_v[0]
    cdef double *Mk, *Ckk, *Kkk, *Tb, *Tb_d, *Tb_dd, *Rt, *fr, *Nl
    cdef const idx_t* sz = &sizes[0, 0]
    cdef const idx_t* qbd = &q_boundary[0, 0]
    cdef const idx_t* qin = &q_interior[0, 0]
    cdef const idx_t* lg = &legs[0, 0]
    cdef const idx_t* zc = &z_columns[0]
    cdef const char* sw = &switches[0]
    cdef const char* onq = &on[0]
    cdef bint geometric = switches[3]
    cdef int last_good = 0
    with nogil:
        for n in range(n_steps):
            i1 = n + 1
            for c in range(N):  # predictor
                qs[c] = X[0, n, c] + h * X[1, n, c] + (0.5 - BETA) * h * h * X[2, n, c]
                vs[c] = X[1, n, c] + (1.0 - GAMMA) * h * X[2, n, c]
            if ncon:   # the null space of the constraints on z at t_{n+1}
                null_space(ncon, &constraints[0], &dependent[0], &angles[i1, 0, 0], &arms[i1, 0, 0], &state_v[5, 0])
            for k in range(L):
                r, nb, cb = <int>sz[3 * k], <int>sz[3 * k + 1], <int>sz[3 * k + 2]
                ne = r - nb
                Mk = <double*>&M[k, 0, 0]
                Ckk, Kkk = &Ck_v[k, 0, 0], &Kk_v[k, 0, 0]
                Tb, Tb_d, Tb_dd = &Tb_v[k, 0, 0], &Tb_v[k, 1, 0], &Tb_v[k, 2, 0]
                Rt, fr, Nl = &Rt_v[k, 0, 0], &fr_v[k, 0], &Nl_v[k, 0]
                link_frame(&angles[i1, k, 0], &origin_acc[i1, k, 0], &gravity[0], fr, Rt, Rt + 4, Rt + 8)
                tip_axial = tip_force[i1, k, 0] * Rt[0] + tip_force[i1, k, 1] * Rt[1]   # F_tip . e1
                if geometric and second_order:
                    axial_force(fr, tip_axial, length[k], element_length[k], n_e, rho_a[k], m_tip, Nl)
                if kinds[k] < ACTIVE_ON_RIGID:
                    boundary_transformation(kinds[k], Rt, Rt + 4, Rt + 8, &arms[i1, k, 0], Tb, Tb_d, Tb_dd)
                    if kinds[k] == PINNED and cb == 4:   # a servo slider along its rail
                        rail_column(Rt, Rt + 4, Rt + 8, &servo[k, 2], Tb, Tb_d, Tb_dd)
                else:
                    rigid_leg_boundary(kinds[k], k, lg, &angles[i1, 0, 0], &origin_acc[i1, 0, 0], &gravity[0],
                                       &arms[i1, 0, 0], &fr_v[0, 0], &Rt_v[0, 0, 0], Tb)
                if ncon:
                    compose_platform(kinds[k], Tb, &state_v[5, 0])
                pk = <Pattern*>&pat_v[k, 0]
                boundary_pattern(nb, cb, Tb, pk)
                link_equations(r, nb, cb, R, kinds[k], Mk, &C0_v[k, 0, 0], &K[k, 0, 0], &Mt[k, 0, 0], &S[k, 0, 0],
                               &G3[k, 0, 0, 0], &F[k, 0, 0], fr, tip_axial, sw, gv, gq,
                               &servo[k, 0] if servo_on else NULL, servo_load[i1, k] if servo_on else 0.0, Tb, pk,
                               qbd + 5 * k, qin + R * k, qs, vs, zero, Ckk, Kkk, Sk, &fk_v[k, 0], y, &rhs_v[k, 0])
                condense_link(r, nb, cb, R, Mk, Ckk, Sk, Tb, pk, gv, gq, E, &Sc_v[k, 0, 0], fa.See + k * R * R,
                              fa.piv + k * R, fa.Xe + k * R * 5, fa.Sbe + k * 5 * R)
            # legs: elbow d_B (the active link's 2 columns, the passive link's first 2) onto z; a
            # pinned link's condensed block is on z already
            for a in range(3):
                for b in range(3):
                    fa.schur[a * 3 + b] = 0.0
                fa.schur[a * 3 + a] = platform_mass[a]
            for ch in range(3):
                ka, kp = lg[2 * ch], lg[2 * ch + 1]
                if ka < 0 and sz[3 * kp + 2] == 4:   # a servo slider's e onto z
                    condense_slider(&fa, ch, &Sc_v[kp, 0, 0])
                    continue
                if ka < 0:
                    for a in range(3):
                        for b in range(3):
                            fa.schur[a * 3 + b] += Sc_v[kp, a, b]
                    continue
                if kinds[ka] == ACTIVE_ON_RIGID:
                    condense_rigid_leg(&fa, ch, &Sc_v[ka, 0, 0], &Sc_v[kp, 0, 0])
                    continue
                d00 = Sc_v[ka, 0, 0] + Sc_v[kp, 0, 0]
                d01 = Sc_v[ka, 0, 1] + Sc_v[kp, 0, 1]
                d10 = Sc_v[ka, 1, 0] + Sc_v[kp, 1, 0]
                d11 = Sc_v[ka, 1, 1] + Sc_v[kp, 1, 1]
                det = d00 * d11 - d01 * d10
                fa.D[4 * ch] = d11 / det
                fa.D[4 * ch + 1] = -d01 / det
                fa.D[4 * ch + 2] = -d10 / det
                fa.D[4 * ch + 3] = d00 / det
                for a in range(2):
                    for b in range(3):
                        fa.Y[6 * ch + 3 * a + b] = (fa.D[4 * ch + 2 * a] * Sc_v[kp, 0, 2 + b]
                                                    + fa.D[4 * ch + 2 * a + 1] * Sc_v[kp, 1, 2 + b])
                for a in range(3):
                    for b in range(2):
                        fa.Czd[6 * ch + 2 * a + b] = Sc_v[kp, 2 + a, b]
                    for b in range(3):
                        fa.schur[a * 3 + b] += (Sc_v[kp, 2 + a, 2 + b] - fa.Czd[6 * ch + 2 * a] * fa.Y[6 * ch + b]
                                                - fa.Czd[6 * ch + 2 * a + 1] * fa.Y[6 * ch + 3 + b])
            if ncon:
                platform_schur(ncon, &dependent[0], &platform_mass[0], &state_v[5, 0], gv, gq, fa.schur)
            lu_factor(fa.schur, 3, 3, fa.zpiv)
            for c in range(3):
                rz[c] = platform_load[i1, c]
            if ncon:
                platform_rhs(&platform_mass[0], &state_v[5, 0], qs, vs, zc, zero, rz)
            solve_step(&fa, sz, qbd, qin, lg, zc, &kinds[0], &rhs_v[0, 0], rz, rd, acc)
            for c in range(N):
                X[2, i1, c] = acc[c]
                X[0, i1, c] = qs[c] + gq * acc[c]
                X[1, i1, c] = vs[c] + gv * acc[c]
            if ncon:
                fill_dependent(ncon, &dependent[0], zc, &state_v[5, 0], zero, &X[0, i1, 0], &X[1, i1, 0], &X[2, i1, 0])
            if second_order:
                # second pass: forcing of the quadratic terms of the first-order solution at t_{n+1}
                for c in range(N):
                    qs[c] = X2[0, n, c] + h * X2[1, n, c] + (0.5 - BETA) * h * h * X2[2, n, c]
                    vs[c] = X2[1, n, c] + (1.0 - GAMMA) * h * X2[2, n, c]
                for c in range(3):
                    rz[c] = 0.0
                # a rigid leg's elbow offset along its rigid link, from the first pass (scratch: state_v[4])
                rigid_leg_offsets(lg, &kinds[0], R, sz, qbd, &Rt_v[0, 0, 0], &Tb_v[0, 0, 0], &arms[i1, 0, 0],
                                  &length[0], onq, zc[2], &X[0, i1, 0], &X[1, i1, 0], &X[2, i1, 0], &state_v[4, 0])
                if ncon:   # the constraints' second-order part: the particular z_p
                    constraint_offsets(ncon, &dependent[0], &constraints[0], zc, &length[0], &arms[i1, 0, 0], onq,
                                       &X[0, i1, 0], &X[1, i1, 0], &X[2, i1, 0], &state_v[5, 0])
                for k in range(L):
                    r, nb, cb = <int>sz[3 * k], <int>sz[3 * k + 1], <int>sz[3 * k + 2]
                    Mk = <double*>&M[k, 0, 0]
                    Ckk, Kkk = &Ck_v[k, 0, 0], &Kk_v[k, 0, 0]
                    Tb = &Tb_v[k, 0, 0]   # its rates at Tb + 20, Tb + 40 (link_state)
                    fr, Nl = &fr_v[k, 0], &Nl_v[k, 0]
                    pk = <Pattern*>&pat_v[k, 0]
                    link_state(r, nb, cb, Tb, pk, qbd + 5 * k, qin + R * k, &X[0, i1, 0], &X[1, i1, 0], &X[2, i1, 0],
                               y, yd, ydd)
                    if kinds[k] != ACTIVE:   # -r1: the joint forces, on the boundary rows (all that is read)
                        link_residual(r, nb, R, Mk, Ckk, Kkk, &fk_v[k, 0], y, yd, ydd, res)
                    quadratic_forcing(r, R, kinds[k], n_gp, &Du[k, 0, 0], &Dv[k, 0, 0], &weight[k, 0], &elem[0],
                                      &s1[k, 0], &s2[k, 0], EA[k], rho_a[k], onq, fr, Nl, &arms[i1, k, 0], geometric,
                                      beta, Mk, Ckk, Kkk, &Rt_v[k, 0, 0], &X[0, i1, 0], &X[1, i1, 0],
                                      &X[2, i1, 0], qbd + 5 * k, y, yd, res, &gp_v[0, 0], f2, rz)
                    if kinds[k] >= ACTIVE_ON_RIGID:  # the rigid leg's offset and curvature terms
                        rigid_leg_link(kinds[k], k, lg, r, R, Mk, Ckk, Kkk, res, n_gp, &weight[k, 0], &elem[0],
                                       &s1[k, 0], &s2[k, 0], rho_a[k], length[k], fr, Nl, geometric, Tb,
                                       &Tb_v[k, 3 * (ncon > 0), 0], &arms[i1, k, 0], onq, X[0, i1, zc[2]],
                                       &state_v[4, 0], f2, rz)
                    if ncon:
                        constraint_link(kinds[k], r, R, Mk, Ckk, Kkk, &Tb_v[k, 3, 0], res, &state_v[5, 0], f2)
                    link_state(r, nb, cb, Tb, pk, qbd + 5 * k, qin + R * k, qs, vs, zero, y, yd, ydd)
                    link_residual(r, r, R, Mk, Ckk, Kkk, f2, y, yd, ydd, res)
                    project(nb, cb, r - nb, Tb, pk, res, &rhs_v[k, 0])
                    if kinds[k] == RIGID:
                        add_curvature(k, lg, &state_v[4, 0], &rhs_v[k, 0])
                if ncon:   # the constraints' forces of the second pass, then all on the null space
                    constraint_forcing(ncon, &dependent[0], &constraints[0], zc, &platform_mass[0], &platform_load[i1, 0],
                                       &X[2, i1, 0], &length[0], &arms[i1, 0, 0], &weight[0, 0], &elem[0], &s1[0, 0],
                                       &s2[0, 0], n_gp, &rho_a[0], &fr_v[0, 0], &Nl_v[0, 0], Nl_v.shape[1], geometric,
                                       onq, X[0, i1, zc[2]], &state_v[5, 0], rz)
                    platform_rhs(&platform_mass[0], &state_v[5, 0], qs, vs, zc, &state_v[5, 96], rz)
                solve_step(&fa, sz, qbd, qin, lg, zc, &kinds[0], &rhs_v[0, 0], rz, rd, acc)
                for c in range(N):
                    X2[2, i1, c] = acc[c]
                    X2[0, i1, c] = qs[c] + gq * acc[c]
                    X2[1, i1, c] = vs[c] + gv * acc[c]
                if ncon:
                    fill_dependent(ncon, &dependent[0], zc, &state_v[5, 0], &state_v[5, 90], &X2[0, i1, 0],
                                   &X2[1, i1, 0], &X2[2, i1, 0])
            if i1 % check_every == 0 or i1 == n_steps:
                if not within(N, &X[0, i1, 0], &X2[0, i1 if second_order else 0, 0], &bound[0]):
                    break
                last_good = i1
    return X_arr, X2_arr, last_good


def driving_moments(const idx_t[:, ::1] sizes, const idx_t[:, ::1] q_boundary, const idx_t[:, ::1] q_interior,
                    const double[:, :, ::1] angles, const double[:, ::1] root_row, const double[::1] EI, double beta,
                    const double[:, :, ::1] X, const idx_t[:, ::1] legs):
    """tau (n, 3): tau_i = -EI_i (k + beta k') at the root of leg i's active link (the motor's moment
    is the opposite of the one the link exerts on it), k = row . y with y = T Q, y' = T Q' + T' Q;
    0 on a leg without one (a PRR leg: its force is computed from the solution apart)."""
    cdef int n = X.shape[1]
    tau_arr = np.zeros((n, 3))
    cdef double[:, ::1] tau = tau_arr
    cdef double Rm[12]
    cdef int ch, k, r, nb, i, a, b, j
    cdef double curv, curv_d, qb, vb
    with nogil:
        for ch in range(3):
            k = legs[ch, 0]
            if k < 0:
                continue
            r, nb = <int>sizes[k, 0], <int>sizes[k, 1]
            for i in range(n):
                rotation_transpose(angles[i, k, 0], angles[i, k, 1], angles[i, k, 2], Rm, Rm + 4, Rm + 8)
                curv = 0.0
                curv_d = 0.0
                for a in range(2):
                    for b in range(2):
                        qb = X[0, i, q_boundary[k, b]]
                        vb = X[1, i, q_boundary[k, b]]
                        curv += root_row[k, a] * Rm[a * 2 + b] * qb
                        curv_d += root_row[k, a] * (Rm[a * 2 + b] * vb + Rm[4 + a * 2 + b] * qb)
                for j in range(r - nb):
                    curv += root_row[k, nb + j] * X[0, i, q_interior[k, j]]
                    curv_d += root_row[k, nb + j] * X[1, i, q_interior[k, j]]
                tau[i, ch] = 0.0 - EI[ch] * (curv + beta * curv_d)  # (no -0.0 at rest)
    return tau_arr


cdef void smooth_instants(const double* x, int n, int B, double* out, const double* weights, int degree,
                          double* rows) noexcept nogil:
    """`extrapolation.smooth` of a history x (n, B) into out (n, B), the same operations in the same
    order: the first instant as it is, ((2 x_i + x_i-1) + x_i+1) * 0.25 inside, the last
    0 + w_0 out_n-2 + w_1 out_n-3 + ... (`weights`, degree + 1 of them). out may be x itself:
    the instant before is kept in `rows` (2 B scratch) before it is overwritten."""
    cdef int i, b, j
    cdef double* before = rows
    cdef double* this = rows + B
    cdef double* swap
    if n < 3:
        for i in range(n * B):
            out[i] = x[i]
        return
    for b in range(B):
        before[b] = x[b]
        out[b] = x[b]
    for i in range(1, n - 1):
        for b in range(B):
            this[b] = x[i * B + b]
            out[i * B + b] = ((2.0 * this[b] + before[b]) + x[(i + 1) * B + b]) * 0.25
        swap = before
        before = this
        this = swap
    for b in range(B):
        out[(n - 1) * B + b] = 0.0
        for j in range(degree + 1):
            out[(n - 1) * B + b] = out[(n - 1) * B + b] + weights[j] * out[(n - 2 - j) * B + b]


def richardson(const double[:, :, ::1] fine, const double[:, :, ::1] coarse, double factor,
               const double[::1] fine_weights, const double[::1] coarse_weights, double[:, :, ::1] out):
    """`extrapolation.extrapolate` of histories (A, n, B) at h (`fine`) and (A, m, B) at 2 h
    (`coarse`, m = ceil(n / 2)), instants along the middle axis, with its operations in its order
    (bit for bit; tests/test_ked_integrator.py): both smoothed (the end weights of each given:
    `smooth`'s cubic or lower), e = (s_2k - s_c,k) factor at the even instants, then the odd ones'
    correction, the last and the second instant's, the even ones' (A, n, B), in one pass over the
    history without numpy's temporaries, into `out` (A, n, B), which may be `fine` itself."""
    cdef int A = fine.shape[0], n = fine.shape[1], B = fine.shape[2], m = coarse.shape[1]
    if out.shape[0] != A or out.shape[1] != n or out.shape[2] != B:
        raise ValueError("richardson: out must have the fine history's shape")
    ev_arr = np.empty((m, B))
    cdef double[:, ::1] ev = ev_arr
    rows_arr = np.empty(2 * B + 1)
    cdef double[::1] rows = rows_arr
    cdef int a, k, b
    cdef double* o
    cdef double* e
    if n == 0 or B == 0:
        return
    with nogil:
        for a in range(A):
            o = &out[a, 0, 0]
            e = &ev[0, 0]
            smooth_instants(&fine[a, 0, 0], n, B, o, &fine_weights[0], fine_weights.shape[0] - 1, &rows[0])
            smooth_instants(&coarse[a, 0, 0], m, B, e, &coarse_weights[0], coarse_weights.shape[0] - 1, &rows[0])
            for k in range(m):
                for b in range(B):
                    e[k * B + b] = (o[2 * k * B + b] - e[k * B + b]) * factor
            if n % 2 == 0 and n > 1:  # the last instant is odd: beyond the last coarse one (linear)
                for b in range(B):
                    if m > 1:
                        o[(n - 1) * B + b] += 1.5 * e[(m - 1) * B + b] - 0.5 * e[(m - 2) * B + b]
                    else:
                        o[(n - 1) * B + b] += e[(m - 1) * B + b]
            if m > 1:  # the odd instants between two even ones: the mean of theirs
                for k in range(m - 1):
                    for b in range(B):
                        o[(2 * k + 1) * B + b] += (e[k * B + b] + e[(k + 1) * B + b]) * 0.5
            if m > 2:  # beside the unsmoothed initial instant: from the two even instants after it
                for b in range(B):
                    o[B + b] += (1.5 * e[B + b] - 0.5 * e[2 * B + b]) - 0.5 * (e[b] + e[B + b])
            for k in range(m):
                for b in range(B):
                    o[2 * k * B + b] += e[k * B + b]
