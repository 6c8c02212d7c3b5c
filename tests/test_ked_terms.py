"""Every linear coupling term of the KED model against an independent reference (issue 9).

The KED equations of the robot are Lagrange's equations of the exact kinetic energy of the model's
displacement field, r = O + R(a) ([x, 0] + N Phi T(t) Q) for every material point, plus the
elastic energy and the Rayleigh damping. `ked_field` builds that field from the shape functions and
T(t) alone, with every time derivative a finite difference at fixed Q, so each term of
`system_equations` is checked against a reference that does not share its algebra:
- M against sum m A^T A (distributed and rotary inertia, lumped masses, the platform);
- the velocity matrix against 2 sum m A^T A' plus the damping beta T^T K T: this is the Coriolis
  term 2 w S and the 2 M T' term of the time-varying transformation;
- the stiffness matrix against the elastic T^T K T, sum m A^T A'' and beta T^T K T': the
  centripetal -w^2 Mt, tangential e S, M T'' and C T' terms;
- f against -sum m A^T r0'': the rigid-body inertia loads (ax, ay, w^2, e; rotary e).
The geometric stiffness K_g(N0) = sum T^T (int N0 v'^T v') T is checked against the axial force of
the rigid motion by Newton-Euler from the platform's end (`ked_field.rigid_axial_forces`), and on
a single link by `test_ked_element` (the Southwell coefficient of a rotating beam, the spin-up). The sign-flip table of issue 9 records which
test fails for a flip of each term.
"""

import numpy as np
import pytest

import ked_field as kf
from ked_method.assembly import system_equations
from ked_method.layout import build_robot
from ked_method.terms import Terms
from planar_robot import paper_case
from planar_robot.kinematics import commanded_motion

INSTANTS = np.array([0.3, 0.77, 1.2])  # in the ramp and on the circle
RTOL = 1e-6  # finite differences of the reference (measured: 1e-8 of each matrix's largest entry)


def relative_error(model_value: np.ndarray, reference: np.ndarray) -> float:
    return float(np.abs(model_value - reference).max() / np.abs(reference).max())


@pytest.mark.parametrize("modes, terms", [
    (2, Terms(geometric_stiffness=False)),                       # the default reduced basis
    (-1, Terms(geometric_stiffness=False)),                      # the full FE model
    (2, Terms(geometric_stiffness=False, shear=False, rotary_inertia=False, lumped_mass=False)),
])
def test_system_equations_are_those_of_the_exact_kinetic_energy(modes, terms):
    sc = paper_case().with_values({"damping.stiffness_proportional": 0.0})
    model = build_robot(sc, terms, modes)
    motion = commanded_motion(sc, INSTANTS)
    idx = np.arange(len(INSTANTS))
    M, C, K, f = system_equations(model, motion, idx)
    _, _, K_elastic, _ = system_equations(model, motion, idx, static=True)
    M_ref, G_ref, K_ref, f_ref = kf.exact_inertia(sc, model, INSTANTS)
    assert relative_error(M, M_ref) < RTOL
    assert relative_error(C, G_ref) < RTOL              # Coriolis 2 w S, 2 M T'
    assert relative_error(K - K_elastic, K_ref) < RTOL  # centripetal, tangential, M T''
    assert relative_error(f, f_ref) < RTOL              # rigid-body inertia loads


def test_rotary_inertia_terms_are_those_of_the_exact_kinetic_energy():
    # rho I / rho A = h^2 / 12 makes the section rotation's share of M and f a few 1e-6 of their
    # largest entries: compared on its own, as the difference with the term switched off
    sc = paper_case().with_values({"damping.stiffness_proportional": 0.0})
    motion = commanded_motion(sc, INSTANTS)
    idx = np.arange(len(INSTANTS))
    parts = []
    for rotary in (True, False):
        model = build_robot(sc, Terms(geometric_stiffness=False, rotary_inertia=rotary), 2)
        parts.append((system_equations(model, motion, idx), kf.exact_inertia(sc, model, INSTANTS)))
    (on, on_ref), (off, off_ref) = parts
    # M, the velocity matrix, f; the stiffness-like part (4e-4 of K's inertia part) is within the
    # reference's finite-difference error there
    for j in (0, 1, 3):
        assert relative_error(on[j] - off[j], on_ref[j] - off_ref[j]) < RTOL, j


def test_damping_terms_are_beta_k_on_the_elastic_rates():
    # the Rayleigh force sum T^T beta K (T Q' + T' Q): C T on Q', C T' on Q
    sc = paper_case()
    terms = Terms(geometric_stiffness=False)
    model = build_robot(sc, terms, 2)
    undamped = build_robot(sc.with_values({"damping.stiffness_proportional": 0.0}), terms, 2)
    motion = commanded_motion(sc, INSTANTS)
    idx = np.arange(len(INSTANTS))
    _, C, K, _ = system_equations(model, motion, idx)
    _, C0, K0, _ = system_equations(undamped, motion, idx)
    C_ref, K_ref = kf.exact_damping(sc, model, INSTANTS)
    assert relative_error(C - C0, C_ref) < RTOL
    assert relative_error(K - K0, K_ref) < RTOL


# The robot with its motors locked is statically determinate, so the quasi-static axial force the
# model takes for K_g is the rigid Newton-Euler one: exactly with the full FE model; the reduced
# basis's quasi-static solution is off by 0.13 % of the largest entry (measured).
@pytest.mark.parametrize("modes, tol", [(-1, 1e-8), (2, 3e-3)])
def test_geometric_stiffness_of_the_rigid_motions_axial_force(modes, tol):
    sc = paper_case()
    motion = commanded_motion(sc, INSTANTS)
    idx = np.arange(len(INSTANTS))
    with_kg = build_robot(sc, Terms(), modes)
    without = build_robot(sc, Terms(geometric_stiffness=False), modes)
    K_g = system_equations(with_kg, motion, idx)[2] - system_equations(without, motion, idx)[2]
    assert relative_error(K_g, kf.geometric_stiffness_reference(sc, with_kg, INSTANTS)) < tol
