"""A KED run's estimate of its own discrepancy against the nonlinear reference (docs/models.md),
from the perturbation series it computes.

KED is a regular perturbation of the nonlinear equations in the elastic amplitude:
Q = Q1 + Q2 + Q3 + ..., every order solving the same linear time-varying system L(t) of the first
pass (`ked_method.second_order`),

    L Q1 = f,   L Q2 = B(Q1, Q1),   L Q3 = 2 B(Q1, Q2) + C(Q1, Q1, Q1),   ...

with B the quadratic terms of `ked2` (symmetric bilinear form; `second_order_forcing` evaluates
B(Q, Q) and any linear part it carries) and C the cubic terms of the exact strains and kinematics,
which the model does not have. `ked` stops after Q1: its error is Q2 + Q3 + ...; `ked2` after Q2:
its error is Q3 + .... Q2 is computed (the second pass, in the same compiled loop, reusing the first
pass's factorization). Q3 is not: 2 B(Q1, Q2) and C cancel in large part (the membrane force:
EA u2' v1' against the Green strain's EA v1'^3 / 2), so a third pass driven by 2 B(Q1, Q2) alone is
no third order (on the paper case at 3 Hz its platform part comes out 700-2800 times Q2, still
9-63 times with the axial force on the slope switched off; measured on the numpy path). What the
forcing does give is the series' expansion ratio: the polarisation f(Q1 + Q2) - f(Q1) - f(Q2) of
the computed forcing f = second_order_forcing (exact for a forcing of degree two, its linear part
cancelling) is 2 B(Q1, Q2). Of C the Green strain's quartic membrane term is added
(`ked_method.cubic_forcing`: g_C = int EA v1'^3 / 2 Nv'^T, which cancels part of the polarised
membrane force EA u2' v1'), the other cubic terms are not. Their size against B(Q1, Q1) = f(Q1)
measures the third order's forcing against the second's,

    rho = || 2 B(Q1, Q2) + C_membrane(Q1) || / || B(Q1, Q1) ||   (`series_ratio`),

in the dual norm of the mass, ||f||^2 = sum f_i^2 / M_ii over the coordinates with mass and the
history (a force measured by the acceleration it gives). Taking each order rho times the last (a
geometric series), the next term is Q3 ~ rho Q2, channel by channel, and the one after rho^2 Q2.
The estimated reference of every channel c (dx, dy, dphi, tau_i - tau_i,rigid, every gauge) is the
series summed (`series_tail`),

    c_ref ~ c1 + c2 (1 + rho + rho^2 + ...) = c1 + c2 / (1 - rho),

plus what the modes a run leaves out would add (`ked_method.truncation`: the discarded
fixed-interface modes' quasi-static response to the first pass's residual on the full FE links,
c_ref ~ c1 + c2 / (1 - rho) + d; zero with the full FE model), and a run's estimate is its
discrepancy against it in the studies' two measures
(`planar_robot.discrepancy`): `ked` c1, `ked2` c1 + c2. A `ked` run therefore runs the second pass
too, on a coarser step (`coarse_factor`: its own output is the first pass's on its own step,
unchanged); the forcing is evaluated at about `RATIO_SAMPLES` instants of the history only.

Summed to the next term only, c1 + (1 + rho) c2, the estimate met the criterion of the estimate
study on 386 of 421 rows of the held-out speed map (`benchmarks/estimate_heldout.py`: 1.5-4 Hz, the
paper case and a mixed robot with a vertical rail, against exudyn-ancf at 8 elements per link and
half its step), summed on 392; with the quartic membrane term in rho on 398 (the estimate study:
1056 to 1062 of 1110, its servo cases 143 to 148 of 155, ked2's there 41 to 46 of 51). Without that term ked2's L2 estimate was biased low, its median ratio to the
measured discrepancy 0.75 on the held-out map and 0.84 in the estimate study (1.02 with it), most
at low speed, where the L2 of the driving moments came out at 0.46-0.50 of the measured (the paper
case at 2.25-2.5 Hz, the vertical-rail robot at 1.75 and 2.25 Hz: tau2): there ked2's remaining
discrepancy, less the truncation part, is 1.5-2 times rho c2 (paper case at 2.5 Hz, channel by
channel |c_ref - c1 - c2 - d| / |c2| = 0.03-0.10 against rho 0.047 without it, 0.062 with it).
The peak measure depends on the next term's value at the peak instant, which the geometric
model takes from c2's shape: on the platform rotation the converged reference's next term follows
c2 (correlation 0.8-0.9, paper case at 3.5-3.75 Hz), on the other channels it does not (-0.2 to
0.7), and most peak rows outside the criterion at 3-4 Hz are estimates 3-11 times the measured
there (the next term small at the peak instant); an estimate from the tail's rms instead (the next
term's phase unknown) keeps 157 of the held-out map's 192 peak rows against 174 (not kept). Where
rho reaches 1/4 the later terms decide (`ked_method.series_regime`, which flags such ked2 runs).
Measured before the quartic term was in rho: at 3 Hz on the mixed robot halving the circle's radius (and the
orientation's amplitude) divides rho by 4.3 (0.278 to 0.065), not 2, and ked's discrepancy by 5:
the series is far from its small-amplitude regime (the second harmonic near the first natural
frequency), where the later terms grow faster than rho's geometric model (ked2's L2 estimate 0.59-0.78
of the measured there in dx, dphi, tau1, tau3); at half the radius it is 1.03-1.66 of it, ked's
1.01-1.06 (`benchmarks/estimate_heldout.py --scale 0.5 --frequencies 3 --robots mixed_vertical`).

rho is taken on the links' default reduced basis (`layout.DEFAULT_MODES` fixed-interface modes per
link, `basis_ratio`), whatever basis the run keeps. On the full FE model (`ked.modes_per_link = -1`)
its own rho (measured without the quartic term) is not converged in the mesh: paper case at 2.5, 3
and 3.5 Hz, 0.084, 0.28 and 0.50 at 4 elements per link, 0.12, 0.37 and 0.68 at 8, against the
reduced basis's 0.047, 0.092 and 0.24 at both (4 modes: within 7 % of 2): a norm of the forcing that
grows as the mesh resolves more of it measures the mesh, not the series. The part that grows is not
identified: it is neither the interior axial rows (without them rho grows, to 0.40 at 3 Hz), nor the
diagonal mass (the full M^-1 gives 0.43), nor the Green strain's quartic membrane term EA v1'^3 / 2
that 2 B(Q1, Q2) lacks (added, the full model's rho moves from 0.281 to 0.279 at 3 Hz, 4 elements),
all measured with variants of `series_ratio`, not kept. The compliance norm f^T K^-1 f is converged
in the mesh (7.44 and 7.47 at 3 Hz) but 40-80 times rho: 2 B(Q1, Q2)'s quasi-static response is
dominated by the part the missing cubic terms cancel. With rho from the default basis, the full FE
runs' estimate holds on 75 of 82 rows (median ratio ked2 1.28, 6 of 34 outside; 74 and 1.63 with the
quartic term) against 68 (2.4, 13 of 34) with their own rho (`benchmarks/estimate_heldout.py --modes
-1 --robots paper --frequencies 2.5 3 3.5 4`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planar_robot.discrepancy import Estimate, estimated_channels, peak, relative_l2
from planar_robot.dynamics import driving_moments as rigid_moments
from planar_robot.response import Response

from .assembly import mass_diagonal
from .axial_force import forces_at, motion_at
from .cubic_forcing import membrane_cubic_forcing
from .second_order import second_order_forcing
from .terms import terms_from_section
from .truncation import truncation_channels

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.kinematics import RigidMotion

    from .layout import RobotModel
    from .simulation import KedSolution
    from .terms import Terms

RATIO_SAMPLES = 60   # instants at which the forcings of rho are compared (rho within 2 % of 1000 instants', 1-4 Hz)
MASS_SAMPLES = 3     # instants whose mass matrix diagonal weighs the forcing's coordinates
COARSE_STEPS = 4     # ked's estimate: its two passes on a step up to this many times the run's
ESTIMATE_INTEGRATOR = "newmark"  # ... integrated by Newmark alone, whatever the run's `ked.integrator`


def coarse_factor(scenario: Scenario) -> int:
    """The largest k <= COARSE_STEPS whose k time steps divide the output step: ked's estimate runs
    both passes on k h by Newmark (within 0.5 % of the converged response at 1 ms in every channel,
    paper case and 4 Hz: results/ked_step; k = 4 at Newmark's default 2.5e-4 s, 1 at the extrapolated
    default 1e-3 s), its output instants still instants of that run."""
    d = scenario.discretization
    per_output = int(round(d.output_step / d.time_step))
    return max(k for k in range(1, COARSE_STEPS + 1) if per_output % k == 0)


def run_estimate(scenario: Scenario, motion: RigidMotion, terms: Terms | None, order: int,
                 solution: KedSolution | None = None, response: Response | None = None) -> Estimate:
    """The estimate of a run of `order` along `motion`: from its own two-pass solution (ked2, run
    `with_first`), or for ked (solution None) from both passes on the coarser step of
    `coarse_factor` (the second pass doubles a run's cost on its own step). response: that
    solution's own response (`output.solution_response`: ked2's run has just computed it), else
    computed here."""
    from .layout import build_robot, modes_of
    from .output import solution_response
    from .simulation import simulate_motion

    terms = terms_from_section(scenario.ked) if terms is None else terms
    if solution is None:
        motion = motion_at(motion, np.arange(0, len(motion.t), coarse_factor(scenario)))
        # by Newmark on its own: 0.5 % is all the estimate needs there (results/ked_step), at the cost of one run
        solution = simulate_motion(scenario, motion, terms, order=2, with_first=True, integrator=ESTIMATE_INTEGRATOR)
    model = build_robot(scenario, terms, modes_of(scenario))
    both = response if response is not None else solution_response(
        scenario, motion, solution.z, solution.tau, solution.Q, solution.eps1, solution.Q1, terms)
    first = solution_response(scenario, motion, solution.X1[0][:, model.z_columns], solution.tau1, solution.X1[0],
                              None, None, terms)
    # the rigid model's response at the output instants (its moments give tau - tau_rigid), from this motion
    idx = np.rint(both.t / (motion.t[1] - motion.t[0])).astype(int)
    rigid = Response.from_errors(both.t, np.zeros((len(idx), 3)), rigid_moments(scenario, motion_at(motion, idx)))
    c1, c12 = estimated_channels(first, rigid), estimated_channels(both, rigid)
    truncation = truncation_channels(scenario, model, motion, solution.X1, solution.X, idx, solution.forces)
    return estimate(order, c1, {c: c12[c] - c1[c] for c in c1},
                    basis_ratio(scenario, motion, terms, model, solution, coarse=order == 1), truncation)


def basis_ratio(scenario: Scenario, motion: RigidMotion, terms: Terms, model: RobotModel, solution: KedSolution,
                coarse: bool) -> float:
    """rho (`series_ratio`) on the links' default reduced basis (`layout.DEFAULT_MODES` fixed-interface
    modes per link), whatever basis the run keeps: from the run's own two passes when it keeps
    that basis, else from both passes on it along `motion` (coarse: `motion` is already on ked's
    coarse step; else taken there) by Newmark. On the full FE model the mass-weighted norm of the
    forcing is not converged in the mesh (module docstring: 0.28 at 4 and 0.37 at 8 elements per
    link, paper case at 3 Hz), the reduced basis's is (0.092 at both)."""
    from .layout import DEFAULT_MODES, build_robot, modes_of
    from .simulation import simulate_motion

    if modes_of(scenario) == DEFAULT_MODES:
        return series_ratio(model, motion, solution.X1, solution.X, solution.forces)
    if not coarse:
        motion = motion_at(motion, np.arange(0, len(motion.t), coarse_factor(scenario)))
    basis = simulate_motion(scenario, motion, terms, modes=DEFAULT_MODES, order=2, with_first=True,
                            integrator=ESTIMATE_INTEGRATOR)
    return series_ratio(build_robot(scenario, terms, DEFAULT_MODES), motion, basis.X1, basis.X, basis.forces)


def sample_instants(n: int, count: int) -> np.ndarray:
    """About `count` evenly spread indices of an n-step history (all of them if fewer)."""
    return np.arange(0, n, max(1, n // count))


def mass_weights(model: RobotModel, motion: RigidMotion, idx: np.ndarray | None = None) -> np.ndarray:
    """1 / M_ii (mean over `MASS_SAMPLES` instants of the motion, or of its instants idx) per
    coordinate of Q: the dual norm of the mass; 0 on coordinates without mass (no acceleration:
    their forcing is quasi-static)."""
    idx = np.arange(len(motion.t)) if idx is None else np.asarray(idx)
    few = motion_at(motion, idx[sample_instants(len(idx), MASS_SAMPLES)])
    diagonal = np.abs(mass_diagonal(model, few, np.arange(len(few.t)))).mean(axis=0)
    weights = np.zeros_like(diagonal)
    massive = diagonal > 1e-12 * diagonal.max()
    weights[massive] = 1.0 / diagonal[massive]
    return weights


def series_ratio(model: RobotModel, motion: RigidMotion, X1: np.ndarray, X: np.ndarray,
                 forces: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """rho = ||2 B(Q1, Q2) + C_membrane(Q1)|| / ||B(Q1, Q1)||: the third order's forcing by the
    quadratic terms and the quartic membrane term (`cubic_forcing`) relative to the second
    order's (module docstring), X1 the first pass's states (Q, Q', Q'')
    (3, n, N), X both passes' sum (forces: the run's rigid joint forces along the motion,
    `KedSolution.forces`, None: computed at the instants read). 0 when the second order has no
    forcing (no quadratic term on)."""
    idx = sample_instants(X1.shape[1], RATIO_SAMPLES)
    m = len(idx)
    # the forcing of Q1, Q1 + Q2 and Q2 in one call, at those instants only (the rigid motion's
    # terms computed there, thrice over)
    thrice = np.tile(idx, 3)
    at = motion_at(motion, thrice)
    Y = np.concatenate([X1[:, idx], X[:, idx], X[:, idx] - X1[:, idx]], axis=1)
    f = second_order_forcing(model, at, Y[0], Y[1], Y[2], np.arange(3 * m),
                             None if forces is None else forces_at(forces, thrice))
    second = f[:m]
    # the polarisation 2 B(Q1, Q2), and the Green strain's quartic membrane term C(Q1, Q1, Q1)
    third = f[m:2 * m] - second - f[2 * m:] + membrane_cubic_forcing(model, motion_at(motion, idx), *X1[:, idx])
    w = mass_weights(model, motion, idx)
    den = float(np.einsum("ni,i,ni->", second, w, second))
    return float(np.sqrt(np.einsum("ni,i,ni->", third, w, third) / den)) if den > 0 else 0.0


def series_tail(ratio: float) -> float:
    """The geometric series' sum of the orders from the second on, in units of the second:
    1 + rho + rho^2 + ... = 1 / (1 - rho); inf from rho = 1 (the series does not converge)."""
    return 1.0 / (1.0 - ratio) if ratio < 1.0 else float("inf")


def estimate(order: int, first: dict[str, np.ndarray], second: dict[str, np.ndarray], ratio: float,
             truncation: dict[str, np.ndarray] | None = None) -> Estimate:
    """The estimate of a run of `order` (1: ked, 2: ked2) from each channel's first-order signal
    c1 (`first`) and second-order part c2 (`second`), in the same channel order, the series'
    ratio rho and the discarded modes' part d (`truncation`, `ked_method.truncation`; None: none):
    its peak and L2 discrepancy against the series summed, c1 + c2 / (1 - rho) + d (`series_tail`).
    Where the series does not converge (rho >= 1) nothing bounds the discrepancy: every channel's
    estimate is 1 (100 %, as large as the signal), the warning's case."""
    peaks, l2s = {}, {}
    tail = series_tail(ratio)
    for c, c1 in first.items():
        c2 = second[c]
        run = c1 if order == 1 else c1 + c2
        if not np.isfinite(tail):
            peaks[c] = l2s[c] = 1.0
            continue
        reference = c1 + tail * c2 + (0.0 if truncation is None else truncation[c])
        peaks[c], l2s[c] = peak(run, reference), relative_l2(run, reference)
    return Estimate(peaks, l2s, ratio)
