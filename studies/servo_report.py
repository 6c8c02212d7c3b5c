"""How a servo study reads (docs/howto/servo.md): its picture, a servo run's peak platform position
error, joint deviation and servo torque against the servos' own frequency, one line per model and
feedforward (a study without servo runs, no `max_position` column, gets none); and which cases
carry no relative discrepancy (`inverse_residual_only`). The figure is
built here and written by the study report (`studies.report.save_figure`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planar_robot.drive import servo_frequencies
from planar_robot.description import Scenario

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

SERVO_FIGURE = "servo_errors.png"
SERVO_HZ = "servo_hz"  # the case's servo frequency sqrt(k_p / J_tot) / (2 pi) (the lowest leg's), Hz


def servo_columns(scenario: Scenario) -> dict[str, float]:
    """servo_hz of a servo case (none for the prescribed drive)."""
    if not scenario.drive.servo:
        return {}
    return {SERVO_HZ: float(np.min(servo_frequencies(scenario)) / (2.0 * np.pi))}


def inverse_residual_only(scenario: Scenario) -> bool:
    """A servo case fed forward by ked2's Newton inverse: every model leaves only what the inverse
    leaves (a few micrometres of platform error, the two models' own difference), resolved to the
    inverse's tolerance, not to the models' precision (another CPU's OpenBLAS kernel moved ked2's
    relative peak dx discrepancy there by 1 % of itself, 0.0128 -> 0.0130). Its relative
    discrepancies measure no model error, and the case table leaves them out, with the KED runs'
    estimates of them (`ked_method.servo_estimate`: relative to the same residual, c1 + c2 ~ 0):
    compare such cases by their max_position."""
    return scenario.drive.servo and scenario.drive.feedforward == "ked2"


def servo_figure(table: pd.DataFrame, title: str) -> Figure | None:
    """max_position, the largest max_e_i and max_drive_tau_i against servo_hz (None without servo runs)."""
    from matplotlib.figure import Figure  # a figure of its own, outside pyplot's state

    ok = table[table.status == "ok"] if "status" in table else table
    if "max_position" not in ok.columns or SERVO_HZ not in ok.columns or ok.max_position.isna().all():
        return None
    ok = ok[ok.max_position.notna()]
    fig = Figure(figsize=(14, 3.8))
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(wspace=0.35)
    panels = [("max_position", 1e3, "peak position error (mm)", "log"),
              ("max_e", 1e3, "peak joint deviation (mrad, mm)", "log"),
              ("max_drive", 1.0, "peak servo torque (N m, N)", "linear")]
    data = ok.assign(max_e=ok.filter(regex=r"^max_e_\d$").max(axis=1),
                     max_drive=ok.filter(regex=r"^max_drive_tau\d$").max(axis=1))
    groups = ["model"] + (["drive.feedforward"] if "drive.feedforward" in data.columns else [])
    for ax, (column, scale, label, yscale) in zip(axes, panels):
        for key, part in data.groupby(groups):
            part = part.sort_values(SERVO_HZ)
            ax.plot(part[SERVO_HZ], scale * part[column], "o-", label=", ".join(np.atleast_1d(key).astype(str)))
        ax.set_xscale("log")
        ax.set_yscale(yscale)
        ax.set_xlabel("servo frequency sqrt(k_p / J_tot) / 2 pi (Hz)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{title}: servo runs")
    return fig
