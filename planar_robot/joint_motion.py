"""Joint-motion files: a given motor motion theta_i(t) (CSV with columns t, theta1, theta2, theta3).

Used to drive the models with a corrected joint motion (inverse dynamics) instead of the rigid
inverse kinematics of the trajectory. Between the file's samples the motion is a C2 cubic spline,
so velocities and accelerations are defined everywhere.
"""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planar_robot.scenario import ScenarioError

COLUMNS = ["t", "theta1", "theta2", "theta3"]


@dataclass(frozen=True)
class JointMotion:
    """Sampled motor angles theta (n,3) at times t (n,)."""

    t: np.ndarray
    theta: np.ndarray

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.theta.shape != (len(self.t), 3):
            raise ScenarioError(f"joint motion: expected t (n,) and theta (n,3), got {self.t.shape}, {self.theta.shape}")
        if len(self.t) < 4:
            raise ScenarioError("joint motion: at least 4 samples are needed")
        if not np.all(np.isfinite(self.theta)) or not np.all(np.isfinite(self.t)):
            raise ScenarioError("joint motion: non-finite value")
        steps = np.diff(self.t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise ScenarioError(f"joint motion: times must increase (at t = {float(self.t[k + 1])!r} s)")

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """theta, theta', theta'' at times t (each (n,3)); t must lie within the file's span."""
        t = np.asarray(t, dtype=float)
        lo, hi = self.t[0], self.t[-1]
        span = 1e-9 * max(1.0, hi - lo)
        if t.min() < lo - span or t.max() > hi + span:
            outside = t[(t < lo - span) | (t > hi + span)][0]
            raise ScenarioError(f"joint motion covers t = {float(lo)!r} .. {float(hi)!r} s, not t = {outside:.6g} s")
        from scipy.interpolate import CubicSpline  # here: a run without a joint-motion file does not load it

        spline = CubicSpline(self.t, self.theta, axis=0)
        tc = np.clip(t, lo, hi)
        return spline(tc), spline(tc, 1), spline(tc, 2)

    def write_csv(self, path: str | Path) -> None:
        from planar_robot.response import write_table

        write_table(path, dict(zip(COLUMNS, [self.t, *self.theta.T])))


def read_joint_motion(path: str | Path) -> JointMotion:
    """Read a joint-motion CSV; a missing column or file is a ScenarioError naming it."""
    import pandas as pd

    from planar_robot.files import read_table_bytes

    path = Path(path)
    # a regular file, its size and rows bounded, before anything is parsed
    data = read_table_bytes(path, "joint-motion file", ScenarioError)
    try:
        table = pd.read_csv(io.BytesIO(data))
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError, OSError) as err:
        raise ScenarioError(f"joint-motion file {path}: not a readable CSV table ({err})") from None
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ScenarioError(f"{path}: missing column(s) {', '.join(missing)}; expected {', '.join(COLUMNS)}")
    values = table[COLUMNS].apply(pd.to_numeric, errors="coerce")
    bad = values.isna() & table[COLUMNS].notna() | table[COLUMNS].isna()
    if bad.to_numpy().any():
        row, col = np.argwhere(bad.to_numpy())[0]
        value = table[COLUMNS].iat[row, col]
        shown = "an empty cell" if pd.isna(value) else repr(str(value))  # never np.float64(...)
        raise ScenarioError(f"{path}: row {row + 1}, column {COLUMNS[col]}: {shown} is not a number")
    try:
        return JointMotion(values["t"].to_numpy(float), values[COLUMNS[1:]].to_numpy(float))
    except ScenarioError as err:
        raise ScenarioError(f"{path}: {err}") from None
