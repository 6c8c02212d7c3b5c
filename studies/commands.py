"""What the one-scenario commands do, as functions shared by the command line and the Python API:
`frequencies`, `modes`, `inverse`, `picture` and `animate`, with the commands' options as keyword
arguments of the same names and defaults (`--frame-step` is `frame_step`). `studies.cli` parses
and prints; `studies.api` (`import flex3rrr as fx`) exposes these functions themselves.

Each checks every input before any simulation and raises `planar_robot.errors.InputError`
(`OptionError` for an option, named as the command line spells it: "--count 7: ...") or
`ScenarioError`; nothing is written on an error. This module loads neither pandas nor scipy, so
that `flex3rrr inverse` stays light (tests/test_speed_paths.py).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planar_robot.errors import InputError
from planar_robot.joint_motion import JointMotion, read_joint_motion
from planar_robot.scenario import Scenario, load_scenario, scenario_from_dict
from studies.provenance import check_targets, write_run_provenance


class OptionError(InputError):
    """A command-line option (an API keyword) with a value the command cannot use (exit code 2)."""


def as_scenario(scenario: Scenario | Mapping | str | Path) -> Scenario:
    """A `Scenario` from a scenario, a mapping written like a scenario file, or a TOML file's path."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        return scenario_from_dict(dict(scenario))
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise TypeError(f"scenario: expected a Scenario, a mapping like a scenario file or the path of a TOML file, "
                    f"got {type(scenario).__name__}")


def as_joint_motion(joint_motion: JointMotion | str | Path | None, scenario: Scenario) -> JointMotion | None:
    """A joint motion from itself or its CSV's path (its columns those of the scenario's legs),
    refused (InputError) if it does not cover the run; TypeError for anything else."""
    if isinstance(joint_motion, (str, Path)):
        joint_motion = read_joint_motion(joint_motion, scenario.robot)
    elif joint_motion is not None and not isinstance(joint_motion, JointMotion):
        raise TypeError(f"joint_motion: expected a JointMotion or the path of a joint-motion CSV file, "
                        f"got {type(joint_motion).__name__}")
    if joint_motion is not None:
        joint_motion.evaluate(scenario.output_times())
    return joint_motion


def scenario_file(scenario: Any) -> Path | None:
    """The scenario's file, when it was given as one (the file an output folder may not replace)."""
    return Path(scenario) if isinstance(scenario, (str, Path)) else None


def out_folder(path: str | Path, option: str = "--out") -> Path:
    """The output folder, resolved; refused (InputError) if it names an existing file or cannot be
    created, before any simulation."""
    out = Path(path).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {path}: is an existing file, not a folder")
    for parent in [out, *out.parents]:
        if parent.exists():
            if not parent.is_dir():  # --out a_file/sub: the folder cannot be made inside a file
                raise InputError(f"{option} {path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError(f"{option} {path}: {parent} is not writable")
            break
    return out


def positive(option: str, value: float, allow_zero: bool = False) -> None:
    """Refuse (InputError) a non-finite or non-positive option value, naming the option."""
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{option} {value!r}: must be a finite {'non-negative' if allow_zero else 'positive'} number")


def locked_time(scenario: Scenario, t: float) -> None:
    """Refuse (InputError) a --time outside the trajectory."""
    if not 0.0 <= t <= scenario.trajectory.duration:
        raise InputError(f"--time {t} s lies outside the trajectory (0 .. {scenario.trajectory.duration} s)")


def _count(count: Any) -> int:
    if not isinstance(count, (int, np.integer)) or isinstance(count, bool) or count < 1:
        raise OptionError(f"--count {count!r} must be at least 1 (a whole number of modes)")
    return int(count)


def _all_modes(model: str, count: int, time: float, found: int) -> None:
    """Refuse (OptionError) a --count above the number of modes the model has."""
    if found < count:
        raise OptionError(f"--count {count}: the {model} model has only {found} mode(s) with the motors "
                          f"locked at t = {time:g} s; ask for at most {found}")


def frequencies(scenario: Scenario | Mapping | str | Path, model: str = "exudyn-ancf", time: float = 0.0,
                count: int = 6) -> np.ndarray:
    """The first `count` natural frequencies (Hz) with the actuators (motors, sliders) locked at the
    pose of t = `time` s, from `model` (ked, ked2, exudyn-ancf, exudyn-ge); `flex3rrr frequencies`."""
    from studies.models import check_input, natural_frequencies

    count = _count(count)
    scenario = as_scenario(scenario)
    locked_time(scenario, time)
    check_input(model, scenario)
    found = np.asarray(natural_frequencies(model, scenario, time, count))
    _all_modes(model, count, time, len(found))
    return found


@dataclass(frozen=True)
class Modes:
    """What `modes` wrote: the frequencies (Hz), modes.csv and one figure per mode."""

    frequencies: np.ndarray
    table: Path
    figures: list[Path]


def modes(scenario: Scenario | Mapping | str | Path, out: str | Path, model: str = "exudyn-ancf",
          time: float = 0.0, count: int = 6) -> Modes:
    """Natural frequencies and a figure of each mode shape, actuators locked at the pose of
    t = `time` s: writes out/modes.csv and out/mode_<k>.png (removing those of an earlier, larger
    count); `flex3rrr modes`."""
    from planar_robot.response import write_table
    from studies.models import check_input, mode_shapes
    from studies.pictures import mode_figures, remove_stale_figures
    from studies.report import all_or_nothing
    from studies.runner import frequency_table

    scenario_given, scenario = scenario, as_scenario(scenario)
    locked_time(scenario, time)
    count = _count(count)
    check_input(model, scenario)
    given, out = scenario_file(scenario_given), out_folder(out)
    check_targets(out, given)
    shapes = mode_shapes(model, scenario, time, count)
    _all_modes(model, count, time, len(shapes.frequencies))  # before anything is written
    with all_or_nothing(out) as stage:  # the table and its figures, or none of them (a figure failed)
        write_table(stage / "modes.csv", frequency_table(shapes.frequencies))
        figures = mode_figures({model: shapes}, stage)
    remove_stale_figures(out, len(figures))  # those of an earlier, larger count
    write_run_provenance(out, "modes", scenario, {"model": model, "time": time, "count": count})
    return Modes(np.asarray(shapes.frequencies), out / "modes.csv", [out / name for name in figures])


def inverse(scenario: Scenario | Mapping | str | Path, out: str | Path, method: str = "newton",
            model: str | None = None, tolerance: float | None = None, max_iterations: int | None = None,
            cutoff_ratio: float | None = None, spacing: float | None = None, max_correction: float | None = None,
            time_step: float | None = None):
    """The modified driving force method (`method`: newton, filtered or plain) on the scenario,
    written to `out` (joint_motion.csv, moments.csv, history.csv, inverse.json; `studies.inverse`);
    `flex3rrr inverse`. None: the method's default. Returns the method's result (`converged`,
    `status`, `reason`, `history`, `joint_motion()`, ...); one that did not converge is returned
    too (the command exits 3), with its history written."""
    from studies.inverse import check_inverse_options, run_inverse
    from studies.models import check_input

    settings = {"model": model, "tolerance": tolerance, "max_iterations": max_iterations,
                "cutoff_ratio": cutoff_ratio, "spacing": spacing, "max_correction": max_correction,
                "time_step": time_step}
    check_inverse_options(method, settings)  # before the scenario is even read
    given, scenario = scenario_file(scenario), as_scenario(scenario)
    check_input("ked", scenario)  # both KED orders: the same sizes
    out = out_folder(out)
    check_targets(out, given)
    result = run_inverse(scenario, out, method=method, **settings)
    # the options as given (inverse.json has every setting the method used)
    write_run_provenance(out, "inverse", scenario, {"method": method, **settings, "model": result.model})
    return result


def picture(scenario: Scenario | Mapping | str | Path, out: str | Path, time: float = 0.0,
            joint_motion: JointMotion | str | Path | None = None) -> Path:
    """The rigid robot at the pose of t = `time` s (bases or rails, links, platform, trajectory,
    dimensions) as a PNG; `flex3rrr picture`. Returns the file's path."""
    from studies.pictures import robot_figure

    scenario = as_scenario(scenario)
    locked_time(scenario, time)
    joint_motion = as_joint_motion(joint_motion, scenario)  # the rails are drawn over the whole run
    given = str(out)
    out = Path(out).expanduser().resolve()
    if out.is_dir():
        raise OptionError(f"--out {given}: is a folder; name the picture file (.png)")
    if out.suffix.lower() != ".png":
        raise OptionError(f"--out {given}: the picture is written as .png")
    out_folder(out.parent, "--out")  # a folder that exists or can be made, writable
    robot_figure(scenario, out, time, joint_motion)
    return out


def parse_size(text: str) -> tuple[int, int]:
    """"640x660" -> (640, 660) (OptionError otherwise)."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise OptionError(f"--size {text!r}: give WIDTHxHEIGHT in pixels, e.g. 768x794")
    return int(parts[0]), int(parts[1])


def animate(scenario: Scenario | Mapping | str | Path, model: str | list[str], out: str | Path,
            scale: float = 20.0, fps: float = 25.0, frame_step: float = 0.02,
            joint_motion: JointMotion | str | Path | None = None, size: tuple[int, int] | None = None,
            progress: bool | None = None) -> Path:
    """An animation of the deformed robot (GIF; MP4 with ffmpeg) of one model, or two overlaid
    (`model` a list of two): links magnified `scale` times, a frame every `frame_step` s, `fps`
    frames per second, `size` (width, height) in pixels (default `studies.pictures.ANIMATION_SIZE`);
    `flex3rrr animate`. `progress`: bars (None: in a notebook or on a terminal). Returns the path."""
    from planar_robot.progress import interactive
    from studies.models import check_input, deformed_shapes
    from studies import pictures

    models = [model] if isinstance(model, str) else list(model)
    scenario = as_scenario(scenario)
    for name in models:
        check_input(name, scenario)
    joint_motion = as_joint_motion(joint_motion, scenario)
    given = str(out)
    out = Path(out).expanduser().resolve()
    if out.is_dir():
        raise OptionError(f"--out {given}: is a folder; name the animation file")
    if not models:
        raise OptionError("--model: name the model to draw")
    if len(models) > 2:
        raise OptionError(f"--model given {len(models)} times: at most two models are overlaid")
    if len(set(models)) < len(models):
        raise OptionError(f"--model {models[0]} given twice")
    formats = pictures.animation_formats()
    if out.suffix not in formats:
        raise OptionError(f"--out {out}: write the animation as {' or '.join(formats)}"
                          + ("" if ".mp4" in formats else " (MP4 needs ffmpeg, which is not installed)"))
    try:
        pictures.check_animation_options(scale, fps, size)
        pictures.frame_indices(scenario, frame_step)
    except ValueError as err:
        raise OptionError(str(err)) from None
    pictures.check_animation(scenario, len(models), frame_step, out, given, size)  # memory, a writable --out
    progress = interactive() if progress is None else progress
    shapes = {m: deformed_shapes(m, scenario, joint_motion, progress=progress) for m in models}
    pictures.animate(scenario, shapes, out, scale=scale, fps=fps, frame_step=frame_step, progress=progress,
                     joint_motion=joint_motion, size=size)
    return out
