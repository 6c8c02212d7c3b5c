"""The KED Timoshenko element and a single link in a moving frame, against analytic results.

Static cantilever (Timoshenko's formulas), natural frequencies of cantilever and simply supported
Timoshenko beams (frequency equations solved numerically here), mesh convergence, energy
conservation in free vibration, the rotating beam (Southwell coefficient, spin-up).
"""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from ked_method import link as lk
from ked_method import matrices as mx
from ked_method import moving_frame as mf
from ked_method import newmark
from ked_method.terms import Terms

L = 0.2
DEFAULT_ELEMENTS = 4  # the scenario's default elements_per_link


def steel_section(slenderness: float) -> mx.Section:
    """3 mm wide steel beam of length L with L / h = slenderness (h in the plane of bending)."""
    h, b, E, nu, rho = L / slenderness, 0.003, 2.1e11, 0.3, 7800.0
    A, I = b * h, b * h**3 / 12
    kappa = 10 * (1 + nu) / (12 + 11 * nu)
    return mx.Section(rho * A, rho * I, E * A, E * I, kappa * E / (2 * (1 + nu)) * A)


def clamped_root() -> list[int]:
    return [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")]


# --- statics -------------------------------------------------------------------------------------

@pytest.mark.parametrize("slenderness", [67.0, 5.0])
@pytest.mark.parametrize("shear", [True, False])
def test_static_cantilever_tip_load(slenderness, shear):
    s = steel_section(slenderness)
    n, P = DEFAULT_ELEMENTS, 3.0
    link = lk.assemble_link(s, L, n, Terms(shear=shear))
    Phi = lk.link_basis(link, clamped_root(), [])
    F = np.zeros(link.n_dof)
    F[lk.dof(n, "v")] = P
    q = Phi @ np.linalg.solve(Phi.T @ link.K @ Phi, Phi.T @ F)
    EI, kGA = s.bending_stiffness, s.shear_stiffness
    deflection = P * L**3 / (3 * EI) + (P * L / kGA if shear else 0.0)
    assert q[lk.dof(n, "v")] == pytest.approx(deflection, rel=1e-9)
    assert q[lk.dof(n, "th")] == pytest.approx(P * L**2 / (2 * EI), rel=1e-9)
    # the curvature DOFs carry the moment P (L - x) exactly
    x = np.arange(n + 1) * L / n
    assert EI * q[[lk.dof(i, "k") for i in range(n + 1)]] == pytest.approx(P * (L - x), abs=1e-9 * P * L)
    if shear:
        assert P * L / kGA / deflection > (0.02 if slenderness == 5.0 else 1e-4)  # shear matters when stubby


def timoshenko_tip_deflection(E: float, nu: float, b: float, h: float, length: float, P: float) -> tuple[float, float]:
    """Bending and shear parts of a cantilever's tip deflection under a tip load P, from the
    material and the rectangle alone: P L^3 / (3 E I) and P L / (kappa G A), with I = b h^3 / 12,
    A = b h, G = E / (2 (1 + nu)), kappa = 10 (1 + nu) / (12 + 11 nu) (Cowper's, the rectangle's)."""
    A, I = b * h, b * h**3 / 12
    G, kappa = E / (2 * (1 + nu)), 10 * (1 + nu) / (12 + 11 * nu)
    return P * length**3 / (3 * E * I), P * length / (kappa * G * A)


def test_stubby_link_built_from_a_scenario_deflects_like_timoshenko():
    """A link of L/h = 5 (height 0.04 m in the plane, the paper's 0.2 m length) built the way both
    models build it, from the scenario's keys (`section_of`: its shear stiffness from
    links.shear_coefficient's default), against the formula from E, nu, b, h alone. The shear part
    is 3 % of the deflection; with kappa dropped (G A) it would be 0.46 % off (issue 20: that
    mutant survived, the element tests bring their own section)."""
    from ked_method.layout import section_of
    from planar_robot import paper_case

    scenario = paper_case().with_values({"links.height": 0.04})
    ln = scenario.links
    n, P = DEFAULT_ELEMENTS, 3.0
    link = lk.assemble_link(section_of(scenario.links), scenario.robot.legs[0].link_lengths[0], n, Terms())
    Phi = lk.link_basis(link, clamped_root(), [])
    F = np.zeros(link.n_dof)
    F[lk.dof(n, "v")] = P
    q = Phi @ np.linalg.solve(Phi.T @ link.K @ Phi, Phi.T @ F)
    bending, shear = timoshenko_tip_deflection(2.1e11, 0.3, 0.003, 0.04, 0.2, P)
    assert (ln.youngs_modulus, ln.poisson_ratio, ln.width, ln.height, scenario.robot.legs[0].link_lengths[0]) == (
        2.1e11, 0.3, 0.003, 0.04, 0.2)
    assert shear / (bending + shear) > 0.02
    assert q[lk.dof(n, "v")] == pytest.approx(bending + shear, rel=1e-9)


# --- natural frequencies -------------------------------------------------------------------------

def timoshenko_transfer(s: mx.Section, w: float) -> np.ndarray:
    """Field transfer matrix over L of y = [v, th, M, V] at circular frequency w:
    v' = th + V/kGA, th' = M/EI, M' = -V - rho I w^2 th, V' = -rho A w^2 v."""
    A = np.array([[0, 1, 0, 1 / s.shear_stiffness], [0, 0, 1 / s.bending_stiffness, 0],
                  [0, -s.rotary_inertia_per_length * w * w, 0, -1],
                  [-s.mass_per_length * w * w, 0, 0, 0]])
    return sla.expm(A * L)


def analytic_frequencies(s: mx.Section, support: str, count: int = 3) -> np.ndarray:
    """Roots of the Timoshenko frequency equation (rad/s): cantilever (v = th = 0 | M = V = 0) or
    simply supported (v = M = 0 at both ends)."""
    def det(w):
        T = timoshenko_transfer(s, w)
        return np.linalg.det(T[2:, 2:] if support == "cantilever" else T[np.ix_([0, 2], [1, 3])])
    w0 = np.sqrt(s.bending_stiffness / s.mass_per_length) / L**2
    grid = np.linspace(0.5 * w0, 120 * w0, 6000)
    d = np.array([det(w) for w in grid])
    roots = [brentq(det, a, b, xtol=1e-13 * a) for a, b, da, db in zip(grid, grid[1:], d, d[1:]) if da * db < 0]
    return np.array(roots[:count])


def fe_bending_frequencies(s: mx.Section, support: str, n: int, count: int = 3) -> np.ndarray:
    """Bending frequencies (rad/s) of the FE beam (axial DOFs held: they decouple)."""
    link = lk.assemble_link(s, L, n, Terms())
    held = [lk.dof(i, "u") for i in range(n + 1)]
    held += [lk.dof(0, "v"), lk.dof(0, "th")] if support == "cantilever" else [lk.dof(0, "v"), lk.dof(n, "v")]
    Phi = lk.link_basis(link, held, [])
    w2 = sla.eigh(Phi.T @ link.K @ Phi, Phi.T @ link.M @ Phi, eigvals_only=True)
    return np.sqrt(w2[:count])


@pytest.mark.slow
def test_simply_supported_frequency_equation_matches_closed_form():
    # the transfer-matrix reference against the closed-form simply supported Timoshenko beam
    s = steel_section(5.0)
    k = np.arange(1, 4) * np.pi / L
    EI, kGA, rA, rI = s.bending_stiffness, s.shear_stiffness, s.mass_per_length, s.rotary_inertia_per_length
    a, b = rA * rI, -(rA * (EI * k**2 + kGA) + rI * kGA * k**2)
    c = kGA * k**2 * (EI * k**2 + kGA) - kGA**2 * k**2
    closed = np.sqrt((-b - np.sqrt(b * b - 4 * a * c)) / (2 * a))
    assert analytic_frequencies(s, "simply_supported") == pytest.approx(closed, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("slenderness", [67.0, 5.0])
@pytest.mark.parametrize("support", ["cantilever", "simply_supported"])
def test_first_three_frequencies_at_default_mesh(slenderness, support):
    s = steel_section(slenderness)
    exact = analytic_frequencies(s, support)
    error = fe_bending_frequencies(s, support, DEFAULT_ELEMENTS) / exact - 1
    assert np.all(error >= -1e-9)  # consistent mass: bounds from above
    if slenderness == 5.0 and support == "simply_supported":
        # the one case the default mesh misses: the 3rd mode of the stubby hinged beam (0.77 %)
        # has 1.5 shear-dominated half waves on 4 elements; 5 elements bring it below 0.5 %
        assert np.all(error[:2] < 5e-3) and error[2] < 1e-2
        assert np.all(fe_bending_frequencies(s, support, DEFAULT_ELEMENTS + 1) / exact - 1 < 5e-3)
    else:
        assert np.all(error < 5e-3), error


@pytest.mark.slow
@pytest.mark.parametrize("slenderness", [67.0, 5.0])
def test_mesh_convergence(slenderness):
    s = steel_section(slenderness)
    exact = analytic_frequencies(s, "cantilever")
    errors = [fe_bending_frequencies(s, "cantilever", n)[2] / exact[2] - 1 for n in (2, 4, 8)]
    assert errors[0] > errors[1] > errors[2] > 0
    assert errors[1] / errors[2] > 8  # at least third order


# --- a link in a moving frame --------------------------------------------------------------------

def unit_beam(terms: Terms, n: int = DEFAULT_ELEMENTS):
    """A clamped unit beam (L = 1, EI = rho A = 1), axially and in shear nearly rigid."""
    s = mx.Section(1.0, 1e-4, 1e4, 1.0, 1e4)
    link = lk.assemble_link(s, 1.0, n, terms)
    Phi = lk.link_basis(link, clamped_root(), [])
    return mf.reduce_link(link, Phi), Phi


def test_energy_conserved_in_free_vibration():
    rl, Phi = unit_beam(Terms())
    F = Phi.T @ np.eye(Phi.shape[0])[lk.dof(DEFAULT_ELEMENTS, "v")]
    q0 = np.linalg.solve(rl.K, F)  # released from the static deflection under a tip load

    def frozen(idx):  # rigid motion frozen at rest, no damping
        z = np.zeros(len(idx))
        M, C, K, f = mf.link_equations(rl, Terms(), z, z, z, z, 0.0, 0.0)
        return np.broadcast_to(M, C.shape), C, K, f

    Q, V, _ = newmark.integrate(frozen, 3000, 1e-2, q0=q0)
    energy = 0.5 * np.einsum("ni,ij,nj->n", V, rl.M, V) + 0.5 * np.einsum("ni,ij,nj->n", Q, rl.K, Q)
    assert np.abs(energy / energy[0] - 1).max() < 1e-10
    assert np.abs(Q[:, 0]).max() > 0  # it did vibrate


def test_rotating_beam_southwell_coefficient():
    # in-plane bending of a beam spinning slowly at Omega: w^2 = w0^2 + (1.193 - 1) Omega^2
    # (geometric stiffening 1.193 Omega^2 minus centripetal softening Omega^2; first order in Omega^2)
    terms = Terms(coriolis=False, geometric_stiffness=True)
    rl, _ = unit_beam(terms, n=8)
    Om = 0.2
    w, e, z = np.array([Om]), np.zeros(1), np.zeros(1)
    ys = np.linalg.solve(rl.K, mf.inertia_load(rl, w, e, z, z)[0])
    N0 = mf.axial_force(rl, ys[None], w, e, z, z)
    M, _, K, _ = mf.link_equations(rl, terms, w, e, z, z, 0.0, 0.0, N0)
    w0 = np.sqrt(sla.eigh(rl.K, rl.M, eigvals_only=True)[0])
    w1 = np.sqrt(sla.eigh(K[0], M, eigvals_only=True)[0])
    assert (w1**2 - w0**2) / Om**2 == pytest.approx(0.1933, rel=2e-3)


def spin_up(terms: Terms, rate: float = 6.0, ramp: float = 15.0, end: float = 30.0, h: float = 2e-3):
    """Tip deflection of the unit beam whose hub angle ramps to a constant rate (Kane et al. 1987)."""
    rl, Phi = unit_beam(terms)
    t = np.arange(int(round(end / h)) + 1) * h
    ramping = t < ramp
    w = np.where(ramping, rate / ramp * (t - ramp / (2 * np.pi) * np.sin(2 * np.pi * t / ramp)), rate)
    e = np.where(ramping, rate / ramp * (1 - np.cos(2 * np.pi * t / ramp)), 0.0)
    z = np.zeros_like(t)
    ys = np.linalg.solve(rl.K, mf.inertia_load(rl, w, e, z, z).T).T
    N0 = mf.axial_force(rl, ys, w, e, z, z)

    def along(idx):
        M, C, K, f = mf.link_equations(rl, terms, w[idx], e[idx], z[idx], z[idx], 0.0, 0.0, N0[idx])
        return np.broadcast_to(M, C.shape), C, K, f

    Q, _, _ = newmark.integrate(along, len(t) - 1, h)
    return t, (Q @ Phi.T)[:, lk.dof(DEFAULT_ELEMENTS, "v")]


@pytest.mark.slow
def test_spin_up_above_first_frequency():
    w0 = 1.875104**2  # first bending frequency of the unit beam, rad/s; the final rate is 6
    t, with_kg = spin_up(Terms(geometric_stiffness=True))
    _, without = spin_up(Terms(geometric_stiffness=False))
    assert 6.0 > 1.5 * w0
    assert np.abs(with_kg).max() < 0.1  # bounded: a lag of a few per cent of L
    assert np.abs(with_kg[t > 20]).max() < np.abs(with_kg[t < 15]).max()
    # without geometric stiffness the linear theory diverges once the rate passes w0
    assert np.abs(without[t > 25]).max() > 1e6 * np.abs(with_kg).max()


def test_centripetal_load_gives_root_axial_force():
    rl, _ = unit_beam(Terms())
    Om = 2.0
    w, e, z = np.array([Om]), np.zeros(1), np.zeros(1)
    ys = np.linalg.solve(rl.K, mf.inertia_load(rl, w, e, z, z)[0])
    N0 = mf.axial_force(rl, ys[None], w, e, z, z)[0]
    # N0(x) = rho A Omega^2 (L^2 - x^2) / 2 at the elements' left nodes
    x = np.arange(DEFAULT_ELEMENTS) / DEFAULT_ELEMENTS
    assert N0 == pytest.approx(Om**2 * (1 - x**2) / 2, rel=1e-9)
