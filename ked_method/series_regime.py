"""Whether a `ked2` run's estimate of its own discrepancy (`ked_method.estimate`) is in the regime
where it was validated (docs/models.md): the rule, and the message `run` prints when it is not.

ked2's estimate is the series' tail beyond its second order, c2 (rho + rho^2 + ...) = c2 rho / (1 - rho),
extrapolated from one ratio rho (`estimate.series_ratio`). The next term alone, rho c2, rests on
what the run computes (the forcing of the third order by the quadratic terms); the later ones,
c2 rho^2 / (1 - rho), on the geometric model alone, and they are rho / (1 - rho) of the next term.
From rho = 1/4 (`REGIME_RATIO`) they make a third of it or more: the estimate then rests on the
geometric model more than on what the run computed, and the later terms it cannot see (the
series away from its small-amplitude regime, where halving the motion's amplitude divides rho by
more than 2) decide the discrepancy. Measured on the held-out speed map
(`benchmarks/estimate_heldout.py`, the paper case and the vertical-rail mixed robot, 1.5-4 Hz):
below rho = 1/4, 76 of 77 of ked2's rows within the criterion; above it (both robots from 3 or
3.5 Hz), 68 of 88, the vertical-rail robot at 4 Hz (rho = 0.37) missing 6 of its 12 rows, 5 of
them at 0.25-0.50 of the measured discrepancy, which reaches 7-36 % there. A ked run's estimate
rests on its computed second order (its tail is rho / (1 - rho) of it): it holds above 1/4 too
(94 of 96 rows), and is not flagged.

The flag is a statement about the estimate, not a change of it: the run's numbers are as computed.
"""

from __future__ import annotations

import math

from planar_robot.discrepancy import Estimate

REGIME_RATIO = 0.25  # rho from which the geometric model's later terms reach a third of the next term


def outside_regime(estimate: Estimate, order: int) -> bool:
    """Whether a run of `order` (1: ked, 2: ked2) has its estimate outside the validated regime:
    ked2 with rho above `REGIME_RATIO` (a NaN rho, an estimate read back from a file: not known)."""
    return order == 2 and math.isfinite(estimate.ratio) and estimate.ratio > REGIME_RATIO


def regime_warning(estimate: Estimate, order: int) -> str | None:
    """The message for a run outside the regime (`outside_regime`), else None."""
    if not outside_regime(estimate, order):
        return None
    rho = estimate.ratio
    if rho >= 1.0:  # the series does not converge: `estimate.estimate` then puts every channel at 100 %
        return (f"the series' ratio rho = {rho:.3g} is at least 1: the series does not converge, nothing bounds "
                f"the discrepancy and the estimate says 100 % in every channel; compare with the reference")
    return (f"the series' ratio rho = {rho:.3g} exceeds {REGIME_RATIO:g}: the terms beyond the next one, which "
            f"the estimate takes as rho times the last, make {rho / (1 - rho):.0%} of it, and there the "
            f"discrepancy can be several times the estimate (held-out mixed robot at 4 Hz, rho 0.37: "
            f"0.25-0.5 of it); treat the estimate as a lower bound and compare with the reference")
