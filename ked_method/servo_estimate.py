"""A servo run's estimate of its own discrepancy against the nonlinear reference (docs/models.md,
docs/howto/servo.md): the prescribed drive's estimate (`ked_method.estimate`) on the servo model.

With servo drives the joint deviations e_i are coordinates of Q (`ked_method.servo`): the
perturbation series Q = Q1 + Q2 + ... of the prescribed drive carries them like the elastic
coordinates, the second pass reaching e as any deflection. So a servo run's estimate is built as
a prescribed run's, from the same series along the commanded motion: the first pass c1 and the
second-order part c2 of each channel, the series' ratio rho (`estimate.series_ratio` on the servo
model: its forcing and its mass, the rotor's J on e included) and what the discarded modes add
(`ked_method.truncation`, which holds a servo link's root rotation with its boundary: e is kept,
not a mode), summed as c1 + c2 / (1 - rho) + d (`estimate.estimate`). `ked`'s estimate runs both
passes on the coarser step `servo_coarse_factor` gives (the servo's frequency resolved as the run
resolves it), `ked2`'s reads the run's own two passes.

The channels: the prescribed drive's (dx, dy, dphi, tau_i - tau_i,rigid with tau the servo's
moment, every gauge), and the joint deviations e_1..e_3: a servo response's outputs (the servo's
tracking error), which the reference computes alike (its rotor's angle less the command), and a
coordinate of the same series, so their estimate costs nothing more (on the servo study it met the
criterion as the other channels did: 67 of 74 rows above 0.3 %). Their truncation part is zero:
the discarded fixed-interface modes hold e.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planar_robot.discrepancy import Estimate, channels
from planar_robot.drive import SERVO_STEP_WARNING, servo_inertia
from planar_robot.dynamics import driving_moments as rigid_moments
from planar_robot.response import DEVIATIONS, Response

from .axial_force import motion_at
from .estimate import COARSE_STEPS, ESTIMATE_INTEGRATOR, estimate, series_ratio
from .layout import build_robot, modes_of
from .output import solution_response
from .servo import ServoRun, deviations
from .simulation import simulate_motion
from .terms import terms_from_section
from .truncation import truncation_channels

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.kinematics import RigidMotion

    from .simulation import KedSolution
    from .terms import Terms


def servo_coarse_factor(scenario: Scenario) -> int:
    """The largest k <= COARSE_STEPS whose k time steps divide the output step and resolve every
    servo as the run's own step check asks (omega k h <= SERVO_STEP_WARNING, `check_servo_step`:
    its frequency within 1 %); 1 when none coarser does."""
    d = scenario.discretization
    per_output = int(round(d.output_step / d.time_step))
    J = servo_inertia(scenario)
    stiffness = np.array(scenario.drive.stiffness, float)
    omega = float(np.max(np.sqrt(stiffness[J > 0] / J[J > 0]), initial=0.0))
    return max(k for k in range(1, COARSE_STEPS + 1)
               if per_output % k == 0 and (k == 1 or omega * k * d.time_step <= SERVO_STEP_WARNING))


def servo_channels(response: Response, rigid: Response) -> dict[str, np.ndarray]:
    """The channels of a servo run's estimate, in the response's order: dx, dy, dphi, tau_i -
    tau_i,rigid, e_1..e_3, then the gauges (`planar_robot.discrepancy.estimated_channels` with e)."""
    return {**channels(response, rigid), **dict(zip(DEVIATIONS, response.deviation.T)), **response.gauges}


def servo_two_passes(scenario: Scenario, motion: RigidMotion, run: ServoRun, terms: Terms
                     ) -> tuple[RigidMotion, KedSolution]:
    """ked's estimate's run: both passes by Newmark along the motion's every k-th instant
    (`servo_coarse_factor`), the feedforward taken there; that motion and the solution."""
    idx = np.arange(0, len(motion.t), servo_coarse_factor(scenario))
    coarse = motion_at(motion, idx)
    ff = None if run.feedforward is None else run.load(len(motion.t))[idx]
    return coarse, simulate_motion(scenario, coarse, terms, order=2, with_first=True,
                                   integrator=ESTIMATE_INTEGRATOR, servo=ServoRun(run.gains, ff))


def servo_run_estimate(scenario: Scenario, motion: RigidMotion, run: ServoRun, terms: Terms | None, order: int,
                       solution: KedSolution | None = None, response: Response | None = None) -> Estimate:
    """The estimate of a servo run of `order` along the commanded motion `motion` (`servo_run`):
    from its own two-pass solution (ked2, run `with_first`; response: its response, else computed
    here) or for ked (solution None) from both passes on the coarser step (`servo_two_passes`)."""
    terms = terms_from_section(scenario.ked) if terms is None else terms
    if solution is None:
        motion, solution = servo_two_passes(scenario, motion, run, terms)
        response = None
    model = build_robot(scenario, terms, modes_of(scenario), run.gains)
    both = response if response is not None else solution_response(
        scenario, motion, solution.z, solution.tau, solution.Q, solution.eps1, solution.Q1, terms, solution.e)
    first = solution_response(scenario, motion, solution.X1[0][:, model.z_columns], solution.tau1, solution.X1[0],
                              None, None, terms, deviations(model, solution.X1)[0])
    # the rigid moments along the commanded motion at the output instants (tau - tau_rigid)
    idx = np.rint(both.t / (motion.t[1] - motion.t[0])).astype(int)
    rigid = Response.from_errors(both.t, np.zeros((len(idx), 3)), rigid_moments(scenario, motion_at(motion, idx)))
    c1, c12 = servo_channels(first, rigid), servo_channels(both, rigid)
    truncation = truncation_channels(scenario, model, motion, solution.X1, solution.X, idx, solution.forces)
    truncation.update({c: np.zeros(len(idx)) for c in DEVIATIONS})   # e is held by the discarded modes
    return estimate(order, c1, {c: c12[c] - c1[c] for c in c1},
                    series_ratio(model, motion, solution.X1, solution.X, solution.forces),
                    truncation)
