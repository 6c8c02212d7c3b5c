"""The linearised equations of one link in its moving (nominal rigid-motion) frame.

For a link with basis q = Phi y and frame motion (w, e, ax, ay) -- angular velocity and
acceleration, origin acceleration in the link frame -- this gives, batched over time,
  M y'' + (C + G) y' + (K + K_c) y = f
with G = 2 w S (Coriolis), K_c = -w^2 Mt (centripetal) + e S (tangential) + K_g (geometric,
from the axial force N0 of the rigid motion: N_left per element from a quasi-static solution,
then N0 inside each element from the axial inertia load),
f = -(ax F_u + ay F_v - w^2 F_ux + e F_vx + e F_th) (rigid-body inertia loads),
C = beta K + alpha M (Rayleigh, on the elastic stiffness).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .link import Link, dof
from .terms import Terms


@dataclass(frozen=True)
class ReducedLink:
    """A link's matrices projected on its basis Phi (columns [b; eta])."""

    Phi: np.ndarray
    M: np.ndarray
    K: np.ndarray
    Mt: np.ndarray
    S: np.ndarray
    loads: dict[str, np.ndarray]
    mass_per_length: float
    geometric: np.ndarray        # (n_e + 2, r, r): times N_left_e, rho A ax, rho A w^2
    axial_rows: np.ndarray       # (n_e, r): EA (u_{e+1} - u_e) / L_e
    axial_load_rows: dict[str, np.ndarray]  # (n_e,): the consistent load at each left node
    link: Link                   # the unreduced link (its mesh and section)

    @property
    def size(self) -> int:
        return self.Phi.shape[1]


def reduce_link(link: Link, Phi: np.ndarray) -> ReducedLink:
    """Project a link's matrices on q = Phi y."""
    P = Phi
    proj = lambda A: P.T @ A @ P  # noqa: E731
    n_e, Le = link.n_elements, link.element_length
    rows = np.zeros((n_e, link.n_dof))
    for e in range(n_e):
        rows[e, dof(e + 1, "u")], rows[e, dof(e, "u")] = link.axial_stiffness / Le, -link.axial_stiffness / Le
    return ReducedLink(P, proj(link.M), proj(link.K), proj(link.Mt), proj(link.S),
                       {k: P.T @ f for k, f in link.loads.items()}, link.mass_per_length,
                       np.einsum("ia,nij,jb->nab", P, link.geometric, P),
                       rows @ P, dict(link.axial_load_left), link)


def rigid_coefficients(w: np.ndarray, e: np.ndarray, ax: np.ndarray, ay: np.ndarray) -> dict[str, np.ndarray]:
    """Time coefficients of the load vectors: f = -sum coefficient * F."""
    return {"u": ax, "v": ay, "ux": -w**2, "vx": e, "th": e}


def inertia_load(rl: ReducedLink, w: np.ndarray, e: np.ndarray, ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    """Rigid-body inertia load f(t), shape (n, r)."""
    c = rigid_coefficients(w, e, ax, ay)
    return -sum(np.outer(c[k], rl.loads[k]) for k in rl.loads)


def axial_force(rl: ReducedLink, y_static: np.ndarray, w: np.ndarray, e: np.ndarray,
                ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    """N0 at the left node of every element, (n, n_e), from a quasi-static solution y_static (n, r).

    For a linear bar element under consistent loads, N_left = EA u' + (its load at the left node)
    is exact."""
    c = rigid_coefficients(w, e, ax, ay)
    N0 = y_static @ rl.axial_rows.T
    for k, left in rl.axial_load_rows.items():  # element load f = -c F
        N0 = N0 - np.outer(c[k], left)
    return N0


def geometric_coefficients(rl: ReducedLink, N_left: np.ndarray, w: np.ndarray, ax: np.ndarray) -> np.ndarray:
    """Time coefficients (n, n_e + 2) of the geometric-stiffness pieces."""
    return np.column_stack([N_left, rl.mass_per_length * ax, rl.mass_per_length * w**2])


def link_equations(rl: ReducedLink, terms: Terms, w: np.ndarray, e: np.ndarray, ax: np.ndarray,
                   ay: np.ndarray, alpha: float, beta: float, N0: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M (r, r), C + G (n, r, r), K + K_c (n, r, r), f (n, r) of the link along the frame motion."""
    n = len(w)
    C = np.broadcast_to(beta * rl.K + alpha * rl.M, (n,) + rl.K.shape).copy()
    K = np.broadcast_to(rl.K, (n,) + rl.K.shape).copy()
    if terms.coriolis:
        C += 2 * w[:, None, None] * rl.S
    if terms.centripetal:
        K -= (w**2)[:, None, None] * rl.Mt
    if terms.tangential:
        K += e[:, None, None] * rl.S
    if terms.geometric_stiffness and N0 is not None:
        K += np.einsum("nk,kab->nab", geometric_coefficients(rl, N0, w, ax), rl.geometric)
    return rl.M, C, K, inertia_load(rl, w, e, ax, ay)


def link_residual_of(rl: ReducedLink, terms: Terms, w: np.ndarray, e: np.ndarray, ax: np.ndarray, ay: np.ndarray,
                     alpha: float, beta: float, N0: np.ndarray | None, y: np.ndarray, y_d: np.ndarray,
                     y_dd: np.ndarray) -> np.ndarray:
    """f - M y'' - (C + G) y' - (K + K_c) y (n, r) of `link_equations` at the states y, y', y''
    (n, c; rl's matrices (r, c): on another basis's coordinates, `truncation.operators_on_basis`),
    the time-varying parts applied to the states rather than formed as (n, r, c) matrices (the
    same sums in another order: equal to the last bits)."""
    acting = y_dd @ rl.M.T + y_d @ (beta * rl.K + alpha * rl.M).T + y @ rl.K.T
    if terms.coriolis:
        acting += 2 * w[:, None] * (y_d @ rl.S.T)
    if terms.centripetal:
        acting -= (w**2)[:, None] * (y @ rl.Mt.T)
    if terms.tangential:
        acting += e[:, None] * (y @ rl.S.T)
    if terms.geometric_stiffness and N0 is not None:  # sum_k g_k (G_k y): products small enough for one BLAS thread
        g = geometric_coefficients(rl, N0, w, ax)
        for k, G in enumerate(rl.geometric):
            acting += g[:, k, None] * (y @ G.T)
    return inertia_load(rl, w, e, ax, ay) - acting
