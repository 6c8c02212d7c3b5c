"""The nominal trajectory of the platform point P: pose (X, Y, phi) and its exact time derivatives.

The circle of SPEC section 2 is entered smoothly from rest through the phase
psi(t) = w Tr (2.5 s^4 - 3 s^5 + s^6), s = t / Tr, for t < Tr, and psi = w (Tr/2 + t - Tr) after,
so that velocity and acceleration start at zero and are continuous at t = Tr.
"""
from __future__ import annotations

import numpy as np

from planar3rrr.scenario import Trajectory


def phase(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """psi, psi', psi'' of the ramped circular motion."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * trajectory.frequency
    tr = trajectory.ramp_time
    s = np.clip(t / tr, 0.0, 1.0)
    ramp = t < tr
    psi = np.where(ramp, w * tr * (2.5 * s**4 - 3.0 * s**5 + s**6), w * (tr / 2.0 + t - tr))
    psi_d = np.where(ramp, w * (10.0 * s**3 - 15.0 * s**4 + 6.0 * s**5), w)
    psi_dd = np.where(ramp, (w / tr) * (30.0 * s**2 - 60.0 * s**3 + 30.0 * s**4), 0.0)
    return psi, psi_d, psi_dd


def nominal_pose(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose of P, its velocity and acceleration at times t, each (n, 3): columns X, Y, phi."""
    psi, pd, pdd = phase(trajectory, t)
    x0, y0 = trajectory.start
    r, a = trajectory.radius, trajectory.orientation_amplitude
    c, s = np.cos(psi), np.sin(psi)
    pose = np.column_stack([x0 + r * (c - 1.0), y0 + r * s, a * s])
    # d/dt f(psi) = f' psi';  d2/dt2 f(psi) = f'' psi'^2 + f' psi''
    vel = np.column_stack([-r * s * pd, r * c * pd, a * c * pd])
    acc = np.column_stack([
        -r * (c * pd**2 + s * pdd),
        r * (-s * pd**2 + c * pdd),
        a * (-s * pd**2 + c * pdd),
    ])
    return pose, vel, acc
