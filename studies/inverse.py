"""Inverse dynamics outputs: the `flex3rrr inverse` command's files and the inverse study, which
validates the corrected joint motion by driving the Exudyn reference with it.

Files of `inverse SCENARIO --out DIR`: joint_motion.csv (t, theta1..3: the corrected motion),
moments.csv (t, tau1..3 of the corrected motion, flexible tau1..3 of the driving force method,
rigid tau1..3), history.csv (one row per iteration) and inverse.json (status and settings).
"""
from __future__ import annotations

import io
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from planar3rrr.response import ERRORS, write_atomic, write_table
from planar3rrr.scenario import Scenario
from studies.report import markdown_table, pyplot, save_figure, write_index
from studies.runner import DEFAULT_CACHE, Record, run_study
from studies.study import Study


def history_table(result) -> pd.DataFrame:
    return pd.DataFrame([asdict(it) for it in result.history]).rename(columns={"number": "iteration"})


def write_inverse(result, out: Path) -> None:
    """Write the history and status always; the joint motion and moments only when converged."""
    write_table(out / "history.csv", history_table(result))
    write_atomic(out / "inverse.json", json.dumps({
        "status": result.status, "iterations": len(result.history) - 1, "tolerance": result.tolerance,
        "max_iterations": result.max_iterations, "cutoff_hz": result.cutoff_hz}, indent=1))
    if not result.converged:
        for name in ("joint_motion.csv", "moments.csv"):
            (out / name).unlink(missing_ok=True)  # never leave a stale result beside a failed one
        return
    result.joint_motion().write_csv(out / "joint_motion.csv")
    columns = {"t": result.t}
    for label, tau in (("tau", result.tau), ("tau_flexible", result.tau_flexible), ("tau_rigid", result.tau_rigid)):
        columns.update({f"{label}{i + 1}": tau[:, i] for i in range(3)})
    write_table(out / "moments.csv", columns)


def run_inverse(scenario: Scenario, out: Path, **settings):
    """The modified driving force method on the scenario, written to `out`. The iteration runs on
    the trajectory extended by `extension` (default 0.5 s), as far as the trajectory is defined
    (a pose table ends at its last sample)."""
    from ked_method.inverse import modified_driving_force_method
    from planar3rrr.trajectory import end_time

    available = end_time(scenario.trajectory) - scenario.trajectory.duration
    if settings.get("extension", 0.5) > available:  # whole output steps, never past the table's end
        step = scenario.discretization.output_step
        settings["extension"] = step * math.floor(available / step + 1e-9)
    result = modified_driving_force_method(scenario, **settings)
    write_inverse(result, out)
    return result


def inverse_study(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                  cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    """Modified driving force method on the base scenario; Exudyn driven by the rigid-IK and by the
    corrected joint motion; chain 1's oscillating moment from KED and the reference."""
    plt = pyplot()
    from studies.models import run_model

    out = results / study.name
    scenario = study.scenario(study.cases[0])
    reference = study.reference or "exudyn-ancf"
    records = run_study(study, cache, jobs, scheduler, progress)  # both models along the rigid IK
    by_model = {r.model: r.response() for r in records if r.status == "ok"}
    result = run_inverse(scenario, out, **study.options)
    md = io.StringIO()
    md.write(f"# {study.title}\n\n{study.description}\n\n")
    md.write(f"Status: **{result.status}** after {len(result.history) - 1} correction(s); low-pass cutoff "
             f"{result.cutoff_hz:.2f} Hz; tolerance {result.tolerance} of the first corrected error.\n\n")
    history = history_table(result)
    md.write("Iteration history (KED-predicted peak errors over the run, m and rad; band_*: the part "
             "below the cutoff, which the iteration corrects):\n\n"
             + markdown_table(history, list(history.columns)) + "\n\n")
    if result.converged and reference in by_model:
        corrected = run_model(reference, scenario, result.joint_motion())
        before = np.max(np.abs(by_model[reference].errors), axis=0)
        after = np.max(np.abs(corrected.errors), axis=0)
        predicted = np.array([result.history[-1].max_dx, result.history[-1].max_dy, result.history[-1].max_dphi])
        frame = pd.DataFrame({
            "channel": ERRORS, f"{reference}, rigid-IK command": before,
            f"{reference}, corrected command": after, "reduction factor": before / after,
            "KED-predicted residual": predicted})
        write_table(out / "validation.csv", frame)
        md.write(f"## Validation: `{reference}` driven by the corrected joint motion\n\n"
                 + markdown_table(frame, list(frame.columns)) + "\n\n")
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for ax, c, scale, unit in zip(axes, ERRORS, (1e3, 1e3, 1.0), ("mm", "mm", "rad")):
            ax.plot(corrected.t, scale * getattr(by_model[reference], c), label="rigid-IK command")
            ax.plot(corrected.t, scale * getattr(corrected, c), label="corrected command (modified driving force)")
            ax.set_ylabel(f"{c} [{unit}]")
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"Platform errors of {reference}")
        axes[-1].set_xlabel("t [s]")
        save_figure(fig, out / "errors_corrected.png")
        md.write("![errors_corrected.png](errors_corrected.png)\n\n")
    if "ked" in by_model and reference in by_model:
        from planar3rrr.dynamics import simulate_rigid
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
        if result.converged:
            ax.plot(result.t, result.tau[:, 0], ":", label="modified driving force method, KED")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("tau1 [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("Driving moment of chain 1 (like the paper's Fig. 9)")
        save_figure(fig, out / "fig9_tau1.png")
        md.write("![fig9_tau1.png](fig9_tau1.png)\n\n")
    md.write("Files: [joint_motion.csv](joint_motion.csv), [moments.csv](moments.csv), "
             "[history.csv](history.csv), [validation.csv](validation.csv).\n")
    write_atomic(out / "summary.md", md.getvalue())
    write_index(results)
    return records
