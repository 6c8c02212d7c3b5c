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


def _ked(scenario: Scenario, joint_motion: JointMotion | None) -> Response:
    import ked_method

    return ked_method.simulate(scenario, joint_motion)


def _exudyn(links: str) -> Callable[[Scenario, JointMotion | None], Response]:
    def simulate(scenario: Scenario, joint_motion: JointMotion | None) -> Response:
        import reference_exudyn

        return reference_exudyn.simulate(scenario, joint_motion, links=links)

    return simulate


MODELS: dict[str, Callable[[Scenario, JointMotion | None], Response]] = {
    "ked": _ked,
    "exudyn-ancf": _exudyn("ancf"),
    "exudyn-ge": _exudyn("ge"),
    "exudyn-rigid": _exudyn("rigid"),
    "rigid": _rigid,
}


def check_model(name: str) -> None:
    if name not in MODELS:
        raise ValueError(f"unknown model '{name}'; known: {', '.join(MODELS)}")


def run_model(name: str, scenario: Scenario, joint_motion: JointMotion | None = None) -> Response:
    """Run one scenario on the named model."""
    check_model(name)
    return MODELS[name](scenario, joint_motion)
