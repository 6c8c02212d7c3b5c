"""The nominal trajectory of the platform point P: pose (X, Y, phi) and its exact time derivatives,
for each trajectory kind, and the windows where it stands still after a stop.

- `circle` (docs/models.md): the circle entered smoothly from rest through the phase
  psi(t) = w Tr (2.5 s^4 - 3 s^5 + s^6), s = t / Tr, for t < Tr, and psi = w (Tr/2 + t - Tr) after,
  so that velocity and acceleration start at zero and are continuous at t = Tr.
- `table`: a quintic spline through the samples of a CSV file (`planar_robot.pose_table`).
- `point_to_point`: rest-to-rest segments between waypoints W_k, each
  x = W_k + (W_k+1 - W_k) s(tau), tau = (t - t_k) / T_k, with the 7th-order profile
  s = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 (velocity, acceleration and jerk zero at both ends:
  jerk-continuous), followed by a dwell at W_k+1; after the last dwell P stays at the last waypoint.
"""
from __future__ import annotations

import numpy as np

from planar_robot.description import Trajectory


def phase(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """psi, psi', psi'' of the ramped circular motion."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * trajectory.frequency
    tr = trajectory.ramp_time
    s = np.clip(t / tr, 0.0, 1.0)
    ramp = t < tr
    s2, s3, s4, s5 = s**2, s**3, s**4, s**5  # each power once (they are pow calls, not products)
    psi = np.where(ramp, w * tr * (2.5 * s4 - 3.0 * s5 + s**6), w * (tr / 2.0 + t - tr))
    psi_d = np.where(ramp, w * (10.0 * s3 - 15.0 * s4 + 6.0 * s5), w)
    psi_dd = np.where(ramp, (w / tr) * (30.0 * s2 - 60.0 * s3 + 30.0 * s4), 0.0)
    return psi, psi_d, psi_dd


def circle_pose(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, velocity, acceleration of the ramped circle."""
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


def rest_to_rest(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 7th-order rest-to-rest profile s(tau) on [0, 1] and its first two derivatives in tau."""
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**4 * (35.0 - 84.0 * tau + 70.0 * tau**2 - 20.0 * tau**3)
    s_d = 140.0 * tau**3 * (1.0 - tau) ** 3
    s_dd = 420.0 * tau**2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau)
    return s, s_d, s_dd


def segment_starts(trajectory: Trajectory) -> np.ndarray:
    """Start time of each point-to-point segment (each is followed by the dwell)."""
    T = np.asarray(trajectory.segment_times, dtype=float)
    return np.concatenate([[0.0], np.cumsum(T + trajectory.dwell)[:-1]])


def point_to_point_pose(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, velocity, acceleration of the rest-to-rest segments through the waypoints."""
    t = np.asarray(t, dtype=float)
    W = np.asarray(trajectory.waypoints, dtype=float)
    T = np.asarray(trajectory.segment_times, dtype=float)
    starts = segment_starts(trajectory)
    # the segment each instant belongs to: the last one started (its dwell included)
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(T) - 1)
    s, s_d, s_dd = rest_to_rest((t - starts[k]) / T[k])
    step = W[k + 1] - W[k]
    return (W[k] + step * s[:, None], step * (s_d / T[k])[:, None], step * (s_dd / T[k] ** 2)[:, None])


def nominal_pose(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose of P, its velocity and acceleration at times t, each (n, 3): columns X, Y, phi."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if trajectory.kind == "table":
        return trajectory.table.evaluate(t)
    if trajectory.kind == "point_to_point":
        return point_to_point_pose(trajectory, t)
    return circle_pose(trajectory, t)


def rest_windows(trajectory: Trajectory) -> list[tuple[float, float]]:
    """The intervals (t0, t1) within the duration where P stands still after a stop: the dwells of a
    point-to-point motion, the runs of equal samples of a table; none for the circle."""
    if trajectory.kind == "point_to_point":
        ends = segment_starts(trajectory) + np.asarray(trajectory.segment_times)
        windows = [(float(e), float(e + trajectory.dwell)) for e in ends]
        # after the last segment P stays at the last waypoint until the end of the run
        windows[-1] = (windows[-1][0], max(windows[-1][1], trajectory.duration))
        return [(a, min(b, trajectory.duration)) for a, b in windows if a < min(b, trajectory.duration)]
    if trajectory.kind == "table":
        return trajectory.table.rest_windows(trajectory.duration)
    return []


def end_time(trajectory: Trajectory) -> float:
    """The last instant the trajectory is defined at (a table's last sample; otherwise unbounded)."""
    return trajectory.table.end if trajectory.kind == "table" else float("inf")
