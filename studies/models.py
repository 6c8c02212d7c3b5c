"""The models a run can use, by name, and the one function that runs a scenario on any of them.

Each model is a function `simulate(scenario, joint_motion) -> Response`. The models are imported
only when asked for, so a rigid run needs neither Exudyn nor the KED package loaded.
"""
from __future__ import annotations

from typing import Callable

from planar3rrr.joint_motion import JointMotion
from planar3rrr.response import Response
from planar3rrr.scenario import Scenario


def _rigid(scenario: Scenario, joint_motion: JointMotion | None) -> Response:
    from planar3rrr.dynamics import simulate_rigid

    return simulate_rigid(scenario, joint_motion)


def _ked(order: int) -> Callable[[Scenario, JointMotion | None], Response]:
    def simulate(scenario: Scenario, joint_motion: JointMotion | None) -> Response:
        import ked_method

        return ked_method.simulate(scenario, joint_motion, order=order)

    return simulate


def _exudyn(links: str) -> Callable[[Scenario, JointMotion | None], Response]:
    def simulate(scenario: Scenario, joint_motion: JointMotion | None) -> Response:
        import reference_exudyn

        return reference_exudyn.simulate(scenario, joint_motion, links=links)

    return simulate


MODELS: dict[str, Callable[[Scenario, JointMotion | None], Response]] = {
    "ked": _ked(1),     # the paper's linear KED
    "ked2": _ked(2),    # second-order KED (ked_method.second_order)
    "exudyn-ancf": _exudyn("ancf"),
    "exudyn-ge": _exudyn("ge"),
    "exudyn-rigid": _exudyn("rigid"),
    "rigid": _rigid,
}


# Models with elastic links: the ones compared with the reference (rigid models have no errors).
FLEXIBLE_MODELS = ["ked", "ked2", "exudyn-ancf", "exudyn-ge"]

# The source packages each model runs (besides planar3rrr), for the cache key of a case.
MODEL_PACKAGES: dict[str, list[str]] = {
    "ked": ["ked_method"],
    "ked2": ["ked_method"],
    "exudyn-ancf": ["reference_exudyn"],
    "exudyn-ge": ["reference_exudyn"],
    "exudyn-rigid": ["reference_exudyn"],
    "rigid": [],
}

# Scenario values a model does not read ("section" or "section.key"): a study that changes only
# these reuses the model's cached result.
_EXUDYN_IGNORES = ["ked", "discretization.time_step"]  # Exudyn steps by exudyn.time_step
_SECOND_ORDER_KEYS = ["ked.foreshortening", "ked.axial_force_on_slope", "ked.platform_kinematics",
                      "ked.constraint_curvature"]
MODEL_IGNORES: dict[str, list[str]] = {
    "ked": ["exudyn", *_SECOND_ORDER_KEYS],  # the linear KED has no second-order terms
    "ked2": ["exudyn"],
    "exudyn-ancf": _EXUDYN_IGNORES,
    "exudyn-ge": _EXUDYN_IGNORES,
    "exudyn-rigid": _EXUDYN_IGNORES,
    "rigid": ["ked", "exudyn", "damping", "discretization.time_step", "discretization.elements_per_link"],
}


def natural_frequencies(name: str, scenario: Scenario, t: float, count: int):
    """The first `count` natural frequencies (Hz) of the robot with the motors locked at the pose of
    time t, from the named model."""
    if name in ("ked", "ked2"):  # the second-order terms do not change the linear modes
        import ked_method

        return ked_method.natural_frequencies(scenario, t=t, count=count)
    if name.startswith("exudyn-") and name != "exudyn-rigid":
        import reference_exudyn

        return reference_exudyn.natural_frequencies(scenario, t=t, links=name.removeprefix("exudyn-"), count=count)
    raise ValueError(f"model '{name}' has no natural frequencies (its links are rigid)")


def check_model(name: str) -> None:
    if name not in MODELS:
        raise ValueError(f"unknown model '{name}'; known: {', '.join(MODELS)}")


def run_model(name: str, scenario: Scenario, joint_motion: JointMotion | None = None) -> Response:
    """Run one scenario on the named model."""
    check_model(name)
    return MODELS[name](scenario, joint_motion)
