"""The error types every package raises, and the exit code each one means on the command line.

- `InputError` (exit 2): a file, key, option or value given by the user is wrong; raised before any
  simulation starts (`ScenarioError` and `studies.study.StudyError` are its kinds).
- `SolverError` (exit 1): a model failed, or returned a result outside the physically meaningful
  range (`planar3rrr.limits.check_response`); the message names the time reached.
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input: the message names the file, key, option or instant (exit code 2)."""


class SolverError(RuntimeError):
    """A model did not complete a run, or left the physically meaningful range; the message names
    the time reached (`time_reached`, s, when known). Exit code 1."""

    def __init__(self, message: str, time_reached: float | None = None) -> None:
        super().__init__(message)
        self.time_reached = time_reached

    def __reduce__(self):  # keeps time_reached across process boundaries (pool and Dask workers)
        return type(self), (str(self), self.time_reached)
