"""The models a run can use, by name, and the one function that runs a scenario on any of them.

Each model is a function `simulate(scenario, joint_motion[, progress=False]) -> Response`
(`progress`, passed only when true: a progress bar on a terminal for a long run), and gives
its deformed shape by `shapes(scenario, joint_motion, points_per_link, progress) -> LinkShapes`
and, if its links are flexible, its mode shapes by `mode_shapes(scenario, t, count) ->
ModeShapes`. The models are imported only when asked for, so a rigid run needs neither Exudyn
nor the KED package loaded.

`check_input(name, scenario)` refuses, before anything runs, what a model cannot take (its memory
estimate above the limit, values it does not support): an input error (ScenarioError). `run_model`
refuses a response outside the physically meaningful range (`planar_robot.limits.check_response`):
a model failure (SolverError), never a result; `deformed_shapes` applies the same range check
(`planar_robot.limits.check_shapes`) to the shapes it returns.
"""
from __future__ import annotations

from typing import Callable

from planar_robot import limits
from planar_robot.joint_motion import JointMotion
from planar_robot.response import Response
from planar_robot.scenario import Scenario, ScenarioError
from planar_robot.shapes import DEFAULT_POINTS, LinkShapes, ModeShapes


def _rigid(scenario: Scenario, joint_motion: JointMotion | None, progress: bool = False) -> Response:
    from planar_robot.dynamics import simulate_rigid

    return simulate_rigid(scenario, joint_motion)


def _ked(order: int) -> Callable[..., Response]:
    def simulate(scenario: Scenario, joint_motion: JointMotion | None, progress: bool = False,
                 estimate: bool = True) -> Response:
        # no progress bar: a KED run takes well under the few seconds that would call for one;
        # a run carries its estimate of its own discrepancy (`ked_method.estimate`) unless told not to
        import ked_method

        return ked_method.simulate(scenario, joint_motion, order=order, estimate=estimate)

    return simulate


def _exudyn(links: str) -> Callable[..., Response]:
    def simulate(scenario: Scenario, joint_motion: JointMotion | None, progress: bool = False) -> Response:
        import reference_exudyn

        return reference_exudyn.simulate(scenario, joint_motion, links=links, progress=progress)

    return simulate


def _rigid_shapes(scenario: Scenario, joint_motion: JointMotion | None, points_per_link: int = DEFAULT_POINTS,
                  progress: bool = False) -> LinkShapes:
    from planar_robot.shapes import rigid_shapes

    return rigid_shapes(scenario, joint_motion, points_per_link)


def _ked_shapes(order: int) -> Callable[..., LinkShapes]:
    def shapes(scenario: Scenario, joint_motion: JointMotion | None, points_per_link: int = DEFAULT_POINTS,
               progress: bool = False) -> LinkShapes:
        from ked_method.shapes import deformed_shapes

        return deformed_shapes(scenario, joint_motion, points_per_link, order=order)

    return shapes


def _exudyn_shapes(links: str) -> Callable[..., LinkShapes]:
    def shapes(scenario: Scenario, joint_motion: JointMotion | None, points_per_link: int = DEFAULT_POINTS,
               progress: bool = False) -> LinkShapes:
        from reference_exudyn.shapes import deformed_shapes

        return deformed_shapes(scenario, joint_motion, links, points_per_link, progress=progress)

    return shapes


def _ked_modes(scenario: Scenario, t: float, count: int) -> ModeShapes:
    from ked_method.shapes import mode_shapes

    return mode_shapes(scenario, t, count)


def _exudyn_modes(links: str) -> Callable[[Scenario, float, int], ModeShapes]:
    def modes(scenario: Scenario, t: float, count: int) -> ModeShapes:
        from reference_exudyn.shapes import mode_shapes

        return mode_shapes(scenario, t, links, count)

    return modes


MODELS: dict[str, Callable[..., Response]] = {
    "ked": _ked(1),     # the paper's linear KED
    "ked2": _ked(2),    # second-order KED (ked_method.quadratic, ked_method.second_order)
    "exudyn-ancf": _exudyn("ancf"),
    "exudyn-ge": _exudyn("ge"),
    "exudyn-rigid": _exudyn("rigid"),
    "rigid": _rigid,
}


# The deformed shape of each model at the output instants (KED by the order of the method: a
# second-order `ked2` maps to _ked_shapes(2)).
SHAPES: dict[str, Callable[..., LinkShapes]] = {
    "ked": _ked_shapes(1),
    "ked2": _ked_shapes(2),
    "exudyn-ancf": _exudyn_shapes("ancf"),
    "exudyn-ge": _exudyn_shapes("ge"),
    "exudyn-rigid": _exudyn_shapes("rigid"),
    "rigid": _rigid_shapes,
}

# Mode shapes of the locked robot, for the models with flexible links.
MODE_SHAPES: dict[str, Callable[[Scenario, float, int], ModeShapes]] = {
    "ked": _ked_modes,
    "ked2": _ked_modes,   # the second-order terms do not change the linear modes
    "exudyn-ancf": _exudyn_modes("ancf"),
    "exudyn-ge": _exudyn_modes("ge"),
}

KED_MODELS = ("ked", "ked2")  # the models whose runs estimate their own discrepancy (docs/models.md)

# Models with elastic links: the ones compared with the reference (rigid models have no errors).
FLEXIBLE_MODELS = ["ked", "ked2", "exudyn-ancf", "exudyn-ge"]

# The source packages each model runs (besides planar_robot), for the cache key of a case.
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


def check_flexible(scenario: Scenario, what: str) -> None:
    """Refuse (ScenarioError) a robot without a flexible link for what needs one (`what`: natural
    frequencies, mode shapes, an inverse); it runs in every model, as a rigid robot."""
    if not any(any(leg.flexible) for leg in scenario.robot.legs):
        raise ScenarioError(f"the robot has no flexible link (every leg gives flexible = false for each link): "
                            f"{what}")


NO_MODES = "a rigid robot has no natural frequencies or mode shapes"


def natural_frequencies(name: str, scenario: Scenario, t: float, count: int):
    """The first `count` natural frequencies (Hz) of the robot with the motors locked (a servo drive:
    held by the servos' stiffness) at the pose of time t, from the named model. On servos even a
    rigid robot vibrates: exudyn-rigid then has a mode per servo."""
    check_input(name, scenario)
    servo_modes = scenario.drive.servo and name.startswith("exudyn-")
    if not servo_modes:
        check_flexible(scenario, NO_MODES)
    if name in ("ked", "ked2"):  # the second-order terms do not change the linear modes
        import ked_method

        return ked_method.natural_frequencies(scenario, t=t, count=count)
    if name.startswith("exudyn-") and (name != "exudyn-rigid" or servo_modes):
        import reference_exudyn

        return reference_exudyn.natural_frequencies(scenario, t=t, links=name.removeprefix("exudyn-"), count=count)
    raise ScenarioError(f"model '{name}' has no natural frequencies (its links are rigid)")


def _exudyn_supported(links: str) -> Callable[[Scenario], None]:
    def check(scenario: Scenario) -> None:
        from reference_exudyn.model import check_supported

        check_supported(scenario, links)
    return check


def _ked_supported(scenario: Scenario) -> None:
    from ked_method.layout import check_supported

    check_supported(scenario)


# Per model: its memory estimate (bytes) and the check of the values it supports (raises
# ScenarioError). A model without an entry is checked for the validation's memory only.
MODEL_MEMORY: dict[str, Callable[[Scenario], float]] = {
    "ked": limits.ked_bytes,
    "ked2": limits.ked_bytes,
    "exudyn-ancf": limits.exudyn_bytes,
    "exudyn-ge": limits.exudyn_bytes,
    "exudyn-rigid": limits.exudyn_bytes,
    "rigid": limits.validation_bytes,
}
MODEL_SUPPORTS: dict[str, Callable[[Scenario], None]] = {
    "ked": _ked_supported,
    "ked2": _ked_supported,
    "exudyn-ancf": _exudyn_supported("ancf"),
    "exudyn-ge": _exudyn_supported("ge"),
    "exudyn-rigid": _exudyn_supported("rigid"),
}


# The models that drive their actuators as servos ([drive] kind = "servo", docs/howto/servo.md); another
# model refuses a servo scenario (an input error: a sweep records the case as failed, with the reason).
SERVO_MODELS = ["ked", "ked2", "exudyn-ancf", "exudyn-ge", "exudyn-rigid"]
# What the "ked2" feedforward (the Newton inverse of ked2, `ked_method.feedforward`) reads besides the
# model's own keys: a model that takes it reads these too, and its code (`studies.runner.case_content`).
FEEDFORWARD_READS = {"ked2": ["ked", "discretization"]}


def feedforward_model(scenario: Scenario | dict) -> str | None:
    """The model whose inverse dynamics the scenario's servo feedforward is ("ked2"), or None."""
    drive = scenario.get("drive", {}) if isinstance(scenario, dict) else scenario.drive.content()
    return drive.get("feedforward") if drive.get("feedforward") in FEEDFORWARD_READS else None


def check_servo(name: str, scenario: Scenario) -> None:
    """Refuse a servo drive on a model without one; check its stiffness against an Exudyn model's
    step (`planar_robot.drive.check_servo_step`); load the source of a computed feedforward."""
    if not scenario.drive.servo:
        return
    if name not in SERVO_MODELS:
        raise ScenarioError(f"model '{name}' has no servo drive (drive.kind = \"servo\"); the models with one: "
                            f"{', '.join(SERVO_MODELS)}")
    if name.startswith("exudyn-"):
        from planar_robot.drive import check_servo_step
        from reference_exudyn.solver import RIGID_STEP_DIVISOR, default_time_step

        links = name.removeprefix("exudyn-")
        check_servo_step(scenario, default_time_step(scenario, links), "exudyn.time_step" + (
            f" / {RIGID_STEP_DIVISOR} (rigid links)" if links == "rigid" else ""), name)
    if feedforward_model(scenario) == "ked2":
        import ked_method.feedforward  # noqa: F401 (registers the source in planar_robot.drive)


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
    check_servo(name, scenario)


def run_model(name: str, scenario: Scenario, joint_motion: JointMotion | None = None,
              progress: bool = False, estimate: bool = True) -> Response:
    """Run one scenario on the named model (progress: a progress bar on a terminal, if it has one);
    a response outside the physically meaningful range raises SolverError naming the first instant.
    A KED model's response carries its estimate of its own discrepancy (`Response.estimate`) unless
    `estimate` is false (a design loop that never reads it: ked's run then costs 1/1.7 of it)."""
    check_input(name, scenario)
    # progress and estimate only when they apply: a model function may take just (scenario, joint_motion)
    options = {"progress": True} if progress else {}
    if name in KED_MODELS and not estimate:
        options["estimate"] = False
    response = MODELS[name](scenario, joint_motion, **options)
    limits.check_response(scenario, response, name)
    if name in FLEXIBLE_MODELS:  # a link stressed beyond links.yield_strength: said on stderr
        from planar_robot.stress import warn_yield

        warn_yield(scenario, response, name)
    return response


def deformed_shapes(name: str, scenario: Scenario, joint_motion: JointMotion | None = None,
                    points_per_link: int = DEFAULT_POINTS, progress: bool = False) -> LinkShapes:
    """The named model's centre lines and platform pose at the scenario's output instants; checked
    like `run_model` (the input first, then the range of the result: SolverError), so a picture
    never shows a run that `run` refuses."""
    check_input(name, scenario)
    shapes = SHAPES[name](scenario, joint_motion, points_per_link, progress=progress)
    limits.check_shapes(scenario, shapes, name)
    return shapes


def mode_shapes(name: str, scenario: Scenario, t: float, count: int) -> ModeShapes:
    """The named model's first `count` mode shapes with the motors locked at the pose of time t."""
    check_model(name)
    if name not in MODE_SHAPES:
        raise ValueError(f"model '{name}' has no mode shapes (its links are rigid)")
    check_flexible(scenario, NO_MODES)
    return MODE_SHAPES[name](scenario, t, count)
