"""Element matrices of the Timoshenko element in a moving frame (Gauss quadrature).

Owns the section data and, per element of length L starting at x0 on its link:
mass (distributed and rotary inertia), stiffness (axial, bending, shear), the skew coupling
int rho A (Nv^T Nu - Nu^T Nv) behind the Coriolis and tangential terms, the translational mass
behind the centripetal term, the rigid-body inertia load vectors, and the geometric stiffness
int N0 v'^T v' for an axial force N0 varying quadratically over the element (as the axial
inertia load of a rigid motion makes it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import element as el

_XI, _W = np.polynomial.legendre.leggauss(8)
XI = (_XI + 1) / 2  # Gauss points on [0, 1]; exact to degree 15
W = _W / 2


@dataclass(frozen=True)
class Section:
    """Beam section per unit length: rho A, rho I, EA, EI, kappa G A."""

    mass_per_length: float
    rotary_inertia_per_length: float
    axial_stiffness: float
    bending_stiffness: float
    shear_stiffness: float


def _integrate(A: np.ndarray, B: np.ndarray, L: float, weight: np.ndarray | None = None) -> np.ndarray:
    """int_0^L A^T diag(weight) B dx for shape rows sampled at the Gauss points."""
    w = W * L if weight is None else W * L * weight
    return A.T @ (w[:, None] * B)


def shear_flexibility(section: Section, shear: bool = True) -> float:
    """phi = EI / (kappa G A), the element's shear parameter (0: constant shear strain)."""
    return section.bending_stiffness / section.shear_stiffness if shear else 0.0


def mass(section: Section, L: float, rotary_inertia: bool = True, phi: float = 0.0) -> np.ndarray:
    """Consistent mass: int rho A (Nu^T Nu + Nv^T Nv) + int rho I Nth^T Nth."""
    M = translational_mass(section, L, phi)
    if rotary_inertia:
        Nth = el.shape_th(XI, L)
        M = M + section.rotary_inertia_per_length * _integrate(Nth, Nth, L)
    return M


def translational_mass(section: Section, L: float, phi: float = 0.0) -> np.ndarray:
    """int rho A (Nu^T Nu + Nv^T Nv): the mass and, times -w^2, the centripetal softening."""
    Nu, Nv = el.shape_u(XI, L), el.shape_v(XI, L, phi)
    return section.mass_per_length * (_integrate(Nu, Nu, L) + _integrate(Nv, Nv, L))


def stiffness(section: Section, L: float, shear: bool = True, phi: float = 0.0) -> np.ndarray:
    """int (EA u'^2 + EI th'^2 + kappa G A g^2) dx as a matrix (no shear term when shear is off)."""
    du, dth = el.shape_u_dx(XI, L), el.shape_th_dx(XI, L)
    K = section.axial_stiffness * _integrate(du, du, L) + section.bending_stiffness * _integrate(dth, dth, L)
    if shear:
        g = el.shape_g(XI, L, phi)
        K = K + section.shear_stiffness * _integrate(g, g, L)
    return K


def skew_coupling(section: Section, L: float, phi: float = 0.0) -> np.ndarray:
    """S = int rho A (Nv^T Nu - Nu^T Nv); Coriolis 2 w S (on q'), tangential e S (on q)."""
    Nu, Nv = el.shape_u(XI, L), el.shape_v(XI, L, phi)
    P = _integrate(Nv, Nu, L)
    return section.mass_per_length * (P - P.T)


def inertia_loads(section: Section, L: float, x0: float, rotary_inertia: bool = True,
                  phi: float = 0.0) -> dict[str, np.ndarray]:
    """Load vectors of the rigid motion: the load is -(ax u + ay v - w^2 ux + e vx + e th)."""
    Nu, Nv, Nth = el.shape_u(XI, L), el.shape_v(XI, L, phi), el.shape_th(XI, L)
    x = x0 + XI * L
    rA = section.mass_per_length
    wL = W * L
    loads = {
        "u": rA * wL @ Nu,          # times ax
        "v": rA * wL @ Nv,          # times ay
        "ux": rA * (wL * x) @ Nu,   # times -w^2
        "vx": rA * (wL * x) @ Nv,   # times e
        "th": np.zeros(8),          # times e
    }
    if rotary_inertia:
        loads["th"] = section.rotary_inertia_per_length * wL @ Nth
    return loads


def geometric_stiffness(L: float, phi: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """int N0 v'^T v' for N0 quadratic in s = x - x0 over the element: the matrices multiplying
    the constant, linear and quadratic parts, int s^j v'^T v' ds (j = 0, 1, 2)."""
    dv = el.shape_v_dx(XI, L, phi)
    s = XI * L
    return _integrate(dv, dv, L), _integrate(dv, dv, L, s), _integrate(dv, dv, L, s * s)
