"""Inverse dynamics outputs: the `flex3rrr inverse` command's files and the inverse study, which
validates the corrected joint motion by driving the Exudyn reference with it.

Files of `inverse SCENARIO --out DIR`: joint_motion.csv (t, theta1..3: the corrected motion at the
scenario's output step), moments.csv (t, tau1..3 of the corrected motion, flexible tau1..3 of the
driving force method, rigid tau1..3), history.csv (one row per iteration: predicted peak errors,
residual norm, Krylov iterations, model runs, wall time) and inverse.json (status, reason, settings,
smoothness of the correction).
"""
from __future__ import annotations

import io
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planar_robot.response import ERRORS, csv_text, write_table
from planar_robot.result_files import significant_all, write_result, write_result_table
from planar_robot.errors import InputError
from planar_robot.scenario import Scenario
from studies import DEFAULT_CACHE
from studies.study import Study, StudyError

if TYPE_CHECKING:
    import pandas as pd

    from studies.runner import Record

# the settings each method takes (beside model, max_correction, time_step)
METHOD_SETTINGS = {
    "newton": {"tolerance", "max_iterations", "spacing"},
    "filtered": {"tolerance", "max_iterations", "cutoff_ratio", "relaxation", "extension"},
    "plain": {"tolerance", "max_iterations", "relaxation"},
}
COMMON_SETTINGS = {"model", "max_correction", "time_step"}


class InverseOptionError(InputError):
    """A bad option of the inverse (named as the command line spells it)."""


DEFAULT_MODEL = "ked2"  # the inverse's KED: the second-order model, the closest to the reference


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_inverse_options(method: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The settings of `method`, checked (InverseOptionError naming the first bad one); unset
    (None) settings are dropped, so the method's defaults apply."""
    from ked_method.inverse import MODEL_ORDERS

    if method not in METHOD_SETTINGS:
        raise InverseOptionError(f"--method {method!r}: must be one of {', '.join(METHOD_SETTINGS)}")
    settings = {k: v for k, v in settings.items() if v is not None}
    unknown = set(settings) - METHOD_SETTINGS[method] - COMMON_SETTINGS
    if unknown:
        takes = ", ".join(_option(k) for k in sorted(METHOD_SETTINGS[method]))
        raise InverseOptionError(f"{', '.join(_option(k) for k in sorted(unknown))}: not an option of the "
                                 f"{method} method (it takes {takes})")
    model = settings.get("model", DEFAULT_MODEL)
    if model not in MODEL_ORDERS:
        raise InverseOptionError(f"--model {model!r}: must be one of {', '.join(MODEL_ORDERS)}")
    checks = {
        "tolerance": (lambda v: v > 0, "must be positive"),
        "max_iterations": (lambda v: isinstance(v, int) and v >= 1, "must be an integer >= 1"),
        "cutoff_ratio": (lambda v: 0 < v < 1, "must lie in (0, 1) (a fraction of the first natural frequency)"),
        "relaxation": (lambda v: 0 < v <= 1, "must lie in (0, 1]"),
        "extension": (lambda v: v >= 0, "must be >= 0"),
        "spacing": (lambda v: v > 0, "must be positive"),
        "max_correction": (lambda v: v > 0, "must be positive (a fraction of the rigid joint stroke)"),
        "time_step": (lambda v: v > 0, "must be positive"),
    }
    for name, value in settings.items():
        if name in checks:
            ok, why = checks[name]
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not number or not np.isfinite(value) or not ok(value):
                raise InverseOptionError(f"{_option(name)} {value!r}: {why}")
    return {**settings, "model": model}


def check_scenario_options(scenario: Scenario, method: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The checks of the options (already checked alone) that need the scenario
    (InverseOptionError): a --time-step the inverse would not use as given, a --spacing that
    cannot represent a correction. Returns the settings with the scenario's default spacing
    filled in when none was asked for (`newton_krylov.default_spacing`: finer than 10 ms for a
    robot whose first mode needs it)."""
    from ked_method.inverse import INVERSE_TIME_STEP, inverse_scenario
    from ked_method.newton_krylov import KNOT_INTERVALS_PER_PERIOD, default_spacing, spacing_limits
    from studies.models import check_flexible

    check_flexible(scenario, "nothing deflects, so there is nothing to correct: the rigid inverse kinematics "
                   "(flex3rrr run --model rigid) give the joint motion that follows the trajectory")
    asked = settings.get("time_step")
    step = inverse_scenario(scenario, INVERSE_TIME_STEP if asked is None else asked).discretization.time_step
    if asked is not None and abs(step - asked) > 1e-9 * asked:
        d = scenario.discretization
        raise InverseOptionError(
            f"--time-step {asked!r}: the inverse's KED step must be a whole multiple of discretization.time_step "
            f"= {d.time_step!r} s that divides discretization.output_step = {d.output_step!r} s (the largest such "
            f"step up to {asked!r} s is {step!r} s)")
    if method == "newton":
        low, high = spacing_limits(scenario, step)
        asked = "spacing" in settings
        spacing = settings["spacing"] if asked else default_spacing(high)
        option = f"--spacing {spacing!r}" if asked else f"the default spacing {spacing!r} s"
        if spacing < low:
            raise InverseOptionError(f"{option}: at least two of the inverse's KED steps ({low!r} s)")
        if spacing > high:
            raise InverseOptionError(
                f"{option}: too coarse to represent a correction; the splines carry no content at the "
                f"robot's first natural frequency {1.0 / (KNOT_INTERVALS_PER_PERIOD * high):.3g} Hz, where the error "
                f"lies: at most {high:.3g} s (1/{KNOT_INTERVALS_PER_PERIOD} of its period)")
        settings = {**settings, "spacing": spacing}
    return settings


def solve_inverse(scenario: Scenario, method: str = "newton", **settings):
    """Run an inverse method (settings already checked)."""
    from ked_method.inverse import modified_driving_force_method
    from ked_method.newton_krylov import newton_krylov_method

    if method == "newton":
        return newton_krylov_method(scenario, **settings)
    if method == "plain":
        return modified_driving_force_method(scenario, cutoff_ratio=np.inf, extension=0.0, **settings)
    return modified_driving_force_method(scenario, **settings)


def history_table(result, wall_time: bool = True) -> dict[str, np.ndarray]:
    """The method's iterations as columns (with the wall time so far, unless `wall_time` is false:
    committed study results hold nothing machine-dependent)."""
    rows = [asdict(it) for it in result.history]
    names = [n for n in rows[0] if wall_time or n != "wall_time"]
    return {("iteration" if n == "number" else n): np.array([row[n] for row in rows]) for n in names}


def summary_of(result, wall_time: bool = True) -> dict[str, Any]:
    s = result.smoothness
    last = result.history[-1]
    return {
        "status": result.status, "reason": result.reason, "method": result.method, "model": result.model,
        "iterations": len(result.history) - 1, "model_runs": last.model_runs,
        **({"wall_time": last.wall_time} if wall_time else {}),
        "predicted_peak_errors": [last.max_dx, last.max_dy, last.max_dphi],
        "peak_correction": s.peak_correction.tolist(),
        "peak_correction_acceleration": s.peak_correction_acceleration.tolist(),
        "correction_bound": s.bound.tolist(), "settings": result.settings}


# The significant digits the inverse's outputs carry: Newton-Krylov stops at a residual of 1e-3 of
# the first (GMRES at 1e-2), and its results move by up to 1e-3 of themselves between OpenBLAS
# kernels (the predicted peak errors after the correction, 2.251e-05 and 2.249e-05 m under the
# default and the Prescott kernels; the peak correction, the reference's error reduction).
INVERSE_DIGITS = 3


def write_inverse(result, out: Path, wall_time: bool = True) -> None:
    """Write the history and status always; the joint motion and moments only when converged
    (`wall_time` false: no run times, as in the committed study results). At the precision of the
    committed results (`planar_robot.result_files`) with INVERSE_DIGITS, but for the joint motion: a
    command that drives the next run, it keeps the 11 digits of a response (and its bytes when it
    agrees at the usual 6)."""
    d = INVERSE_DIGITS
    write_result_table(out / "history.csv", history_table(result, wall_time), d)
    write_result(out / "inverse.json", json.dumps(significant_all(summary_of(result, wall_time), d), indent=1,
                                                  default=float), d)
    if not result.converged:
        for name in ("joint_motion.csv", "moments.csv"):
            (out / name).unlink(missing_ok=True)  # never leave a stale result beside a failed one
        return
    motion = result.joint_motion()
    write_result(out / "joint_motion.csv", csv_text(motion.names, np.column_stack([motion.t, motion.theta])))
    columns = {"t": result.t}
    for label, tau in (("tau", result.tau), ("tau_flexible", result.tau_flexible), ("tau_rigid", result.tau_rigid)):
        columns.update({f"{label}{i + 1}": tau[:, i] for i in range(3)})
    write_result_table(out / "moments.csv", columns, d)


def run_inverse(scenario: Scenario, out: Path, method: str = "newton", **settings):
    """An inverse method on the scenario (default: Newton-Krylov), written to `out`; the options are
    checked before anything runs (InverseOptionError)."""
    from planar_robot.trajectory import end_time

    settings = check_scenario_options(scenario, method, check_inverse_options(method, settings))
    if method != "plain":  # the extension stops where the trajectory does (a pose table's last sample)
        available = end_time(scenario.trajectory) - scenario.trajectory.duration
        step = scenario.discretization.output_step
        default = {"newton": 0.3, "filtered": 0.5}[method]
        if settings.get("extension", default) > available:
            settings["extension"] = step * math.floor(available / step + 1e-9)
    result = solve_inverse(scenario, method, **settings)
    write_inverse(result, out)
    return result


def inverse_study(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                  cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    """Every inverse method on the base scenario, side by side; the reference driven by the
    rigid-IK and by each corrected joint motion; chain 1's oscillating moment from KED and the reference."""
    import pandas as pd

    from studies.models import MODELS, run_model
    from planar_robot.units import channel_label, channel_unit, displayed
    from studies.report import TIMINGS, markdown_table, pyplot, save_figure, write_index
    from studies.runner import run_study

    plt = pyplot()

    out = results / study.name
    scenario = study.scenario(study.cases[0])
    reference = study.reference or "exudyn-ancf"
    options = dict(study.options)
    methods = options.pop("methods", ["plain", "filtered", "newton"])
    inverse_models = options.pop("inverse_models", ["ked", "ked2"])
    runs = [(m, k) for k in inverse_models for m in methods]
    from ked_method.inverse import MODEL_ORDERS

    # every option checked before anything runs
    for key, values, known in (("methods", methods, METHOD_SETTINGS), ("inverse_models", inverse_models, MODEL_ORDERS)):
        if not isinstance(values, list) or not values or any(v not in known for v in values):
            raise StudyError(f"options.{key} = {values!r}: a list of {', '.join(known)}")
    for m in methods:
        try:
            checked = check_inverse_options(m, {key: v for key, v in options.items() if key in METHOD_SETTINGS[m]
                                                | COMMON_SETTINGS} | {"model": "ked"})
            check_scenario_options(scenario, m, checked)
        except InverseOptionError as err:
            raise StudyError(f"options: {err}".replace("--", "").replace("-", "_")) from None
    records = run_study(study, cache, jobs, scheduler, progress)  # the models along the rigid IK
    by_model = {r.model: r.response() for r in records if r.status == "ok"}
    before = np.max(np.abs(by_model[reference].errors), axis=0) if reference in by_model else None
    md = io.StringIO()
    md.write(f"# {study.title}\n\n{study.description}\n\n")
    rows, best, timings = [], None, []
    for method, model in runs:
        settings = {key: v for key, v in options.items() if key in METHOD_SETTINGS[method] | COMMON_SETTINGS}
        settings = check_scenario_options(scenario, method, check_inverse_options(method, {**settings, "model": model}))
        folder = out / f"{method}-{model}"
        result = solve_inverse(scenario, method, **settings)
        write_inverse(result, folder, wall_time=False)
        last = result.history[-1]
        timings.append({"method": method, "model": model, "model runs": last.model_runs, "seconds": last.wall_time})
        row = {"method": method, "model": model, "status": result.status, "iterations": len(result.history) - 1,
               "model runs": last.model_runs, "KED dx": last.max_dx, "KED dy": last.max_dy, "KED dphi": last.max_dphi}
        if result.converged and before is not None:
            from planar_robot.joint_motion import read_joint_motion

            motion = read_joint_motion(folder / "joint_motion.csv")  # what a user drives the reference with
            corrected = run_model(reference, scenario, motion)
            after = np.max(np.abs(corrected.errors), axis=0)
            row.update({f"reduction {c}": b / a for c, b, a in zip(ERRORS, before, after)})
            row.update({f"{reference} {c}": a for c, a in zip(ERRORS, after)})
            if model in MODELS:  # the model the command was made for, driven by the same file
                mismatch = np.max(np.abs(corrected.errors - run_model(model, scenario, motion).errors), axis=0)
                row.update({f"mismatch {c}": v for c, v in zip(ERRORS, mismatch)})
            row.update({"peak correction [mrad]": 1e3 * np.max(result.smoothness.peak_correction),
                        "peak correction acc. [rad/s2]": np.max(result.smoothness.peak_correction_acceleration)})
            if method == "newton" and (best is None or model == "ked2"):
                best = (result, folder, corrected)
        rows.append(row)
    table = pd.DataFrame(rows)
    write_result_table(out / "methods.csv", table, INVERSE_DIGITS)
    write_table(out / TIMINGS, pd.DataFrame(timings))  # run times: machine-dependent, git-ignored
    md.write("## The methods side by side\n\nKED dx, dy, dphi: the residual the model predicts after the "
             "method (m, rad); reduction: the reference's peak error under the rigid-IK command over its peak "
             "under the corrected command; mismatch: reference minus the method's model, both driven by the "
             "same corrected joint motion (the floor a model-based inverse can reach); each method's files in "
             "its folder `<method>-<model>/`.\n\n" + markdown_table(table, list(table.columns)) + "\n\n")
    if best is not None:
        result, folder, corrected = best
        write_inverse(result, out, wall_time=False)  # the best method's files at the top of the study folder
        history = pd.DataFrame(history_table(result, wall_time=False))
        md.write(f"## Newton-Krylov with `{result.model}`\n\nStatus **{result.status}** after "
                 f"{len(result.history) - 1} Newton step(s); history (KED-predicted peak errors over the run, "
                 "band_*: within the correction basis):\n\n" + markdown_table(history, list(history.columns)) + "\n\n")
        s = result.smoothness
        listed = lambda v, f: ", ".join(f"{x:{f}}" for x in v)  # noqa: E731  (no padding that moves with the numbers)
        md.write(f"Peak joint correction {listed(1e3 * s.peak_correction, '.2f')} mrad (bound "
                 f"{listed(1e3 * s.bound, '.1f')} mrad), peak angular acceleration of the correction "
                 f"{listed(s.peak_correction_acceleration, '.2f')} rad/s^2.\n\n")
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for ax, c in zip(axes, ERRORS):
            scale = displayed(channel_unit(c))[0]
            ax.plot(corrected.t, scale * getattr(by_model[reference], c), label="rigid-IK command")
            ax.plot(corrected.t, scale * getattr(corrected, c), label=f"corrected command (Newton, {result.model})")
            ax.set_ylabel(channel_label(c))
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"Platform errors of {reference}")
        axes[-1].set_xlabel(channel_label("t"))
        save_figure(fig, out / "errors_corrected.png")
        md.write("![errors_corrected.png](errors_corrected.png)\n\n")
    if "ked" in by_model and reference in by_model:
        from planar_robot.dynamics import simulate_rigid
        from studies.metrics import relative_l2

        rigid = simulate_rigid(scenario)
        osc_k = by_model["ked"].tau[:, 0] - rigid.tau[:, 0]
        osc_r = by_model[reference].tau[:, 0] - rigid.tau[:, 0]
        md.write(f"Chain 1's oscillating moment tau1 - tau1_rigid (driving force method): relative L2 of "
                 f"KED against `{reference}` {100 * relative_l2(osc_k, osc_r):.2f} %; amplitudes "
                 f"{np.max(np.abs(osc_k)):.4f} N m (KED), {np.max(np.abs(osc_r)):.4f} N m (reference).\n\n")
        fig, ax = plt.subplots(figsize=(8, 3.6))
        ax.plot(rigid.t, rigid.tau[:, 0], "k-.", label="rigid robot")
        ax.plot(rigid.t, by_model["ked"].tau[:, 0], label="flexible, KED (driving force method)")
        ax.plot(rigid.t, by_model[reference].tau[:, 0], "--", label=f"flexible, {reference}")
        if best is not None:
            ax.plot(best[0].t, best[0].tau[:, 0], ":", label="modified driving force (Newton), KED")
        ax.set_xlabel(channel_label("t"))
        ax.set_ylabel(channel_label("tau1", scenario.robot))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("Driving moment of chain 1 (like the paper's Fig. 9)")
        save_figure(fig, out / "fig9_tau1.png")
        md.write("![fig9_tau1.png](fig9_tau1.png)\n\n")
    md.write("Files: [methods.csv](methods.csv), [joint_motion.csv](joint_motion.csv), [moments.csv](moments.csv), "
             "[history.csv](history.csv), [inverse.json](inverse.json).\n")
    write_result(out / "summary.md", md.getvalue(), INVERSE_DIGITS)
    write_index(results)
    return records
