"""The sixth-order extrapolation of Newmark from three runs at H, 2 H, 3 H and its dense output
(`ked_method.harmonic_extrapolation`): the weights, the order on a history with a known even error
expansion (the ends included, the three runs ending together or not), the cubic between the common
instants, the quintic Hermite interpolant onto the solution's instants."""

from __future__ import annotations

import numpy as np
import pytest

from ked_method.harmonic_extrapolation import (STEP_RATIOS, extrapolate_harmonic, extrapolation_weights,
                                               hermite_dense, lagrange_between, run_indices)


def test_the_weights_cancel_the_second_and_fourth_order_terms():
    w = extrapolation_weights()
    assert w == pytest.approx([1.5, -0.6, 0.1], abs=1e-14)
    r = np.array(STEP_RATIOS, float)
    assert [w @ r ** (2 * p) for p in range(3)] == pytest.approx([1.0, 0.0, 0.0], abs=1e-13)
    assert w @ r ** 6 == pytest.approx(36.0)   # the sixth-order term is left (Romberg's 1, 2, 4: 64)


def expansion(t: np.ndarray, h: float) -> np.ndarray:
    """A history with a second-order method's even error expansion, up to h^6 (two columns), from
    its exact initial state (every term zero at t = 0, as in a run from the given state)."""
    exact = np.column_stack([np.sin(1.3 * t), np.cos(0.7 * t) + 0.1 * t])
    e2 = np.column_stack([t * np.cos(1.1 * t), 0.2 * t ** 2])
    e4 = np.column_stack([np.sin(0.5 * t), t])
    e6 = np.column_stack([t * np.cos(0.9 * t), t])
    return exact + e2 * h ** 2 + e4 * h ** 4 + e6 * h ** 6


def runs(n_steps: int, h: float) -> tuple[list[np.ndarray], np.ndarray]:
    t = np.arange(n_steps + 1) * h
    return [expansion(t[run_indices(len(t), r)], r * h) for r in STEP_RATIOS], expansion(t, 0.0)


@pytest.mark.parametrize("n_steps", [120, 124])   # the three runs ending together, or the coarser ones before
def test_sixth_order_on_an_even_error_expansion(n_steps):
    """Over three halvings of the step the error falls as H^6 (the order fitted between 5.5 and
    7.5), at every instant, the last ones included (the smoothing's quintic end, the cubic between
    the common instants); on the same histories the finest run alone is second order and the
    two-run extrapolation of its first two runs fourth: a wrong weight leaves one of those."""
    from ked_method.extrapolation import extrapolate

    steps = (0.1, 0.05, 0.025, 0.0125)
    errors = {"three": [], "two": [], "fine": []}
    for k, h in enumerate(steps):
        histories, exact = runs(n_steps * 2 ** k, h)
        errors["three"].append(np.abs(extrapolate_harmonic(histories) - exact).max())
        errors["two"].append(np.abs(extrapolate(histories[0], histories[1]) - exact).max())
        errors["fine"].append(np.abs(histories[0] - exact).max())
    order = {name: np.log2(e[0] / e[-1]) / (len(steps) - 1) for name, e in errors.items()}
    assert 5.5 < order["three"] < 7.5
    assert order["two"] < 4.5 and order["fine"] == pytest.approx(2.0, abs=0.1)
    assert errors["three"][-1] < 1e-2 * errors["two"][-1]


def test_the_extrapolation_along_an_axis_and_its_shape_checks():
    histories, _ = runs(24, 0.05)
    stacked = extrapolate_harmonic([np.stack([x, 3 * x]) for x in histories], axis=1)
    assert np.allclose(stacked[1], 3 * extrapolate_harmonic(histories), rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="run at 2 H"):
        extrapolate_harmonic([histories[0], histories[1][:-1], histories[2]])
    with pytest.raises(ValueError, match="at least 6 steps"):
        extrapolate_harmonic(runs(5, 0.05)[0])


def test_the_cubic_between_the_nodes_reproduces_cubics():
    """At every instant, a cubic through its nodes (the initial one left out or not) is exact for a
    cubic; with skip_first the first instant is zero and never a node."""
    n, spacing = 31, 6
    x = np.arange(n, dtype=float)
    cubic = 0.3 + 0.1 * x - 0.02 * x ** 2 + 0.001 * x ** 3
    nodes = cubic[::spacing]
    assert lagrange_between(nodes, spacing, n, 0, skip_first=False) == pytest.approx(cubic, abs=1e-12)
    skipped = lagrange_between(nodes, spacing, n, 0)
    assert skipped[0] == 0.0 and skipped[1:] == pytest.approx(cubic[1:], abs=1e-12)
    moved = nodes.copy()
    moved[0] += 1.0   # the skipped node does not enter any instant
    assert np.array_equal(lagrange_between(moved, spacing, n, 0), skipped)


@pytest.mark.parametrize("n_instants", [21, 22])   # the last instant on the coarse grid, or one after it
def test_the_quintic_hermite_dense_output(n_instants):
    """Exact for a quintic (value, rate, acceleration), the continued last step included; sixth
    order in Q on a smooth function."""
    H, stride = 0.1, 2
    coarse = np.arange(len(range(0, n_instants, stride))) * H
    fine = np.arange(n_instants) * H / stride
    c = np.array([0.2, -1.0, 0.5, 0.3, -0.2, 0.05])
    p = np.polynomial.Polynomial(c)
    X = np.stack([np.column_stack([q(coarse)]) for q in (p, p.deriv(), p.deriv(2))])
    dense = hermite_dense(X, stride, n_instants, H)
    for k, q in enumerate((p, p.deriv(), p.deriv(2))):
        assert dense[k, :, 0] == pytest.approx(q(fine), abs=1e-11)

    def error(step):
        tc = np.arange(len(range(0, n_instants, stride))) * step
        X = np.stack([np.sin(tc), np.cos(tc), -np.sin(tc)])[:, :, None]
        return np.abs(hermite_dense(X, stride, n_instants, step)[0, :, 0]
                      - np.sin(np.arange(n_instants) * step / stride)).max()

    assert 64 * 0.6 < error(0.4) / error(0.2) < 64 * 1.4
    with pytest.raises(ValueError, match="do not cover"):
        hermite_dense(X[:, :-1], stride, n_instants, H)
