"""KED along a rigid motion: the time loop's call and its solution (docs/models.md).

Owns `simulate_motion` (build the robot, run the compiled loop, the solution `KedSolution`), the
physically meaningful range the loop checks (`elastic_bounds`), the consistent initial state
(`initial_state`), the call of the compiled kernel with what it needs from the model
(`integrate`, `newmark_run`, `time_loop`: the rigid joint forces, the second pass's constant
arrays; with `ked.integrator = "richardson"` a second run at 2 h, `ked_method.extrapolation`, with
"richardson3" three runs at 2 h, 4 h, 6 h, `ked_method.harmonic_extrapolation`; with
`integrate_sharing` a first-order run whose run at h carries the second pass too, `ked_method.shared_pass`), and the
same time loop in plain numpy, the kernel's check (`reference_time_loop`: `assembly` and
`newmark`, the second pass forced by `second_order`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.errors import SolverError
from planar_robot.limits import elastic_range
from planar_robot.shapes import sample_motion

from . import kernel
from . import newmark
from .assembly import arrow_inverse, system_equations
from .axial_force import forces_at, rigid_joint_forces
from .constraints import dependent_columns, expand, null_space_map, reduce_system
from .driving import driving_moments, pinned_drives
from .extrapolation import coarse_indices, extrapolate
from .harmonic_extrapolation import (RUN_STRIDE, STEP_RATIOS, extrapolate_harmonic, hermite_dense, lagrange_between,
                                     run_indices)
from .layout import RobotModel, build_robot, modes_of
from .quadratic import quadratic_constants
from .second_order import constraint_terms, forcing_history
from .servo import ServoRun, deviations, loop_arrays, servo_torque
from .terms import SECOND_ORDER_TERMS, Terms, terms_from_section

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.kinematics import RigidMotion


@dataclass(frozen=True)
class KedSolution:
    """KED along a rigid motion, at the integration times t: z = (dx, dy, eps) and its rates,
    the driving moments tau (n, 3) (root bending moments, rigid part included), all coordinates Q
    (with order 2 all of them the totals of both passes, Q1 + Q2), and with order 2 the first
    pass's platform rotation eps1 (n,), which the second pass's platform kinematics
    c = -1/2 eps1^2 (C_j - P) reads, and all its coordinates Q1 (the offset of an elbow on a rigid
    link reads them; both None with order 1). With `with_first` (order 2): the first pass's own
    driving moments tau1 (n, 3), and the states X = (Q, Q', Q'') of the sum and X1 of the first pass
    (3, n, N), which `ked_method.estimate` reads (None otherwise). With `alongside` (order 1): the
    two-pass Newmark solution at the same step (`with_first`'s fields), whose first pass is this
    run's Newmark run at h: what ked's estimate reads (`shared`; None otherwise). forces: the rigid
    joint forces (F, G) along the motion at the times t (`axial_force.rigid_joint_forces`; None
    without the geometric stiffness), which the loop's N0 read and the estimate's N0 read again."""

    t: np.ndarray
    z: np.ndarray
    z_d: np.ndarray
    z_dd: np.ndarray
    tau: np.ndarray
    Q: np.ndarray
    eps1: np.ndarray | None = None
    Q1: np.ndarray | None = None
    tau1: np.ndarray | None = None
    X: np.ndarray | None = None
    X1: np.ndarray | None = None
    shared: KedSolution | None = None
    e: np.ndarray | None = None
    forces: tuple[np.ndarray, np.ndarray] | None = None


def simulate_motion(scenario: Scenario, motion: RigidMotion, terms: Terms | None = None,
                    modes: int | None = None, order: int = 1, with_first: bool = False,
                    integrator: str | None = None, alongside: bool = False, servo: ServoRun | None = None
                    ) -> KedSolution:
    """Run KED along a given rigid motion (uniform times motion.t, from rest).

    modes: fixed-interface modes per link (negative: full FE model; None: the scenario's).
    order: 1 is the paper's linear KED (`ked`); 2 adds the second pass of `ked2` (the quadratic
    terms of `ked_method.quadratic` that the scenario's `[ked]` switches keep); the solution is
    then Q1 + Q2. integrator: `ked.integrator`'s choice (None: the scenario's; `integrate`).
    alongside (order 1): the Newmark run at h carries the second pass too, given as `shared`
    (`integrate_sharing`; ked's estimate at the run's own step reads it). Raises SolverError
    naming the time at which the solution left the physically
    meaningful range (`elastic_bounds`) or stopped being finite. servo: servo drives along the
    motion, the command (`ked_method.servo`: their gains and feedforward; tau is then the servo's
    moment and e the joint deviations (n, 3)); None: the prescribed drive."""
    if order not in (1, 2):
        raise ValueError(f"KED order must be 1 (ked) or 2 (ked2), not {order!r}")
    terms = terms_from_section(scenario.ked) if terms is None else terms
    modes = modes_of(scenario) if modes is None else modes
    model = build_robot(scenario, terms, modes, None if servo is None else servo.gains)
    load = servo.load(len(motion.t)) if servo is not None else (None if model.servo is None else
                                                                 np.zeros((len(motion.t), 3)))
    t = np.asarray(motion.t, float)
    h = t[1] - t[0]
    if not np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12):
        raise ValueError("simulate_motion needs uniform time steps")
    switches = np.array([getattr(terms, name) for name in SECOND_ORDER_TERMS])
    second = switches if order == 2 else None
    forces = rigid_joint_forces(model, motion) if model.terms.geometric_stiffness else None
    (X, tau, X1), both = integrate_sharing(model, motion, h, elastic_bounds(scenario, model), second,
                                           scenario.ked.integrator if integrator is None else integrator,
                                           switches if alongside and order == 1 else None, load=load,
                                           forces=forces)
    z = model.z_columns
    if model.servo is not None:  # the joint deviations (the servo's moment is tau already)
        sol = KedSolution(t, X[0][:, z], X[1][:, z], X[2][:, z], tau, X[0], X1[0][:, z[2]].copy() if order == 2
                          else None, X1[0] if order == 2 else None, e=deviations(model, X)[0], forces=forces)
        if order == 2 and with_first:
            tau1 = servo_torque(model, X1, load)
            sol = replace(sol, tau1=tau1, X=X, X1=X1)
        return sol
    if both is not None:
        Xb, taub, X1b, tau1 = both
        shared = KedSolution(t, Xb[0][:, z], Xb[1][:, z], Xb[2][:, z], taub, Xb[0], X1b[0][:, z[2]].copy(), X1b[0],
                             tau1, Xb, X1b, forces=forces)
        return KedSolution(t, X[0][:, z], X[1][:, z], X[2][:, z], tau, X[0], shared=shared, forces=forces)
    eps1 = X1[0][:, z[2]].copy() if order == 2 else None
    if order == 2 and with_first:  # the first pass's moments besides (its own, as `ked` gives them)
        tau1 = drives(model, motion, X1, kernel.first_pass_moments(model, motion, X1), None)
        return KedSolution(t, X[0][:, z], X[1][:, z], X[2][:, z], tau, X[0], eps1, X1[0], tau1, X, X1, forces=forces)
    return KedSolution(t, X[0][:, z], X[1][:, z], X[2][:, z], tau, X[0], eps1, X1[0] if order == 2 else None,
                       forces=forces)


def elastic_bounds(scenario: Scenario, model: RobotModel) -> np.ndarray:
    """Per coordinate of Q, the largest magnitude inside the physically meaningful range that the
    kernel checks as it goes (`planar_robot.limits.elastic_range`: no joint moved by more than its
    fraction of the shorter link): the elbow and platform translations within that distance, the
    platform's elastic rotation within it over the circumradius; modal coordinates only finite.
    The response's own check (`limits.check_response`) then applies the exact rule."""
    reach = elastic_range(scenario).max_joint_displacement
    bound = np.full(model.size, np.inf)
    for lm in model.links:
        bound[lm.boundary_columns[:2]] = reach  # the elbow translation d_B
    z = model.z_columns
    bound[z[:2]] = reach
    bound[z[2]] = reach / np.linalg.norm(scenario.robot.platform_vertices_local, axis=1).max()
    return bound


def time_loop(model: RobotModel, motion: RigidMotion, h: float, bound: np.ndarray,
              second_order: np.ndarray | None = None, load: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Q, Q', Q'') (3, n, N) and the driving moments (n, 3) at the times of the motion from rest,
    by the compiled kernel (`ked_method.kernel`); with `second_order` (the switches of its terms)
    the sum of both passes; load: a servo model's feedforward (n, 3). SolverError when the
    solution leaves `bound`."""
    X, tau, _ = integrate(model, motion, h, bound, second_order, load=load)
    return X, tau


def integrate(model: RobotModel, motion: RigidMotion, h: float, bound: np.ndarray,
              second_order: np.ndarray | None = None, integrator: str = "newmark", load: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`time_loop`'s X and moments, and the first pass X1 alone (X itself with one pass), by the
    integrator (`ked.integrator`): "newmark" at h, "richardson", the runs at h and 2 h
    extrapolated (`ked_method.extrapolation`), or "richardson3", the runs at 2 h, 4 h and 6 h
    extrapolated and interpolated onto h (`harmonic_runs`). load: the servos' feedforward (n, 3) (a servo model)."""
    return integrate_sharing(model, motion, h, bound, second_order, integrator, load=load)[0]


def integrate_sharing(model: RobotModel, motion: RigidMotion, h: float, bound: np.ndarray,
                      second_order: np.ndarray | None = None, integrator: str = "newmark",
                      alongside: np.ndarray | None = None, load: np.ndarray | None = None,
                      forces: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], tuple | None]:
    """`integrate`'s (X, tau, X1), and with `alongside` (a first-order run only: the switches of
    the second pass's terms) the two-pass Newmark run at h besides (X, tau, X1 and the first pass's
    moments tau1), None without:
    the run at h carries the second pass and its first pass is this run's, bit for bit (the
    compiled loop's first pass does not read the second), so a `ked` run and the two-pass run of
    its estimate at the same step share it. load: the servos' feedforward (n, 3) (a servo model).
    forces: the motion's `rigid_joint_forces` when at hand (None: computed here if the model's
    terms have the geometric stiffness)."""
    if alongside is not None and second_order is not None:
        raise ValueError("a second pass alongside needs a first-order run")
    # the kernel takes arrays: the rigid joint forces (for N0) and the second pass's constants
    if forces is None and model.terms.geometric_stiffness:
        forces = rigid_joint_forces(model, motion)
    dependent = dependent_columns(model, motion)  # the constraints' components of z (rigid_pinned links)
    x0 = initial_state(model, motion, dependent, load)
    # the rigid motion's inputs of the loop once: Richardson's coarse run reads them at its instants
    inputs = kernel.rigid_motion_inputs(model, motion, forces)
    if integrator == "richardson3":  # no run at h: three runs at 2 h, 4 h, 6 h, interpolated onto h
        if alongside is not None:
            raise ValueError("the 'richardson3' integrator has no Newmark run at h to carry a second pass alongside")
        return harmonic_runs(model, motion, h, x0, bound, forces, second_order, dependent, load, inputs), None
    fine = newmark_run(model, motion, h, x0, bound, forces, second_order if alongside is None else alongside,
                       dependent, load, inputs)
    both = None
    if alongside is not None:  # the first pass alone, and its moments, as a one-pass run gives them
        X1 = fine[2]
        both, fine = fine, (X1, drives(model, motion, X1, kernel.first_pass_moments(model, motion, X1), None), X1)
        both = (*both, fine[1])
    if integrator == "newmark":
        return fine, both
    if integrator != "richardson":
        raise ValueError(f"unknown KED integrator {integrator!r}: 'newmark', 'richardson' or 'richardson3'")
    idx = coarse_indices(len(motion.t))
    # the coarse run's motion as strided views (a motion is never written into; the loop's own
    # inputs, which it reads as C arrays, are copied at idx)
    coarse = newmark_run(model, sample_motion(motion, slice(0, None, 2)), 2.0 * h, x0, bound,
                         None if forces is None else forces_at(forces, idx), second_order, dependent,
                         None if load is None else load[idx], {name: x[idx] for name, x in inputs.items()})
    # into the fine run's own arrays, unless they are the shared run's first pass (`both` keeps it)
    owned = both is None
    X = extrapolate(fine[0], coarse[0], axis=1, overwrite=owned)
    X1 = X if fine[2] is fine[0] else extrapolate(fine[2], coarse[2], axis=1, overwrite=owned)
    return (X, extrapolate(fine[1], coarse[1], overwrite=owned), X1), both


def harmonic_runs(model: RobotModel, motion: RigidMotion, h: float, x0: np.ndarray, bound: np.ndarray,
                  forces: tuple[np.ndarray, np.ndarray] | None, second_order: np.ndarray | None,
                  dependent: np.ndarray, load: np.ndarray | None, inputs: dict[str, np.ndarray]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`integrate`'s (X, tau, X1) by `ked.integrator = "richardson3"` (`ked_method.harmonic_extrapolation`):
    Newmark at H, 2 H, 3 H (H = RUN_STRIDE h) on the motion's instants they visit, extrapolated,
    the states (quintic Hermite) and the moments (cubic) interpolated onto every instant of the motion."""
    n = len(motion.t)
    runs = []
    for ratio in STEP_RATIOS:
        stride = RUN_STRIDE * ratio
        idx = run_indices(n, stride)
        runs.append(newmark_run(model, sample_motion(motion, idx), stride * h, x0, bound,
                                None if forces is None else forces_at(forces, idx), second_order, dependent,
                                None if load is None else load[idx], {name: x[idx] for name, x in inputs.items()}))

    def combined(k: int) -> np.ndarray:
        X = extrapolate_harmonic([run[k] for run in runs], axis=1)
        return np.ascontiguousarray(hermite_dense(X, RUN_STRIDE, n, RUN_STRIDE * h))

    X = combined(0)
    X1 = X if runs[0][2] is runs[0][0] else combined(2)
    # the moments combined from the runs' own, as the two-run extrapolation does: a run's moments satisfy
    # its equations of motion, combined states between the runs' instants do not (a slider link's stiff
    # axial mode, without an h^2 expansion, is off in Q but compensated in Q'' in the run's own moments:
    # 20 % of a PRR leg's oscillating rail force); between the finest run's instants, a cubic through them
    tau = lagrange_between(extrapolate_harmonic([run[1] for run in runs]), RUN_STRIDE, n, 0, skip_first=False)
    return X, tau, X1


def newmark_run(model: RobotModel, motion: RigidMotion, h: float, x0: np.ndarray, bound: np.ndarray,
                forces: tuple[np.ndarray, np.ndarray] | None, second_order: np.ndarray | None,
                dependent: np.ndarray, load: np.ndarray | None = None, inputs: dict[str, np.ndarray] | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One Newmark run of the compiled loop along the motion from x0: X, the moments, X1 (`integrate`;
    load: the servo drives' load per step, None with the prescribed drive; inputs: the motion's
    `kernel.rigid_motion_inputs`, None: computed by the kernel)."""
    servo = None if model.servo is None else loop_arrays(model, load)
    X, tau, good, X1 = kernel.run(model, motion, h, x0, bound, forces, quadratic_constants(model), second_order,
                                  dependent, servo, inputs)
    if model.servo is not None:  # the servo's moment, of its deviation
        tau = servo_torque(model, X, load)
    else:
        tau = drives(model, motion, X, tau, None if second_order is None else X1)
    if good < len(motion.t) - 1:
        bad = min(good + kernel.CHECK_EVERY, len(motion.t) - 1)
        raise SolverError(f"KED left the physically meaningful range (an elbow or platform joint moved by more "
                          f"than {bound[model.z_columns[0]]:.3g} m, or a value not finite) at t = "
                          f"{motion.t[bad]:.6g} s (checked inside at t = {motion.t[good]:.6g} s)",
                          float(motion.t[good]))
    return X, tau, X1


def drives(model: RobotModel, motion: RigidMotion, X: np.ndarray, tau: np.ndarray,
           X1: np.ndarray | None) -> np.ndarray:
    """The compiled loop's moments tau of the states X, with the efforts of the legs it leaves to
    the model: the pinned legs' (`pinned_drives`) and an active link's on a rigid link
    (`driving_moments`), both with ked2's first pass X1 (None: a first-order solution)."""
    if any(lm.kind in ("pinned", "rigid_pinned") for lm in model.links):  # those legs' efforts, from the solution
        tau = pinned_drives(model, motion, X[0], X[1], X[2], tau, None if X1 is None else tuple(X1))
    legs = [lm.chain for lm in model.links if lm.kind == "active_on_rigid"]
    if legs:  # an active link on a rigid link: its tip carries ked2's offset c_a(Q1) besides T Q
        moments = driving_moments(model, motion, X[0], X[1], None if X1 is None else tuple(X1),
                                  kinds=("active_on_rigid",))
        tau[:, legs] = moments[:, legs]
    return tau


def initial_state(model: RobotModel, motion: RigidMotion, dependent: np.ndarray | None = None,
                  load: np.ndarray | None = None) -> np.ndarray:
    """(Q, Q', Q'') at t_0: at rest, with the consistent acceleration (least squares: massless
    coordinates have none); zero when the motion starts at rest and unloaded. With rigid_pinned
    links (dependent: `constraints.dependent_columns`) on their constraints' null space. load: the
    servos' feedforward (n, 3) (a servo model)."""
    x0 = np.zeros((3, model.size))
    start = [x[0] for x in (motion.theta_d, motion.theta_dd, motion.beta_d, motion.beta_dd,
                            motion.elbow_dd, motion.pose_dd)] + ([] if load is None else [load[0]])
    if not np.any(model.gravity) and not any(np.any(x) for x in start):
        return x0
    idx = np.array([0])
    M0, C0, K0, f0 = system_equations(model, motion, idx, servo_load=None if load is None else load[:1])
    if dependent is not None and len(dependent):
        pm = null_space_map(model, motion, idx, dependent)
        M0, C0, K0, f0 = reduce_system(model, pm, M0, C0, K0, f0)
        x0[2] = np.linalg.lstsq(M0[0], f0[0], rcond=None)[0]
        return np.stack(expand(model, pm, tuple(x[None] for x in x0))).reshape(3, model.size)
    x0[2] = np.linalg.lstsq(M0[0], f0[0], rcond=None)[0]
    return x0


def reference_time_loop(model: RobotModel, motion: RigidMotion, h: float, order: int = 1,
                        load: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same time loop in plain numpy (`system_equations` and `newmark.integrate`; order 2 adds
    the second pass forced by `second_order.forcing_history`): the check of the kernel. With
    rigid_pinned links, on the null space of their constraints (`constraints.reduce_system`:
    z = N zeta, and in the second pass z = N zeta + z_p with the constraints' second-order part)."""
    def solve(assemble):
        return newmark.integrate(assemble, len(motion.t) - 1, h, inverse=lambda S: arrow_inverse(model, S))

    dependent = dependent_columns(model, motion)
    z = model.z_columns

    def system(idx, f=None, zp=None):
        M, C, K, f0 = system_equations(model, motion, idx, servo_load=None if load is None else load[idx])
        f0 = f0 if f is None else f[idx]
        if not len(dependent):
            return M, C, K, f0
        if zp is not None:  # the particular part's residual M z_p'' + C z_p' + K z_p, moved to the load
            f0 = f0 - sum(np.einsum("nij,nj->ni", X[:, :, z], p[idx]) for X, p in zip((K, C, M), zp))
        return reduce_system(model, null_space_map(model, motion, idx, dependent), M, C, K, f0)

    def full(X, zp=None):
        if not len(dependent):
            return X
        idx = np.arange(len(motion.t))
        return expand(model, null_space_map(model, motion, idx, dependent), X, zp)

    Q, V, A = full(solve(system))
    if order == 2:  # pass 2: the same system, forced by the quadratic terms of pass 1
        f2 = forcing_history(model, motion, Q, V, A)
        zp = None
        if len(dependent):
            zp = constraint_terms(model, motion, np.arange(len(motion.t)), Q, V, A, dependent).zp
        Q2, V2, A2 = full(solve(lambda idx: system(idx, f2, zp)), zp)
        Q, V, A = Q + Q2, V + V2, A + A2
    return Q, V, A
