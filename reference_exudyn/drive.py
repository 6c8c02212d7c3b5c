"""The motor drive of the Exudyn models: the prescribed active-link angle theta_i(t) as the rotation
offset of the base joint, either as an Exudyn symbolic user function (run in C++) or as a plain
Python callback reading a table.

Symbolic drive (default for `trajectory.kind = "circle"` without a joint-motion file): the rigid
inverse kinematics of the ramped circle (SPEC section 2) written once in closed form and recorded
by `exudyn.symbolic`, so the Newton loop never calls Python. The same expression builder also runs
on numpy (`circle_drive_angles`), which lets tests compare it with `planar3rrr.kinematics`.

Table drive: theta_i sampled by `planar3rrr.kinematics.commanded_motion` on the integration grid
(exact there; generalized-alpha evaluates constraints at the end of the step) and interpolated
linearly in between; used for joint-motion files, other trajectory kinds and the benchmark's
callback model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from planar3rrr.scenario import Scenario


@dataclass(frozen=True)
class _Ops:
    """The few functions the closed-form IK needs, for numpy or for exudyn.symbolic."""

    sin: Callable
    cos: Callable
    atan2: Callable
    acos: Callable
    sqrt: Callable
    where: Callable  # where(condition, a, b)


NUMPY_OPS = _Ops(np.sin, np.cos, np.arctan2, np.arccos, np.sqrt, np.where)


def _symbolic_ops() -> _Ops:
    import exudyn as exu

    es = exu.symbolic
    return _Ops(es.sin, es.cos, es.atan2, es.acos, es.sqrt, es.IfThenElse)


def _circle_drive_delta(scenario: Scenario, chain: int, t: Any, ops: _Ops) -> Any:
    """theta_chain(t) - theta_chain(0) for the ramped circle, as an expression in t built from ops.

    The base angle of A->C is taken relative to its initial direction (atan2 of cross and dot),
    so the expression has no branch cut unless the chain turns by more than pi."""
    tr = scenario.trajectory
    rob = scenario.robot
    w = 2.0 * math.pi * tr.frequency
    T = tr.ramp_time
    x0, y0 = tr.start
    r, a = tr.radius, tr.orientation_amplitude
    l1, l2 = rob.active_length, rob.passive_length
    cx, cy = (float(v) for v in rob.platform_vertices_local[chain])
    ax, ay = (float(v) for v in rob.base_joints[chain])
    branch = float(rob.elbow_branches[chain])

    s = t / T
    s2 = s * s
    s4 = s2 * s2
    # phase psi(t): polynomial ramp from rest, then uniform rotation (continuous to 2nd derivative)
    psi = ops.where(t < T, (w * T) * (s4 * (2.5 + s * (-3.0 + s))), w * (t - 0.5 * T))
    sp, cp = ops.sin(psi), ops.cos(psi)
    px = x0 + r * (cp - 1.0)
    py = y0 + r * sp
    phi = a * sp
    c, sn = ops.cos(phi), ops.sin(phi)
    dx = px + c * cx - sn * cy - ax  # D = C - A
    dy = py + sn * cx + c * cy - ay

    # the same quantities at t = 0 (psi = 0), as plain numbers
    dx0 = x0 + cx - ax
    dy0 = y0 + cy - ay
    dist0 = math.hypot(dx0, dy0)
    gamma0 = math.acos((l1 * l1 + dist0 * dist0 - l2 * l2) / (2.0 * l1 * dist0))

    dist2 = dx * dx + dy * dy
    dist = ops.sqrt(dist2)
    gamma = ops.acos((l1 * l1 + dist2 - l2 * l2) / (2.0 * l1 * dist))
    turn = ops.atan2(dx0 * dy - dy0 * dx, dx0 * dx + dy0 * dy)
    return turn + branch * (gamma - gamma0)


def circle_drive_angles(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    """The drive angles minus their initial values (n,3), evaluated with numpy from the very
    expression the symbolic drive records (for tests and diagnostics)."""
    t = np.asarray(t, dtype=float)
    return np.column_stack([_circle_drive_delta(scenario, i, t, NUMPY_OPS) for i in range(3)])


def symbolic_available(scenario: Scenario, joint_motion: Any) -> bool:
    """The closed-form symbolic drive exists for the circle trajectory without a joint-motion file."""
    return joint_motion is None and scenario.trajectory.kind == "circle"


def make_symbolic_offset(scenario: Scenario, chain: int) -> Callable:
    """GenericJoint offset function (6-vector, rotation about z last) to be recorded symbolically.

    Built by a factory so every chain's constants are bound at recording time."""
    ops = _symbolic_ops()

    def offsetUserFunction(mbs, t, itemNumber, offsetUserFunctionParameters):  # noqa: N802 (Exudyn's name)
        return [0.0, 0.0, 0.0, 0.0, 0.0, _circle_drive_delta(scenario, chain, t, ops)]

    return offsetUserFunction


class TableDrive:
    """theta_i(t) - theta_i(0) tabulated on a uniform grid t_k = k h, read by Python callbacks."""

    def __init__(self, theta: np.ndarray, theta_d: np.ndarray, step: float) -> None:
        self.delta = np.asarray(theta, dtype=float) - np.asarray(theta, dtype=float)[0]
        self.rate = np.asarray(theta_d, dtype=float)
        self.step = float(step)
        self.last = len(self.delta) - 1

    def _interp(self, table: np.ndarray, chain: int, t: float) -> float:
        x = t / self.step
        k = min(max(int(math.floor(x)), 0), self.last - 1)
        f = x - k
        if abs(f) < 1e-9:  # on the grid (the usual case): the exact sample
            return float(table[k, chain])
        if abs(f - 1.0) < 1e-9:
            return float(table[k + 1, chain])
        return float((1.0 - f) * table[k, chain] + f * table[k + 1, chain])

    def offset_function(self, chain: int) -> Callable:
        def offset(mbs, t, itemNumber, offsetUserFunctionParameters):
            return [0.0, 0.0, 0.0, 0.0, 0.0, self._interp(self.delta, chain, t)]

        return offset

    def offset_rate_function(self, chain: int) -> Callable:
        def offset_t(mbs, t, itemNumber, offsetUserFunctionParameters):
            return [0.0, 0.0, 0.0, 0.0, 0.0, self._interp(self.rate, chain, t)]

        return offset_t
