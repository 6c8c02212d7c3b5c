"""The error a model raises when its solution fails or leaves the physically meaningful range."""

from __future__ import annotations


class SolverError(RuntimeError):
    """A model run that failed; the message names the time reached."""
