"""One flexible link: assembly of its elements in the link frame, and its reduced basis.

A link of length L from its frame origin (x = 0) to x = L is meshed with equal Timoshenko elements;
link DOFs are node-major [u v th k] per node. `assemble_link` returns the constant matrices of
the moving-frame equations (the time-varying ones are these times w, e, w^2, ax, ay):
  mass M, elastic stiffness K, translational mass Mt (centripetal -w^2 Mt), skew coupling S
  (Coriolis 2 w S, tangential e S), rigid-motion load vectors, geometric-stiffness pieces.
`link_basis` gives q = Phi [b; eta]: the link's boundary translations b kept as coordinates
(they are tied to the neighbours), the rest either kept (full model) or reduced to
Craig-Bampton fixed-interface modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import element as el
from . import matrices as mx
from .terms import Terms


@dataclass(frozen=True)
class Link:
    """Assembled constant matrices of one link (all in link DOFs)."""

    length: float
    n_elements: int
    M: np.ndarray
    K: np.ndarray
    Mt: np.ndarray
    S: np.ndarray
    loads: dict[str, np.ndarray]        # 'u','v','ux','vx','th'
    constraints: np.ndarray             # rows C with C q = 0 (Euler-Bernoulli when shear is off)
    axial_stiffness: float
    mass_per_length: float
    geometric: np.ndarray               # (n_e + 2, n, n): pieces multiplying N_left_e, rho A ax, rho A w^2
    axial_load_left: dict[str, np.ndarray]   # (n_e,) consistent axial load at each element's left node
    shear_flexibility: float = 0.0           # phi of the elements' interpolation

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def element_length(self) -> float:
        return self.length / self.n_elements


def dof(node: int, name: str) -> int:
    """Index of a nodal DOF ('u', 'v', 'th', 'k') of a link."""
    return el.DOFS_PER_NODE * node + {"u": el.U, "v": el.V, "th": el.TH, "k": el.K}[name]


def element_dofs(e: int) -> np.ndarray:
    """Link DOFs of element e, in element order."""
    return np.array([dof(e + node, name) for name, node in el.DOFS])


def assemble_link(section: mx.Section, length: float, n_elements: int, terms: Terms,
                  end_masses: tuple[float, float] = (0.0, 0.0)) -> Link:
    """Assemble a link's matrices; point masses at x = 0 and x = L when lumped_mass is on."""
    Le = length / n_elements
    n = el.DOFS_PER_NODE * (n_elements + 1)
    M, K, Mt, S = (np.zeros((n, n)) for _ in range(4))
    loads = {k: np.zeros(n) for k in ("u", "v", "ux", "vx", "th")}
    constraints, geometric = [], []
    left = {k: np.zeros(n_elements) for k in loads}
    linear, quadratic = np.zeros((n, n)), np.zeros((n, n))
    phi = mx.shear_flexibility(section, terms.shear)
    Me = mx.mass(section, Le, terms.rotary_inertia, phi)
    Ke = mx.stiffness(section, Le, terms.shear, phi)
    Mte, Se = mx.translational_mass(section, Le, phi), mx.skew_coupling(section, Le, phi)
    G0, G1, G2 = mx.geometric_stiffness(Le, phi)
    for e in range(n_elements):
        d = element_dofs(e)
        ix = np.ix_(d, d)
        M[ix] += Me
        K[ix] += Ke
        Mt[ix] += Mte
        S[ix] += Se
        for name, f in mx.inertia_loads(section, Le, e * Le, terms.rotary_inertia, phi).items():
            loads[name][d] += f
            left[name][e] = f[0]
        if not terms.shear:  # Euler-Bernoulli limit: no shear strain in any element
            row = np.zeros(n)
            row[d] = el.mean_shear_strain(Le)
            constraints.append(row)
        # N0(x0 + s) = N_left - int_0^s p, axial load p = rho A (w^2 (x0 + s) - ax)
        Gfull = np.zeros((n, n))
        Gfull[ix] = G0
        geometric.append(Gfull)
        linear[ix] += G1
        quadratic[ix] -= e * Le * G1 + 0.5 * G2
    if terms.lumped_mass:
        for node, m in ((0, end_masses[0]), (n_elements, end_masses[1])):
            iu, iv, x = dof(node, "u"), dof(node, "v"), node * Le
            for A in (M, Mt):
                A[iu, iu] += m
                A[iv, iv] += m
            S[iv, iu] += m
            S[iu, iv] -= m
            loads["u"][iu] += m
            loads["v"][iv] += m
            loads["ux"][iu] += m * x
            loads["vx"][iv] += m * x
    # geometric pieces: [N_left_0 .. N_left_{n_e-1}] then the rho A ax and rho A w^2 parts
    geometric += [linear, quadratic]
    return Link(length, n_elements, M, K, Mt, S, loads,
                np.array(constraints).reshape(-1, n), section.axial_stiffness,
                section.mass_per_length, np.array(geometric), left, phi)


def null_space(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the null space of A, from its SVD (numpy's, so that building a link
    does not load scipy)."""
    _, s, vh = np.linalg.svd(A, full_matrices=True)
    tol = max(A.shape) * np.finfo(float).eps * (s.max() if s.size else 0.0)
    return vh[int(np.sum(s > tol)):].T.copy()


def largest_modes(A: np.ndarray, B: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The `count` largest eigenvalues mu of A x = mu B x (A symmetric, B symmetric definite),
    ascending, and their B-orthonormal eigenvectors: with B = L L^T, the symmetric problem
    L^-1 A L^-T y = mu y, x = L^-T y (numpy's, so that building a link does not load scipy)."""
    L = np.linalg.cholesky(B)
    Linv_A = np.linalg.solve(L, A)
    C = np.linalg.solve(L, Linv_A.T).T
    mu, Y = np.linalg.eigh((C + C.T) / 2)
    return mu[len(A) - count:], np.linalg.solve(L.T, Y[:, len(A) - count:])


def link_basis(link: Link, clamped: list[int], boundary: list[int], modes: int | None = None) -> np.ndarray:
    """Phi with q = Phi [b; eta]: b = the boundary DOFs (identity rows), clamped DOFs zero.

    modes = None or negative, or at least the number of interior DOFs, keeps every DOF (full FE);
    otherwise the static constraint modes of b and that many fixed-interface modes are kept
    (Craig-Bampton; modes = 0 is Guyan's static condensation).
    """
    n = link.n_dof
    interior = [i for i in range(n) if i not in clamped and i not in boundary]
    nb = len(boundary)
    # coordinates [b; p] before any constraint
    P = np.zeros((n, nb + len(interior)))
    P[boundary, np.arange(nb)] = 1.0
    P[interior, nb + np.arange(len(interior))] = 1.0
    if link.constraints.size:
        C = link.constraints @ P
        Cb, Ci = C[:, :nb], C[:, nb:]
        null = null_space(Ci)
        particular = -np.linalg.lstsq(Ci, Cb, rcond=None)[0]
        if nb and np.abs(C @ np.vstack([np.eye(nb), particular])).max() > 1e-9 * max(1.0, np.abs(C).max()):
            raise ValueError("boundary translations over-constrained by the Euler-Bernoulli constraint")
        P = P @ np.block([[np.eye(nb), np.zeros((nb, null.shape[1]))], [particular, null]])
    if modes is None or modes < 0 or modes >= P.shape[1] - nb:
        return P
    Kp, Mp = P.T @ link.K @ P, P.T @ link.M @ P
    Kii, Kib, Mii = Kp[nb:, nb:], Kp[nb:, :nb], Mp[nb:, nb:]
    static = -np.linalg.solve(Kii, Kib)
    # lowest modes as the largest 1/w^2 of (M, K): K is definite, M may not be (massless shear
    # modes when rotary inertia is off)
    m = len(Kii)
    fixed = largest_modes(Mii, Kii, modes)[1] if modes > 0 else np.zeros((m, 0))
    R = np.block([[np.eye(nb), np.zeros((nb, modes))], [static, fixed]])
    return P @ R
