"""The KED system equations in the independent coordinates Q (docs/models.md), in plain numpy.

Owns the assembly of the links' moving-frame equations through their transformations T_k(t) and
the platform's Newton-Euler equations (dynamic condition, through its kinetic energy): virtual
work with q = T Q gives
  T^T M T Q'' + T^T (2 M T' + C T) Q' + T^T (M T'' + C T' + K T) Q = T^T f,
assembled for a chunk of time steps at once (`system_equations`, `scatter`); the inverse of the
effective matrices by their arrow structure (`arrow_inverse`: the chains couple only through z);
and the quasi-static solution's axial forces, the check of `axial_force.axial_forces`. The
compiled time loop (`ked_method.time_loop`) evaluates the same equations per step; this is its
reference (`simulation.reference_time_loop`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import moving_frame as mf
from .axial_force import axial_forces
from .constraints import frame_motion, transformation
from .layout import LinkModel, RobotModel, link_groups
from .servo import add_servo

if TYPE_CHECKING:
    from planar_robot.kinematics import RigidMotion


def system_equations(model: RobotModel, motion: RigidMotion, idx: np.ndarray, static: bool = False,
                     servo_load: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K (n, N, N) and f (n, N) of the robot at the time indices idx.

    static=True gives the quasi-static problem (K and f only, no frame rates; its solution's axial
    forces are the check of `axial_forces`). With servo drives, their terms (`servo.add_servo`;
    servo_load: their feedforward (n, 3) at idx, None: zero)."""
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
    if model.servo is not None:
        add_servo(model, C, K, f, servo_load)
    return M, C, K, f


def mass_diagonal(model: RobotModel, motion: RigidMotion, idx: np.ndarray) -> np.ndarray:
    """The diagonal (n, N) of `system_equations`' M at the time indices idx, without the rest of
    the system (the frames' angles and T only: diag T^T M_k T per link, the platform's mass on z)."""
    diagonal = np.zeros((len(idx), model.size))
    for group in link_groups(model):
        a, w, e, *_ = frame_motion(group, motion, idx, model.gravity)
        T = transformation(group, motion, idx, a, w, e)[0]
        block = np.einsum("nrc,nrc->nc", T, group[0].reduced.M @ T)   # diag T^T M T
        for j, lm in enumerate(group):
            diagonal[:, lm.columns] += block[j * len(idx):(j + 1) * len(idx)]
    diagonal[:, model.z_columns] += model.platform_mass
    return diagonal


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


def quasi_static_axial_forces(model: RobotModel, motion: RigidMotion, idx: np.ndarray,
                              frames: list[tuple[np.ndarray, ...]]) -> list[np.ndarray]:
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
