"""Test helper: ked2's static second-order forcing of a frozen robot against minus the gradient of
the cubic part of a potential energy (test_ked2, test_ked_rigid_links), at one random first-order
state Q1 (the platform's part set to a size that bends the links)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from ked_method import second_order as so


def first_order_state(model) -> np.ndarray:
    """A fixed random Q1 (2e-4 per coordinate; z = (2e-3 m, -1e-3 m, 0.02 rad))."""
    Q1 = 2e-4 * np.random.default_rng(1).standard_normal(model.size)
    Q1[model.z_columns] = [2e-3, -1e-3, 0.02]
    return Q1


def forcing_and_cubic_gradient(model, frozen, Q1: np.ndarray, potential: Callable, lam: float
                               ) -> tuple[np.ndarray, np.ndarray]:
    """(f2, -grad of the cubic part of potential at Q1): the second pass's forcing with no rates,
    and the even part in lam of grad Pi(lam Q1) / lam^2, the gradient by complex steps."""
    zero = np.zeros((1, model.size))
    f2 = so.second_order_forcing(model, frozen, Q1[None], zero, zero)[0]
    d = 1e-30

    def grad(Q):
        return np.array([potential(model, frozen, Q + 1j * d * np.eye(model.size)[j]).imag / d
                         for j in range(model.size)])

    return f2, -(grad(lam * Q1) + grad(-lam * Q1)) / (2 * lam**2)
