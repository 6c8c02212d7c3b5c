"""Pose tables: the nominal pose of P read from a CSV file (`trajectory.kind = "table"`).

The file has the columns t, X, Y, phi (s, m, m, rad). Between the samples the pose is a quintic
interpolating spline (C4: both models differentiate the pose twice, and the KED step is finer than
the samples), clamped to rest at t = 0 (velocity and acceleration zero, as the models start at rest)
and at the end to the velocity and acceleration of the unclamped (not-a-knot) spline. Velocity and acceleration are the
spline's own derivatives, never finite differences of the samples.

Every check names the file and the problem: the header and its columns, finite numbers, strictly
increasing t starting at 0, enough samples for the spline, a table that covers the duration, and a
start at rest (the velocity the first samples imply, from the unclamped spline).
"""
from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import BSpline, make_interp_spline

from planar_robot.errors import ScenarioError
from planar_robot.limits import MAX_COORDINATE

COLUMNS = ["t", "X", "Y", "phi"]
DEGREE = 5  # quintic: C4
MIN_SAMPLES = DEGREE + 1
# A table starts at rest when the speed its first samples imply is below this fraction of its peak
# speed (translation and rotation separately).
REST_TOLERANCE = 1e-3
ROUND_OFF_SPEED = 1e-9  # m/s or rad/s: a table at rest implies speeds of round-off size only
# Largest magnitude of a value (s, m, rad): far beyond any robot's reach, turn or run, and far below
# the 1e154 whose square overflows inside the spline's linear algebra ("SVD did not converge").
MAX_VALUE = MAX_COORDINATE


def _error(message: str) -> Exception:
    return ScenarioError(message)


@dataclass(frozen=True)
class PoseTable:
    """Sampled poses (n,3) at times t (n,), and the clamped quintic spline through them."""

    path: str
    t: np.ndarray
    pose: np.ndarray
    spline: BSpline = field(repr=False, compare=False)

    @property
    def end(self) -> float:
        return float(self.t[-1])

    @property
    def content_hash(self) -> str:
        """Hash of the sampled numbers (not of the path): what a run's cache key holds."""
        return hashlib.sha256(np.ascontiguousarray(np.column_stack([self.t, self.pose])).tobytes()).hexdigest()

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, velocity, acceleration (each (n,3)) at times t within the table."""
        t = np.asarray(t, dtype=float)
        return self.spline(t), self.spline(t, 1), self.spline(t, 2)

    def rest_windows(self, duration: float) -> list[tuple[float, float]]:
        """Intervals of equal consecutive samples after the motion has started (the stops)."""
        still = np.all(np.diff(self.pose, axis=0) == 0.0, axis=1)
        moving = np.flatnonzero(~still)
        if moving.size == 0:
            return []
        windows, k = [], int(moving[0])
        while k < len(still):
            if still[k]:
                j = k
                while j < len(still) and still[j]:
                    j += 1
                if self.t[k] < duration:
                    windows.append((float(self.t[k]), float(min(self.t[j], duration))))
                k = j
            else:
                k += 1
        return windows


def _numbers(path: Path, table: pd.DataFrame) -> np.ndarray:
    """The table's values as floats; the first value that is not a finite number is named."""
    values = table.apply(pd.to_numeric, errors="coerce").to_numpy(float)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = (int(x[0]) for x in np.nonzero(bad))
        raise _error(f"{path}: line {row + 2}, column {COLUMNS[col]}: {table.iat[row, col]!r} is not a finite number")
    huge = np.abs(values) > MAX_VALUE
    if huge.any():
        row, col = (int(x[0]) for x in np.nonzero(huge))
        raise _error(f"{path}: line {row + 2}, column {COLUMNS[col]}: {table.iat[row, col]!r} is out of range "
                     f"(a pose table's values lie within +-{MAX_VALUE:g} s, m, rad)")
    return values


def free_spline(t: np.ndarray, pose: np.ndarray) -> BSpline:
    """The not-a-knot quintic spline through the samples (no end conditions imposed)."""
    return make_interp_spline(t, pose, k=DEGREE, axis=0)


def rest_spline(t: np.ndarray, pose: np.ndarray) -> BSpline:
    """The quintic spline clamped to rest at t = 0 (velocity and acceleration zero); at the end,
    velocity and acceleration of the free spline (a table need not end at rest)."""
    free = free_spline(t, pose)
    zero = np.zeros(pose.shape[1])
    bc = ([(1, zero), (2, zero)], [(1, free(t[-1], 1)), (2, free(t[-1], 2))])
    return make_interp_spline(t, pose, k=DEGREE, bc_type=bc, axis=0)


def _check_start_at_rest(path: Path, t: np.ndarray, pose: np.ndarray) -> None:
    """Refuse a table whose first samples imply a velocity: the models start at rest."""
    free = free_spline(t, pose)
    v0 = free(0.0, 1)
    fine = np.linspace(0.0, t[-1], 20 * len(t))
    v = free(fine, 1)
    for part, unit in ((slice(0, 2), "m/s"), (slice(2, 3), "rad/s")):
        peak = np.max(np.linalg.norm(v[:, part], axis=1))
        if np.linalg.norm(v0[part]) > max(REST_TOLERANCE * peak, ROUND_OFF_SPEED):
            raise _error(
                f"{path}: the table does not start at rest: its first samples imply a velocity "
                f"(X', Y', phi') = ({v0[0]:.4g} m/s, {v0[1]:.4g} m/s, {v0[2]:.4g} rad/s) at t = 0 "
                f"(more than {REST_TOLERANCE:g} of its peak {peak:.4g} {unit}); the models start at rest, "
                "so begin the table with a smooth start from rest")


def read_pose_table(path: str | Path, duration: float | None = None) -> PoseTable:
    """Read and check a pose table; `duration` (s), if given, must be covered by it."""
    from planar_robot.files import read_table_bytes

    path = Path(path)
    # a regular file, its size and rows bounded, before anything is parsed
    data = read_table_bytes(path, "trajectory.file: pose table", _error)
    try:
        table = pd.read_csv(io.BytesIO(data), dtype=str, skipinitialspace=True, keep_default_na=False)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as err:
        raise _error(f"{path}: not a CSV table with columns {', '.join(COLUMNS)}: {err}") from None
    header = [str(c).strip() for c in table.columns]
    if sorted(header) != sorted(COLUMNS) or len(header) != len(COLUMNS):
        raise _error(f"{path}: the header must name the columns {', '.join(COLUMNS)} "
                     f"(s, m, m, rad), found {', '.join(header) or 'none'}")
    table.columns = header
    table = table[COLUMNS]
    values = _numbers(path, table)
    t, pose = values[:, 0], values[:, 1:]
    if len(t) < MIN_SAMPLES:
        raise _error(f"{path}: {len(t)} sample(s); a quintic spline needs at least {MIN_SAMPLES}")
    if t[0] != 0.0:
        raise _error(f"{path}: t must start at 0, the first sample is at t = {t[0]:g} s")
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0)) + 1
        raise _error(f"{path}: t must increase strictly: line {k + 2} has t = {t[k]:g} s after {t[k - 1]:g} s")
    if duration is not None and t[-1] < duration * (1.0 - 1e-12):
        raise _error(f"{path}: the table covers t = 0 .. {t[-1]:g} s, less than trajectory.duration = {duration:g} s")
    _check_start_at_rest(path, t, pose)
    return PoseTable(str(path), t, pose, rest_spline(t, pose))
