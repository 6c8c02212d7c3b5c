"""The cubic forcing of the third order that the quadratic terms do not give (docs/models.md): the
Green strain's quartic membrane energy, for the series' ratio of ked's estimate
(`ked_method.estimate.series_ratio`).

The axial strain energy 1/2 int EA eps^2 with the Green strain eps = u' + v'^2 / 2 is
1/2 int EA (u'^2 + u' v'^2 + v'^4 / 4). Its cubic part, 1/2 int EA u' v'^2, gives `ked2`'s quadratic
terms (foreshortening g_u = int EA v'^2 / 2 Nu'^T and the axial force on the slope
g_v = int EA u' v' Nv'^T, `second_order`); its quartic part, 1/8 int EA v'^4, gives the internal force

    g_C = int EA v1'^3 / 2 Nv'^T dx

on the transverse DOFs, cubic in the first order: the C(Q1, Q1, Q1) of the third order's forcing
L Q3 = 2 B(Q1, Q2) + C(Q1, Q1, Q1) (`ked_method.estimate`). With the polarised 2 B(Q1, Q2) alone,
the third order's membrane force is EA u2' v1' where the beam's is EA (u2' + v1'^2 / 2) v1', the
second-order axial force on the first-order slope.

Only this term of C is taken: the others (the platform kinematics' and a rigid link's rotation
expanded to third order, the Kelvin-Voigt damping's cubic part EA beta (v' v'') v') are left out.
It is on where the model keeps both membrane terms (`[ked] foreshortening` and
`axial_force_on_slope`), the energy they come from.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .constraints import frame_motion, transformation
from .layout import FLEXIBLE_KINDS, link_groups
from .second_order import link_states, strain_rows

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion

    from .layout import RobotModel



def quartic_membrane(rows, slope: np.ndarray) -> np.ndarray:
    """g_C (n, r) = int EA v'^3 / 2 Nv'^T, from the slopes v' (n, g) at the Gauss points of `rows`
    (`second_order.StrainRows`)."""
    return (rows.axial_stiffness * rows.weight * 0.5 * slope**3) @ rows.dv


def membrane_cubic_forcing(model: RobotModel, motion: RigidMotion, Q: np.ndarray, V: np.ndarray,
                           A: np.ndarray) -> np.ndarray:
    """-sum_k T_k^T g_C,k (n, N) at every instant of `motion` from the first-order states Q, Q', Q''
    (n, N) there, in the independent coordinates (the sign of `second_order.second_order_forcing`:
    a forcing on the right-hand side); zero unless both membrane terms are on."""
    n = len(Q)
    f = np.zeros((n, model.size))
    if not (model.terms.foreshortening and model.terms.axial_force_on_slope):
        return f
    idx = np.arange(n)
    for group in link_groups(model):
        if group[0].kind not in FLEXIBLE_KINDS:
            continue
        a, w, e, _, _ = frame_motion(group, motion, idx, model.gravity)
        T, Td, Tdd = transformation(group, motion, idx, a, w, e)
        rows = strain_rows(group[0].reduced)
        y = link_states(group, T, Td, Tdd, Q, V, A)[0]
        load = -np.einsum("nrc,nr->nc", T, quartic_membrane(rows, y @ rows.dv.T))
        for j, lm in enumerate(group):
            f[:, lm.columns] += load[j * n:(j + 1) * n]
    return f
