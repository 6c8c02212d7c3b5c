"""The forcing of the second pass of `ked2`: its terms and the constant arrays the compiled loop uses.

The per-step evaluation is `quadratic_forcing` of the compiled time loop (`ked_method/time_loop.pyx`).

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

- on a leg with a rigid passive link (no strain terms there), the rigid length carried to second
  order: the elbow's offset along the link sigma = s1^2 / (2L) (s1 = v_t1 - v_r1; with
  foreshortening) plus e_p . c (with platform kinematics), f2 -= M c'' + C c' + K c on both links at
  the elbow; the axial constraint force beyond the rigid motion's, Lambda1 - N0_mean, on the link's
  rotation (with axial force on the slope); the platform's curvature also times Lambda1 (with
  constraint curvature): `second_order.rigid_leg_terms` derives them.

Each term has its `[ked]` switch (read by `ked2` only), in `terms.SECOND_ORDER_TERMS` order:
foreshortening, axial_force_on_slope, platform_kinematics, constraint_curvature. The plain numpy
evaluation of the same terms over a whole history is `ked_method.second_order` (the tests' check).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .second_order import strain_rows
from .terms import SECOND_ORDER_TERMS  # noqa: F401 (the order of the switches)


@lru_cache(maxsize=16)
def quadratic_constants(model) -> tuple:
    """Constant arrays of the forcing, per link padded to the largest: the rows giving u' and v' at
    every Gauss point from the link's reduced coordinates, the Gauss weights (times the element
    length), the element of each point, and s, x0 s + s^2/2 (s from the element's left node, for
    N0 inside the element) -- `second_order.strain_rows` of each link; then EA and rho A per link
    (cached per model). The kernel passes the term switches beside them."""
    rows = [strain_rows(lm.reduced) for lm in model.links]
    r_max = max(lm.reduced.size for lm in model.links)
    n_links, n_gp = len(rows), len(rows[0].weight)
    Du, Dv = np.zeros((n_links, n_gp, r_max)), np.zeros((n_links, n_gp, r_max))
    for k, (lm, rk) in enumerate(zip(model.links, rows)):
        Du[k, :, :lm.reduced.size], Dv[k, :, :lm.reduced.size] = rk.du, rk.dv
    stack = lambda name: np.array([getattr(rk, name) for rk in rows], float)  # noqa: E731
    return (Du, Dv, stack("weight"), rows[0].element.astype(np.int64), stack("s"), stack("load_arm"),
            stack("axial_stiffness"), stack("mass_per_length"))
