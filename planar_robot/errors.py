"""The error types every package raises, and the exit code each one means on the command line.

- `InputError` (exit 2): a file, key, option or value given by the user is wrong; raised before any
  simulation starts (`ScenarioError` and `studies.table_checks.StudyError` are its kinds).
- `SolverError` (exit 1): a model failed, or returned a result outside the physically meaningful
  range (`planar_robot.limits.check_response`); the message names the time reached.
- an `OSError` (exit 1, like a model failure: the environment failed, not the input): a file could
  not be written (a full disk, a quota, a lost mount); the message names the file
  (`planar_robot.response.naming_file`), and nothing partial is kept.
- `NotConverged` (exit 3): an iteration did not converge, found no feasible point, or its result
  was refuted by its check (`studies.optimize.OptimizationFailed`); what it found was written.
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input: the message names the file, key, option or instant (exit code 2)."""


class ScenarioError(InputError):
    """A scenario value is missing, of the wrong type, out of range, or gives an impossible motion."""


class SolverError(RuntimeError):
    """A model did not complete a run, or left the physically meaningful range; the message names
    the time reached (`time_reached`, s, when known). Exit code 1."""

    def __init__(self, message: str, time_reached: float | None = None) -> None:
        super().__init__(message)
        self.time_reached = time_reached

    def __reduce__(self):  # keeps time_reached across process boundaries (pool and Dask workers)
        return type(self), (str(self), self.time_reached)


def compared(value: float, limit: float, digits: int = 3) -> tuple[str, str]:
    """`value` and `limit` written with the fewest significant digits (at least `digits`) that keep
    their order visible: 0.04999 against 0.05 reads "0.04999" and "0.05", never "0.05 < 0.05"."""
    value, limit = float(value), float(limit)
    for p in range(digits, 18):
        a, b = f"{value:.{p}g}", f"{limit:.{p}g}"
        if (float(a) < float(b)) == (value < limit) and (float(a) > float(b)) == (value > limit):
            return a, f"{limit:g}" if float(f"{limit:g}") == limit else b
    return repr(value), repr(limit)


class NotConverged(RuntimeError):
    """An iteration (the design optimisation) did not converge, found no feasible point, or its
    result did not hold in its verification; the message says which. Exit code 3."""
