"""Test helper: KED run by its numpy reference path (`ked_method.simulation.reference_time_loop`
and the driving forces in numpy, no compiled kernel), what the compiled loop is checked against
(test_ked_legs, test_ked_rigid_links, test_ked_rigid_root)."""
from __future__ import annotations

import numpy as np

from ked_method.driving import driving_moments, pinned_drives
from ked_method.extrapolation import coarse_indices, reference_extrapolate
from ked_method.simulation import reference_time_loop
from planar_robot.shapes import sample_motion


def numpy_path(model, motion, order: int, integrator: str = "newmark") -> tuple[np.ndarray, np.ndarray]:
    """(Q, tau) of the numpy path along the motion: every coordinate and the driving forces (each
    leg's: the motors' root moments, the pinned kinds' reactions and constraint forces); with the
    integrator "richardson" the paths at h and 2 h extrapolated, as `simulation.integrate` does."""
    Q, tau = newmark_path(model, motion, order)
    if integrator == "newmark":
        return Q, tau
    idx = coarse_indices(len(motion.t))
    Qc, tau_c = newmark_path(model, sample_motion(motion, idx), order)
    return reference_extrapolate(Q, Qc), reference_extrapolate(tau, tau_c)


def newmark_path(model, motion, order: int) -> tuple[np.ndarray, np.ndarray]:
    """`numpy_path` by one Newmark run."""
    h = motion.t[1] - motion.t[0]
    Q, V, A = reference_time_loop(model, motion, h, order=order)
    first = reference_time_loop(model, motion, h, order=1) if order == 2 else None
    return Q, pinned_drives(model, motion, Q, V, A, driving_moments(model, motion, Q, V, first), first)
