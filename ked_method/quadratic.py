"""The forcing of the second pass of `ked2`, per link and step (compiled, called by the kernel).

Regular perturbation of the KED equations: Q = Q1 + Q2, both from the same linear operator L(t)
of `ked_method.kernel`; the second pass is forced by the quadratic terms of the first-order
solution (y1 = T Q1 and its rates, at the same instant):

- foreshortening: the Green axial strain u' + v'^2 / 2 of the centre line (the passive link's v
  carries its end translations, so its chord's rotation relative to its frame is included) adds
  the axial force EA (v1'^2 / 2 + beta v1' v1'_dot) (stiffness-proportional damping as in C):
      f2 -= int Nu'^T EA (v1'^2 / 2 + beta v1' v1'_dot) dx;
- axial force on the slope: the elastic axial force beyond the rigid motion's N0 (which the
  geometric stiffness already carries) turns the slope,
      f2 -= int Nv'^T N1 v1' dx,   N1 = EA (u1' + beta u1'_dot) - N0;
- platform kinematics: the joint of platform vertex j moves by
  [dx, dy] + eps J (C_j - P) - eps^2 / 2 (C_j - P) + O(eps^3), so the passive link's tip
  translation is y_tip = T Q + c, c = R^T (-eps1^2 / 2 (C_j - P)), and
      f2 -= M c'' + C c' + K c   (c on the tip rows);
- constraint curvature: the same term's virtual displacement d c / d eps = -eps R^T (C_j - P)
  works against the joint force the first-order solution carries,
  r1 = M y1'' + C y1' + K y1 - f at the tip rows:   f2_eps += eps1 (R^T (C_j - P)) . r1_tip.

Each term has its `[ked]` switch (read by `ked2` only), in `terms.SECOND_ORDER_TERMS` order:
foreshortening, axial_force_on_slope, platform_kinematics, constraint_curvature. The plain numpy
evaluation of the same terms over a whole history is `ked_method.second_order` (the tests' check).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from . import numba_cache  # noqa: F401 (before any @njit: the cache folder keyed by the sources)

from .second_order import strain_rows
from .terms import SECOND_ORDER_TERMS  # noqa: F401 (the order of the switches)



@lru_cache(maxsize=16)
def quadratic_constants(model) -> tuple:
    """Constant arrays of the forcing, per link padded to the largest: the rows giving u' and v' at
    every Gauss point from the link's reduced coordinates, the Gauss weights (times the element
    length), the element of each point, and s, x0 s + s^2/2 (s from the element's left node, for
    N0 inside the element) -- `second_order.strain_rows` of each link; then EA and rho A (cached
    per model). The kernel appends the term switches."""
    rows = [strain_rows(lm.reduced) for lm in model.links]
    r_max = max(lm.reduced.size for lm in model.links)
    n_links, n_gp = len(rows), len(rows[0].weight)
    Du, Dv = np.zeros((n_links, n_gp, r_max)), np.zeros((n_links, n_gp, r_max))
    for k, (lm, rk) in enumerate(zip(model.links, rows)):
        Du[k, :, :lm.reduced.size], Dv[k, :, :lm.reduced.size] = rk.du, rk.dv
    stack = lambda name: np.array([getattr(rk, name) for rk in rows], float)  # noqa: E731
    return (Du, Dv, stack("weight"), rows[0].element.astype(np.int64), stack("s"), stack("load_arm"),
            float(rows[0].axial_stiffness), float(rows[0].mass_per_length))


@njit(cache=True)
def quadratic_forcing(k, r, nb, quad, frame, N_left, arm, geometric, beta, M, Ck, Kk,
                      Tb, Tb_d, Tb_dd, q1, v1, a1, qb, y1, yd1, res1, f2, rz):
    """f2 (r) of link k from its first-order state y1, y1' (and the platform's eps1, its rates);
    res1 = f - M y1'' - C y1' - K y1 = -r1; adds the constraint-curvature term to rz[2]."""
    Du, Dv, weight, elem, s1, s2, EA, rho_a, on = quad
    for i in range(r):
        f2[i] = 0.0
    w, ax = frame[1], frame[3]
    if on[0] or on[1]:
        for g in range(Du.shape[1]):
            up, vp, upd, vpd = 0.0, 0.0, 0.0, 0.0
            for j in range(r):
                up += Du[k, g, j] * y1[j]
                vp += Dv[k, g, j] * y1[j]
                upd += Du[k, g, j] * yd1[j]
                vpd += Dv[k, g, j] * yd1[j]
            wg = weight[k, g]
            if on[0]:   # foreshortening: axial force of v'^2 / 2
                fu = wg * EA * (0.5 * vp * vp + beta * vp * vpd)
                for j in range(r):
                    f2[j] -= Du[k, g, j] * fu
            if on[1]:   # elastic axial force beyond N0 on the slope
                N0 = 0.0
                if geometric:
                    N0 = N_left[elem[g]] + rho_a * ax * s1[k, g] - rho_a * w * w * s2[k, g]
                fv = wg * (EA * (up + beta * upd) - N0) * vp
                for j in range(r):
                    f2[j] -= Dv[k, g, j] * fv
    if nb == 2 or not (on[2] or on[3]):
        return
    zc = qb[4]
    eps, ed, edd = q1[zc], v1[zc], a1[zc]
    # g = -eps^2/2 arm (global) and its rates; c = R^T g on the tip rows; R^T etc. sit in Tb
    g0, g1 = -0.5 * eps * eps * arm[0], -0.5 * eps * eps * arm[1]
    gd0 = -eps * ed * arm[0] - 0.5 * eps * eps * arm[2]
    gd1 = -eps * ed * arm[1] - 0.5 * eps * eps * arm[3]
    gdd0 = -(ed * ed + eps * edd) * arm[0] - 2.0 * eps * ed * arm[2] - 0.5 * eps * eps * arm[4]
    gdd1 = -(ed * ed + eps * edd) * arm[1] - 2.0 * eps * ed * arm[3] - 0.5 * eps * eps * arm[5]
    for m in range(2):
        i = 2 + m
        Rt0, Rt1 = Tb[i, 2], Tb[i, 3]
        c = Rt0 * g0 + Rt1 * g1
        cd = Tb_d[i, 2] * g0 + Tb_d[i, 3] * g1 + Rt0 * gd0 + Rt1 * gd1
        cdd = (Tb_dd[i, 2] * g0 + Tb_dd[i, 3] * g1 + 2.0 * (Tb_d[i, 2] * gd0 + Tb_d[i, 3] * gd1)
               + Rt0 * gdd0 + Rt1 * gdd1)
        if on[2]:
            for j in range(r):
                f2[j] -= M[j, i] * cdd + Ck[j, i] * cd + Kk[j, i] * c
        if on[3]:   # eps1 (R^T arm) . r1_tip, r1 = -res1
            rz[2] -= eps * (Rt0 * arm[0] + Rt1 * arm[1]) * res1[i]
