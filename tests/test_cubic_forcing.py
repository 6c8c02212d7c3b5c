"""The Green strain's quartic membrane term of the third order's forcing (`ked_method.cubic_forcing`)."""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from ked_method.axial_force import motion_at
from ked_method.cubic_forcing import membrane_cubic_forcing, quartic_membrane
from ked_method.estimate import mass_weights, sample_instants
from ked_method.layout import build_robot
from ked_method.second_order import second_order_forcing, strain_rows
from ked_method.terms import terms_from_section
from planar_robot.scenario import paper_case

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_estimate import _passes  # noqa: E402


def test_quartic_membrane_is_the_gradient_of_the_quartic_energy():
    """g_C = dE4/dy with E4 = 1/8 int EA v'^4 (central differences): fails with a wrong sign or factor."""
    s = paper_case()
    rows = strain_rows(build_robot(s, terms_from_section(s.ked), 2).links[0].reduced)
    rng = np.random.default_rng(3)
    y = 1e-3 * rng.standard_normal(rows.dv.shape[1])
    energy = lambda q: 0.125 * np.sum(rows.weight * rows.axial_stiffness * (rows.dv @ q) ** 4)  # noqa: E731
    g = quartic_membrane(rows, (rows.dv @ y)[None])[0]
    h = 1e-7
    numeric = np.array([(energy(y + h * e) - energy(y - h * e)) / (2 * h) for e in np.eye(len(y))])
    assert np.allclose(g, numeric, rtol=1e-5, atol=1e-9 * np.abs(numeric).max())


def _parts(scenario):
    model, motion, X1, X = _passes(scenario)
    idx = sample_instants(X1.shape[1], 60)
    m = len(idx)
    at = motion_at(motion, np.tile(idx, 3))
    Y = np.concatenate([X1[:, idx], X[:, idx], (X - X1)[:, idx]], axis=1)
    f = second_order_forcing(model, at, Y[0], Y[1], Y[2], np.arange(3 * m))
    sampled = motion_at(motion, idx)
    w = mass_weights(model, sampled)
    norm = lambda x: float(np.sqrt(np.einsum("ni,i,ni->", x, w, x)))  # noqa: E731
    return model, sampled, X1[:, idx], f[m:2 * m] - f[:m] - f[2 * m:], norm


def test_the_quartic_term_cancels_part_of_the_polarised_membrane_force():
    """The third order's membrane force is EA (u2' + v1'^2 / 2) v1': the quartic term EA v1'^3 / 2
    cancels part of the polarised EA u2' v1' (paper case, 2.5 Hz: their sum is smaller than either
    sign's sum would be if they were unrelated; with the sign flipped it is larger)."""
    model, sampled, X1, polarised, norm = _parts(paper_case().with_values({"trajectory.frequency": 2.5}))
    quartic = membrane_cubic_forcing(model, sampled, *X1)
    assert norm(quartic) > 0.5 * norm(polarised)   # not negligible against it
    assert norm(polarised + quartic) < np.hypot(norm(polarised), norm(quartic)) < norm(polarised - quartic)


def test_the_quartic_term_follows_the_membrane_terms_switches():
    """Off with either membrane term of ked2 off (the energy they come from)."""
    s = paper_case().with_values({"trajectory.frequency": 2.5})
    model, sampled, X1, _, _ = _parts(s)
    for off in ("foreshortening", "axial_force_on_slope"):
        quiet = replace(model, terms=replace(model.terms, **{off: False}))
        assert not membrane_cubic_forcing(quiet, sampled, *X1).any()
    assert membrane_cubic_forcing(model, sampled, *X1).any()
