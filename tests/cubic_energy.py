"""Test helper: ked2's static second-order forcing of a frozen robot against minus the gradient of
the cubic part of its potential energy (test_ked2, test_ked_rigid_links): the energy written with
the exact kinematics of the platform and the rigid links (`potential`), at one random first-order
state Q1 (the platform's part set to a size that bends the links)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from ked_method import link as lk
from ked_method import second_order as so
from ked_method.constraints import J, frame_motion, transformation
from ked_method.layout import link_groups


def first_order_state(model) -> np.ndarray:
    """A fixed random Q1 (2e-4 per coordinate; z = (2e-3 m, -1e-3 m, 0.02 rad))."""
    Q1 = 2e-4 * np.random.default_rng(1).standard_normal(model.size)
    Q1[model.z_columns] = [2e-3, -1e-3, 0.02]
    return Q1


def forcing_and_cubic_gradient(model, frozen, Q1: np.ndarray, potential: Callable, lam: float
                               ) -> tuple[np.ndarray, np.ndarray]:
    """(f2, -grad of the cubic part of potential at Q1): the second pass's forcing with no rates,
    and the even part in lam of grad Pi(lam Q1) / lam^2, the gradient by complex steps."""
    zero = np.zeros((1, model.size))
    f2 = so.second_order_forcing(model, frozen, Q1[None], zero, zero)[0]
    d = 1e-30

    def grad(Q):
        return np.array([potential(model, frozen, Q + 1j * d * np.eye(model.size)[j]).imag / d
                         for j in range(model.size)])

    return f2, -(grad(lam * Q1) + grad(-lam * Q1)) / (2 * lam**2)


def potential(model, motion, Q: np.ndarray) -> complex:
    """Elastic energy of the frozen robot, exact in the kinematics of its rigid links and platform:
    sum over flexible links of 1/2 y^T K y + 1/2 int EA u' v'^2 (Green's axial strain), y = T Q plus
    the exact offsets: a passive link's tip R_p^T (R(eps) - I - eps J)(C_j - P), an active link
    on a rigid link its tip R_a^T (d_B - d_B,lin) with the exact elbow
    d_B = e_p (e_p . d_C + L - sqrt(L^2 - s^2)) + n_p nu, s = n_p . d_C - nu, d_C the exact platform
    joint; a rigid link has none. Complex-safe (complex-step derivatives)."""
    xi, wq = np.polynomial.legendre.leggauss(5)
    xi, wq = (xi + 1) / 2, wq / 2
    idx = np.array([0])
    z = model.z_columns
    eps = Q[z[2]]
    rot = np.array([[np.cos(eps) - 1, -np.sin(eps)], [np.sin(eps), np.cos(eps) - 1]])
    total = 0.0
    for group in link_groups(model):
        if group[0].kind == "rigid":
            continue
        a, w, e, _, _ = frame_motion(group, motion, idx, model.gravity)
        T = transformation(group, motion, idx, a, w, e)[0]
        rl = group[0].reduced
        link = rl.link
        Le = link.element_length
        for lm, Tk, ak in zip(group, T, a):
            y = Tk @ Q[lm.columns]
            R = np.array([[np.cos(ak), -np.sin(ak)], [np.sin(ak), np.cos(ak)]])
            arm = motion.vertex[0, lm.chain] - motion.pose[0, :2]
            joint_lin = Q[z[:2]] + eps * J @ arm
            joint = Q[z[:2]] + rot @ arm
            if lm.kind in ("passive", "pinned"):
                y = y + np.concatenate([[0, 0], R.T @ (joint - joint_lin), np.zeros(len(y) - 4)])
            if lm.kind == "active_on_rigid":
                b = motion.beta[0, lm.chain]
                e_p, n_p = np.array([np.cos(b), np.sin(b)]), np.array([-np.sin(b), np.cos(b)])
                L = next(x.reduced.link.length for x in model.links if x.chain == lm.chain and x.kind == "rigid")
                nu = Q[lm.boundary_columns[0]]
                s = n_p @ joint - nu
                exact = e_p * (e_p @ joint + L - np.sqrt(L**2 - s**2)) + n_p * nu
                lin = e_p * (e_p @ joint_lin) + n_p * nu
                y = y + np.concatenate([R.T @ (exact - lin), np.zeros(len(y) - 2)])
            total = total + 0.5 * y @ rl.K @ y
            q = rl.Phi @ y
            for el_ in range(link.n_elements):
                qe = q[lk.element_dofs(el_)]
                du = lk.el.shape_u_dx(xi, Le) @ qe
                dv = lk.el.shape_v_dx(xi, Le, link.shear_flexibility) @ qe
                total = total + 0.5 * link.axial_stiffness * np.sum(wq * Le * du * dv**2)
    return total
