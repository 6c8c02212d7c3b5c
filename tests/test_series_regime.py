"""ked2's estimate flagged outside the regime where it was validated (`ked_method.series_regime`)."""
from __future__ import annotations

import math

import pytest

from ked_method.series_regime import REGIME_RATIO, outside_regime, regime_warning
from planar_robot.discrepancy import Estimate
from studies.cli import main


def _estimate(rho: float) -> Estimate:
    return Estimate({"dx": 0.01}, {"dx": 0.01}, rho)


def test_the_rule_flags_ked2_above_the_ratio_only():
    assert outside_regime(_estimate(REGIME_RATIO + 0.01), 2)
    assert not outside_regime(_estimate(REGIME_RATIO - 0.01), 2)
    assert not outside_regime(_estimate(REGIME_RATIO + 0.01), 1)   # ked's estimate rests on its computed c2
    assert not outside_regime(_estimate(math.nan), 2)              # read back from a file: rho not known
    message = regime_warning(_estimate(0.3), 2)
    assert "rho = 0.3" in message and "43%" in message             # rho / (1 - rho) of the next term
    assert regime_warning(_estimate(0.1), 2) is None
    for rho in (1.0, 1.5):   # no convergent series: no fraction of a next term (it was a division by zero at 1)
        message = regime_warning(_estimate(rho), 2)
        assert "does not converge" in message and "%" in message and "-" not in message.split("rho = ")[1][:8]


@pytest.mark.parametrize("frequency, flagged", [(3.75, True), (3.0, False)])
def test_run_warns_when_ked2_is_outside_the_regime(tmp_path, capsys, frequency, flagged):
    """The paper case at 3.75 Hz has rho 0.33, at 3 Hz 0.11: only the first is flagged."""
    scenario = tmp_path / "case.toml"
    scenario.write_text(f"[trajectory]\nfrequency = {frequency}\n")
    assert main(["run", str(scenario), "--model", "ked2", "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert ("outside the regime where it was validated" in err) == flagged
