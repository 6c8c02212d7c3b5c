"""Metrics against hand-made signals with known answers."""
import numpy as np
import pytest

from planar_robot.response import Response
from studies.metrics import discrepancies, peak, relative_l2

t = np.linspace(0.0, 1.0, 1001)
s = np.sin(2 * np.pi * 3 * t)


def test_peak_of_scaled_signal():
    assert peak(1.05 * s, s) == pytest.approx(0.05)
    assert peak(-0.9 * s, s) == pytest.approx(0.1)  # sign does not matter, amplitude does


def test_relative_l2_of_scaled_and_shifted_signals():
    assert relative_l2(1.05 * s, s) == pytest.approx(0.05)
    assert relative_l2(-s, s) == pytest.approx(2.0)
    # a phase shift leaves the peak unchanged but not the L2: |1 - e^{i d}| = 2 sin(d/2)
    d = 0.1
    shifted = np.sin(2 * np.pi * 3 * t + d)
    assert peak(shifted, s) == pytest.approx(0.0, abs=1e-4)
    assert relative_l2(shifted, s) == pytest.approx(2 * np.sin(d / 2), rel=1e-3)


def test_discrepancies_use_the_oscillating_moment():
    rigid = Response(t, 0 * t, 0 * t, 0 * t, np.column_stack([np.cos(t)] * 3))
    ref = Response(t, s, 2 * s, 3 * s, rigid.tau + 0.2 * s[:, None])
    model = Response(t, 1.1 * s, 2 * s, 3 * s, rigid.tau + 0.18 * s[:, None])
    d = discrepancies(model, ref, rigid)
    assert d["peak_dx"] == pytest.approx(0.1) and d["l2_dy"] == pytest.approx(0.0)
    assert d["peak_tau1"] == pytest.approx(0.1) and d["l2_tau3"] == pytest.approx(0.1)
