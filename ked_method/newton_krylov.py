"""Newton-Krylov inverse dynamics: the commanded pose whose KED response is the desired one, over
the whole horizon and every frequency the correction can carry.

Unknown: the correction c(t) = x_cmd(t) - x_des(t) = sum_j a_j N_j(t) on quintic B-splines N_j of
uniform knot spacing (default 10 ms: content up to ~50 Hz, far above the paper robot's modes at
6.9-10 Hz and below its link modes at 176 Hz and up; finer for a robot whose first mode needs it,
`default_spacing`: 4 ms on the 3-PRR's 58.8 Hz). Only the splines that start at t >= 0 are kept, so c and
its first four derivatives vanish at the start (the robot starts from rest), and x_cmd, x_cmd',
x_cmd'' are exact derivatives of one smooth function: a command both models can follow.

Equations: the residual r(t) = x_cmd + z(x_cmd) - x_des (KED's platform pose minus the desired one)
projected on the same splines (Galerkin, trapezoidal weights at the integration times),
R(a) = a + P z(a) = 0; the residual left outside the spline space is reported, not hidden.

Newton's step solves J delta = -R by GMRES on Jacobian-vector products, each one KED run
(finite differences: see `jacobian_vector_product`), right-preconditioned by the quasi-static
inverse. If the platform alone carried mass, m (x + z)'' = -K z gives z = S (x + z)'' with
S = -K^-1 m, and the exact inverse of a change rho of the platform motion is delta = rho - S rho''
(in frequency 1 - w^2 / w_n^2 per mode: it crosses the resonances where the forward map blows up).
S(t) is the quasi-static KED deflection of the platform per unit platform acceleration along the
desired motion, links' inertia included; what it misses (damping, the link modes) GMRES supplies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from typing import Callable

import numpy as np

from planar_robot.errors import SolverError
from planar_robot.kinematics import inverse_kinematics
from planar_robot.scenario import Scenario
from planar_robot.trajectory import nominal_pose

from .inverse import (INVERSE_TIME_STEP, MAX_CORRECTION_RATIO, MODEL_ORDERS, InverseResult, Iteration,
                      ModelRuns, finish, inverse_scenario, peaks)
from .assembly import system_equations
from .constraints import dependent_columns, expand, null_space_map, reduce_system
from .layout import build_robot, modes_of
from .modes import natural_frequencies
from .terms import Terms, terms_from_section

DEGREE = 5                 # quintic: the correction's acceleration is C3
KRYLOV_TOLERANCE = 0.01    # relative linear residual of each Newton step (inexact Newton)
MAX_KRYLOV = 10            # GMRES iterations per Newton step at most (see `newton_krylov_method`)
FD_STEP = 1e-7             # peak perturbation of the command in a Jacobian-vector product (m, rad)
DEFAULT_SPACING = 0.01     # s: the knot spacing of the correction's splines
KNOT_INTERVALS_PER_PERIOD = 4  # the splines carry a sine whose period spans at least this many knot intervals


def spacing_limits(scenario: Scenario, time_step: float) -> tuple[float, float]:
    """The knot spacings that can represent a correction: at least two KED steps of `time_step`,
    at most a quarter of the period of the robot's first natural frequency (motors locked at the
    start pose): the error to correct is that of the robot's modes, and splines of a coarser
    spacing carry no content there (measured on the paper case, 6.9 Hz: 0.01 s corrects the
    error 2300x; 0.1 s and 0.5 s correct their projection while the error stays, 0.5 s making it
    grow)."""
    first = float(natural_frequencies(scenario, t=0.0, count=1)[0])
    return 2.0 * time_step, 1.0 / (KNOT_INTERVALS_PER_PERIOD * first)


def default_spacing(high: float) -> float:
    """The knot spacing when none is asked for: DEFAULT_SPACING, or for a robot whose first mode is
    too fast for it (`spacing_limits`' `high`: the 3-PRR's 58.8 Hz allows 4.25 ms) the largest
    spacing of one significant digit within the limit (4 ms)."""
    if DEFAULT_SPACING <= high:
        return DEFAULT_SPACING
    digit = 10.0 ** math.floor(math.log10(high))
    return math.floor(high / digit * (1.0 + 1e-12)) * digit  # 4.25 ms -> 4 ms, 4 ms -> 4 ms


@dataclass(frozen=True)
class CorrectionBasis:
    """Quintic B-splines on knots spacing * j that start at t >= 0 and overlap [0, duration)
    by at least half their support (three knot intervals: the last ones then still carry weight
    in the projection)."""

    duration: float
    spacing: float

    @property
    def knots(self) -> np.ndarray:
        last = int(np.ceil(self.duration / self.spacing)) + DEGREE + 1
        return self.spacing * np.arange(-DEGREE, last + 1)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """N_j(t) and its first three derivatives, each (len(t), number of splines)."""
        knots = self.knots
        count = len(knots) - DEGREE - 1
        starts = knots[:count]
        keep = (starts >= -1e-12 * self.spacing) & (starts <= self.duration - self.spacing * (3 - 1e-9))
        return tuple(N[:, keep] for N in bspline_basis(knots, DEGREE, t, 3))


def bspline_basis(knots: np.ndarray, degree: int, t: np.ndarray, derivatives: int = 0) -> list[np.ndarray]:
    """Every B-spline N_{j,degree} of the knots and its derivatives up to `derivatives` at the
    times t, each (len(t), len(knots) - degree - 1): Cox-de Boor's recursion from the indicators
    of the knot intervals [t_j, t_{j+1}), and for the k-th derivative the recursion
    N'_{j,q} = q (N_{j,q-1} / (t_{j+q} - t_j) - N_{j+1,q-1} / (t_{j+q+1} - t_{j+1})) applied k times
    from degree - k. (In numpy: it spares the inverse command the import of scipy.interpolate.)"""
    t = np.asarray(t, float)[:, None]

    def spans(q: int) -> tuple[np.ndarray, ...]:
        return knots[:-q - 1], knots[q:-1], knots[1:-q], knots[q + 1:]   # t_j, t_{j+q}, t_{j+1}, t_{j+q+1}

    by_degree = [((knots[:-1] <= t) & (t < knots[1:])).astype(float)]   # degree 0: the intervals
    for q in range(1, degree + 1):
        tj, tjq, tj1, tjq1 = spans(q)
        N = by_degree[-1]
        by_degree.append((t - tj) / (tjq - tj) * N[:, :-1] + (tjq1 - t) / (tjq1 - tj1) * N[:, 1:])
    out = []
    for k in range(derivatives + 1):
        D = by_degree[degree - k]
        for q in range(degree - k + 1, degree + 1):
            tj, tjq, tj1, tjq1 = spans(q)
            D = q * (D[:, :-1] / (tjq - tj) - D[:, 1:] / (tjq1 - tj1))
        out.append(D)
    return out


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    w = np.zeros_like(t)
    dt = np.diff(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


class Projection:
    """L2 projection on the splines at the sample times: P r = G^-1 N^T W r, G = N^T W N."""

    def __init__(self, N: np.ndarray, t: np.ndarray):
        self.NtW = N.T * trapezoid_weights(t)
        self.gram = self.NtW @ N
        self.cholesky = np.linalg.cholesky(self.gram)   # G = L L^T

    def __call__(self, r: np.ndarray) -> np.ndarray:
        L = self.cholesky
        return np.linalg.solve(L.T, np.linalg.solve(L, self.NtW @ r))


def gmres_cycle(matvec: Callable[[np.ndarray], np.ndarray], b: np.ndarray, rtol: float, iterations: int
                ) -> np.ndarray:
    """x with |b - A x| <= rtol |b| from one GMRES cycle started at x = 0 (no restart): Arnoldi
    with modified Gram-Schmidt, the least-squares problem on the Hessenberg matrix kept triangular
    by Givens rotations, at most `iterations` products A v (each one KED run here, so no product is
    spent on the true residual, which only a restart would use)."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros_like(b)
    V = [b / beta]
    H = np.zeros((iterations + 1, iterations))
    cs, sn = np.zeros(iterations), np.zeros(iterations)
    g = np.zeros(iterations + 1)
    g[0] = beta
    k = 0
    for k in range(iterations):
        w = matvec(V[k])
        for i in range(k + 1):
            H[i, k] = V[i] @ w
            w = w - H[i, k] * V[i]
        H[k + 1, k] = norm_w = float(np.linalg.norm(w))
        for i in range(k):   # the earlier rotations on the new column
            H[i, k], H[i + 1, k] = cs[i] * H[i, k] + sn[i] * H[i + 1, k], -sn[i] * H[i, k] + cs[i] * H[i + 1, k]
        rho = np.hypot(H[k, k], H[k + 1, k])
        cs[k], sn[k] = H[k, k] / rho, H[k + 1, k] / rho
        H[k, k], H[k + 1, k] = rho, 0.0
        g[k], g[k + 1] = cs[k] * g[k], -sn[k] * g[k]
        if abs(g[k + 1]) <= rtol * beta or norm_w == 0.0:   # converged, or the exact solution found
            break
        V.append(w / norm_w)
    m = k + 1
    y = np.linalg.solve(np.triu(H[:m, :m]), g[:m])
    return np.array(V[:m]).T @ y


def quasi_static_compliance(scenario: Scenario, t: np.ndarray, terms: Terms | None = None) -> np.ndarray:
    """S(t) (n, 3, 3): the quasi-static KED platform deflection z per unit platform acceleration
    (column k: acceleration e_k, at rest) at the desired poses of times t."""
    terms = terms_from_section(scenario.ked) if terms is None else terms
    model = build_robot(scenario, terms, modes_of(scenario))
    pose, _, _ = nominal_pose(scenario.trajectory, t)
    idx = np.arange(len(t))

    def deflection(acceleration: np.ndarray) -> np.ndarray:
        motion = inverse_kinematics(scenario.robot, t, pose, np.zeros_like(pose), acceleration)
        M, C, K, f = system_equations(model, motion, idx, static=True)
        dependent = dependent_columns(model, motion)
        if len(dependent):  # rigid links from points of prescribed motion: on their constraints' null space
            pm = null_space_map(model, motion, idx, dependent)
            rest = tuple(np.zeros_like(x) for x in pm.N[1:])  # at rest: no rates of N in a static solve
            M, C, K, f = reduce_system(model, replace(pm, N=(pm.N[0], *rest)), M, C, K, f)
            d = model.z_columns[dependent]
            K[:, d, d] = 1.0
            Q = np.linalg.solve(K, f[..., None])[..., 0]
            return expand(model, pm, (Q, Q, Q))[0][:, model.z_columns]
        return np.linalg.solve(K, f[..., None])[..., 0][:, model.z_columns]

    at_rest = deflection(np.zeros_like(pose))  # gravity alone
    return np.stack([deflection(np.broadcast_to(e, pose.shape).copy()) - at_rest for e in np.eye(3)], axis=-1)


def newton_krylov_method(scenario: Scenario, tolerance: float = 1e-3, max_iterations: int = 8,
                         spacing: float = DEFAULT_SPACING, terms: Terms | None = None, model: str = "ked",
                         max_correction: float = MAX_CORRECTION_RATIO,
                         time_step: float = INVERSE_TIME_STEP, extension: float = 0.3) -> InverseResult:
    """Solve R(a) = 0 (module docstring) on the trajectory extended by `extension` seconds until the
    RMS of its part over the scenario's duration is `tolerance` times that of the driving force
    method, in at most `max_iterations` Newton steps.

    Why the extension: a change of command late in the horizon moves the platform only after the
    horizon, so near its end the map has a near-null space (measured: singular values 1e-15 of the
    Galerkin Jacobian, a command growing towards the end that the platform does not follow). On the
    extended horizon that part lies beyond the scenario's end, and the causal map keeps it there.
    GMRES stops at MAX_KRYLOV iterations: beyond them it only chases that part (measured: the
    linear residual stagnates at 1.4 % while the step grows without bound)."""
    if not (tolerance > 0 and max_iterations >= 1 and spacing > 0 and max_correction > 0 and extension >= 0):
        raise ValueError("tolerance, spacing and max_correction must be positive, max_iterations >= 1, extension >= 0")
    scenario = inverse_scenario(scenario, time_step)
    duration = scenario.trajectory.duration
    step = scenario.discretization.output_step
    long = scenario.with_values({"trajectory.duration": duration + step * round(extension / step)})
    t = long.integration_times()
    keep = t <= duration * (1 + 1e-9)
    if spacing < 2 * (t[1] - t[0]):
        raise ValueError(f"spacing {spacing} s: at least two KED steps ({2 * (t[1] - t[0])} s)")
    desired = nominal_pose(long.trajectory, t)
    N = CorrectionBasis(long.trajectory.duration, spacing).evaluate(t)
    if N[0].shape[1] == 0:
        raise ValueError(f"spacing {spacing} s: no spline of the correction fits in the {long.trajectory.duration} s "
                         "horizon")
    project = Projection(N[0], t)
    within, weights = N[0][keep], trapezoid_weights(t[keep]) / duration  # the norm over the scenario's duration
    S = quasi_static_compliance(long, t, terms)
    beta = scenario.damping.stiffness_proportional
    scale = np.array([1.0, 1.0, scenario.robot.circumradius])  # dphi as a displacement at the joints
    run = ModelRuns(long, MODEL_ORDERS[model], terms)

    def command(a: np.ndarray) -> list[np.ndarray]:
        return [x + Nk @ a for x, Nk in zip(desired, N[:3])]

    def residual(a: np.ndarray):
        x = command(a)
        solution = run(inverse_kinematics(long.robot, t, *x))
        r = x[0] + solution.z - desired[0]
        return solution, r, project(r)

    def precondition(w: np.ndarray) -> np.ndarray:
        """The quasi-static inverse with the stiffness-proportional damping: w - P(S (N'' - beta N\'\'\') w)."""
        return w - project(np.einsum("nij,nj->ni", S, (N[2] - beta * N[3]) @ w))

    def norm(R: np.ndarray) -> float:
        """RMS over the scenario's duration of the spline function of R (dphi times the circumradius)."""
        return float(np.sqrt(np.sum(weights[:, None] * (within @ (R * scale)) ** 2)))

    def error_norm(r: np.ndarray) -> float:
        """RMS over the scenario's duration of the model's whole pose error r = x_cmd + z - x_des
        (dphi times the circumradius): what the command is for, inside the basis or not."""
        return float(np.sqrt(np.sum(weights[:, None] * (r[keep] * scale) ** 2)))

    def row(number: int, r: np.ndarray, R: np.ndarray, krylov: int) -> Iteration:
        return Iteration(number, *peaks(r[keep]), *peaks(N[0][keep] @ R), norm(R), krylov, run.count, run.wall_time)

    a = np.zeros((N[0].shape[1], 3))
    solution, r, R = residual(a)
    tau_flexible = solution.tau
    history = [row(0, r, R, 0)]
    first, first_error = history[0].residual_norm, error_norm(r)
    if not first_error > 0.0:
        raise ValueError("the driving force method's pose error is zero: there is nothing to correct")

    def judged() -> str | None:
        """Converged when the Galerkin residual is within the tolerance and the model's actual
        error against the nominal trajectory is too (a basis too coarse to carry the error solves
        its projection while the error stays or grows: 'not corrected')."""
        if history[-1].residual_norm > tolerance * first:
            return None
        return "converged" if error_norm(r) <= tolerance * first_error else "not corrected"

    status = "iteration limit"
    for number in range(1, max_iterations + 1):
        if (verdict := judged()) is not None:
            status = verdict
            break
        krylov = [0]

        def jacobian_vector_product(y: np.ndarray, a=a, R=R) -> np.ndarray:
            """J M y by a forward difference: one KED run. The exact tangent (the linear KED about
            the command with a perturbation forcing) costs the same run: it saves no model run."""
            d = precondition(y.reshape(-1, 3) / scale)
            size = np.max(np.abs(d * scale))
            if size == 0.0:
                return np.zeros_like(y)
            krylov[0] += 1
            eps = FD_STEP / size
            return (((residual(a + eps * d)[2] - R) / eps) * scale).ravel()

        y = gmres_cycle(jacobian_vector_product, -(R * scale).ravel(), KRYLOV_TOLERANCE, MAX_KRYLOV)
        delta = precondition(y.reshape(-1, 3) / scale)
        step, accepted = 1.0, False
        for _ in range(4):  # backtrack when the full step does not reduce the residual
            try:
                trial = residual(a + step * delta)
            except (ValueError, ArithmeticError, SolverError):  # a step into a singular pose, or one that
                step /= 2                                       # drives the model out of its range: shorter
                continue
            if np.all(np.isfinite(trial[2])) and norm(trial[2]) < history[-1].residual_norm:
                accepted = True
                break
            step /= 2
        if not accepted:  # at the floor of the finite-difference Jacobian or a wrong direction
            status = "stalled"
            break
        a = a + step * delta
        solution, r, R = trial
        history.append(row(number, r, R, krylov[0]))
    else:
        status = judged() or status
    settings = {"tolerance": tolerance, "max_iterations": max_iterations, "spacing": spacing, "extension": extension,
                "time_step": scenario.discretization.time_step, "krylov_tolerance": KRYLOV_TOLERANCE,
                "error_ratio": error_norm(r) / first_error}
    return finish(scenario, t, command(a), solution, tau_flexible, history, status, "newton", model,
                  max_correction, settings)
