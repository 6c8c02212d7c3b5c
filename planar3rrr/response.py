"""The response table every model produces (SPEC section 4) and atomic CSV writing.

Columns: t, dx, dy, dphi (platform errors: actual minus nominal pose of P, m and rad) and
tau1, tau2, tau3 (moments the motors apply to the active links, N m, counter-clockwise positive).
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from planar3rrr.scenario import Scenario

COLUMNS = ["t", "dx", "dy", "dphi", "tau1", "tau2", "tau3"]
ERRORS = ["dx", "dy", "dphi"]
MOMENTS = ["tau1", "tau2", "tau3"]


@dataclass(frozen=True)
class Response:
    t: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    dphi: np.ndarray
    tau: np.ndarray  # (n, 3)

    @classmethod
    def from_errors(cls, t: np.ndarray, errors: np.ndarray, tau: np.ndarray) -> "Response":
        """Build from the (n,3) pose errors and (n,3) moments."""
        return cls(np.asarray(t, float), errors[:, 0], errors[:, 1], errors[:, 2], np.asarray(tau, float))

    @property
    def errors(self) -> np.ndarray:
        return np.column_stack([self.dx, self.dy, self.dphi])

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(dict(zip(COLUMNS, [self.t, self.dx, self.dy, self.dphi, *self.tau.T])))

    def write_csv(self, path: str | Path) -> None:
        write_table(path, self.to_frame())


def read_response(path: str | Path) -> Response:
    table = pd.read_csv(path)
    return Response(table["t"].to_numpy(), table["dx"].to_numpy(), table["dy"].to_numpy(),
                    table["dphi"].to_numpy(), table[MOMENTS].to_numpy())


def pose_errors(scenario: Scenario, t: np.ndarray, actual_pose: np.ndarray) -> np.ndarray:
    """Actual minus nominal pose of P (n,3) at times t."""
    from planar3rrr.trajectory import nominal_pose

    nominal, _, _ = nominal_pose(scenario.trajectory, t)
    return np.asarray(actual_pose) - nominal


def write_table(path: str | Path, table: pd.DataFrame | dict) -> None:
    """Write a CSV atomically: a temporary file in the same folder, then a rename, so that no
    partial file is ever left behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = table if isinstance(table, pd.DataFrame) else pd.DataFrame(table)
    write_atomic(path, frame.to_csv(index=False, float_format="%.10e"))


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


UMASK = _current_umask()


def usual_permissions(path: str | Path) -> None:
    """Give a file made by mkstemp (mode 0600) the mode of an ordinary new file (0666 minus the
    umask: 0644 by default), so results and a shared cache stay readable by others."""
    os.chmod(path, 0o666 & ~UMASK)


def write_atomic(path: str | Path, text: str) -> None:
    """Write text to path through a temporary file and os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        usual_permissions(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
