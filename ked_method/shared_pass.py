"""When a `ked` run and its estimate share their work (issue 28).

ked's estimate (`ked_method.estimate.run_estimate`) reads a two-pass Newmark solution on the
step `coarse_factor` gives. When that step is the run's own (factor 1: the extrapolated default
1e-3 s) and the estimate integrates by Newmark, its first pass is the run's own Newmark run at h,
bit for bit: the compiled loop's first pass does not read the second. The run at h then carries
the second pass (`simulation.integrate_sharing`, `simulate_motion(alongside=True)`) and the
estimate reads it (`KedSolution.shared`) instead of running both passes again: the same numbers,
one first pass fewer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import estimate

if TYPE_CHECKING:
    from planar_robot.description import Scenario


RUNS_AT_H = ("newmark", "richardson")  # the integrators with a Newmark run at h (not "richardson3": 2 h, 4 h, 6 h)


def estimate_shares_step(scenario: Scenario) -> bool:
    """Whether ked's estimate runs Newmark on the run's own step (then the run carries its second pass)."""
    return (estimate.ESTIMATE_INTEGRATOR == "newmark" and estimate.coarse_factor(scenario) == 1
            and scenario.ked.integrator in RUNS_AT_H)
