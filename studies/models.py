"""The models a run can use, by name, and the one function that runs a scenario on any of them.

Each model is a function `simulate(scenario, joint_motion) -> Response`. The models are imported
only when asked for, so a rigid run needs neither Exudyn nor the KED package loaded.

`check_input(name, scenario)` refuses, before anything runs, what a model cannot take (its memory
estimate above the limit, values it does not support): an input error (ScenarioError). `run_model`
refuses a response outside the physically meaningful range (`planar3rrr.limits.check_response`):
a model failure (SolverError), never a result.
"""
from __future__ import annotations

from typing import Callable

from planar3rrr import limits
from planar3rrr.joint_motion import JointMotion
from planar3rrr.response import Response
from planar3rrr.scenario import Scenario, ScenarioError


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


# Models with elastic links: the ones compared with the reference (rigid models have no errors).
FLEXIBLE_MODELS = ["ked", "exudyn-ancf", "exudyn-ge"]

# The source packages each model runs (besides planar3rrr), for the cache key of a case.
MODEL_PACKAGES: dict[str, list[str]] = {
    "ked": ["ked_method"],
    "exudyn-ancf": ["reference_exudyn"],
    "exudyn-ge": ["reference_exudyn"],
    "exudyn-rigid": ["reference_exudyn"],
    "rigid": [],
}

# Scenario values a model does not read ("section" or "section.key"): a study that changes only
# these reuses the model's cached result.
_EXUDYN_IGNORES = ["ked", "discretization.time_step"]  # Exudyn steps by exudyn.time_step
MODEL_IGNORES: dict[str, list[str]] = {
    "ked": ["exudyn"],
    "exudyn-ancf": _EXUDYN_IGNORES,
    "exudyn-ge": _EXUDYN_IGNORES,
    "exudyn-rigid": _EXUDYN_IGNORES,
    "rigid": ["ked", "exudyn", "damping", "discretization.time_step", "discretization.elements_per_link"],
}


def natural_frequencies(name: str, scenario: Scenario, t: float, count: int):
    """The first `count` natural frequencies (Hz) of the robot with the motors locked at the pose of
    time t, from the named model."""
    check_input(name, scenario)
    if name == "ked":
        import ked_method

        return ked_method.natural_frequencies(scenario, t=t, count=count)
    if name.startswith("exudyn-") and name != "exudyn-rigid":
        import reference_exudyn

        return reference_exudyn.natural_frequencies(scenario, t=t, links=name.removeprefix("exudyn-"), count=count)
    raise ScenarioError(f"model '{name}' has no natural frequencies (its links are rigid)")


def _exudyn_supported(scenario: Scenario) -> None:
    from reference_exudyn.model import check_supported

    check_supported(scenario)


# Per model: its memory estimate (bytes) and the check of the values it supports (raises
# ScenarioError). A model without an entry is checked for the validation's memory only.
MODEL_MEMORY: dict[str, Callable[[Scenario], float]] = {
    "ked": limits.ked_bytes,
    "exudyn-ancf": limits.exudyn_bytes,
    "exudyn-ge": limits.exudyn_bytes,
    "exudyn-rigid": limits.exudyn_bytes,
    "rigid": limits.validation_bytes,
}
MODEL_SUPPORTS: dict[str, Callable[[Scenario], None]] = {
    "exudyn-ancf": _exudyn_supported,
    "exudyn-ge": _exudyn_supported,
    "exudyn-rigid": _exudyn_supported,
}


def check_model(name: str) -> None:
    if name not in MODELS:
        raise ScenarioError(f"unknown model '{name}'; known: {', '.join(MODELS)}")


def check_input(name: str, scenario: Scenario) -> None:
    """Refuse (ScenarioError) a scenario the named model cannot run, before anything is allocated."""
    check_model(name)
    limits.check_memory(scenario, MODEL_MEMORY.get(name, limits.validation_bytes)(scenario),
                        f"model '{name}'")
    if name in MODEL_SUPPORTS:
        MODEL_SUPPORTS[name](scenario)


def run_model(name: str, scenario: Scenario, joint_motion: JointMotion | None = None) -> Response:
    """Run one scenario on the named model; a response outside the physically meaningful range
    raises SolverError naming the first instant."""
    check_input(name, scenario)
    response = MODELS[name](scenario, joint_motion)
    limits.check_response(scenario, response, name)
    return response
