"""Mesh and time-step convergence study of the Exudyn ANCF reference on the paper case.

Runs the paper case at pairs (elements per link n, time step h), each refined in both by 2, and
reports the peak errors and how much they (and the relative L2 of the histories) change from one
level to the next. The default (n, h) is converged when the peak errors change by less than 0.5 %
under that refinement. Writes `table.csv` and `README.md` to the output folder (nothing
machine-dependent: the run times go to `timings.csv`, git-ignored):

    python -m reference_exudyn convergence --out results/exudyn_convergence
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from planar_robot.response import write_atomic, write_table
from planar_robot.scenario import Scenario, paper_case
from reference_exudyn.solver import simulate

# (elements per link, time step): three chains, each level the previous refined by 2 in both
LEVELS = [
    [(2, 4e-3), (4, 2e-3), (8, 1e-3), (16, 5e-4)],
    [(4, 5e-3), (8, 2.5e-3)],
    [(4, 1e-3), (8, 5e-4), (16, 2.5e-4)],
]
CHANNELS = ["dx", "dy", "dphi"]
CRITERION = 0.005


def study(scenario: Scenario | None = None, levels: list | None = None) -> pd.DataFrame:
    """One row per (n, h): peaks of dx, dy, dphi and tau1, and the changes from the previous
    (coarser) level of the same chain."""
    from planar_robot.dynamics import simulate_rigid

    scenario = paper_case() if scenario is None else scenario
    levels = LEVELS if levels is None else levels
    tau_rigid = simulate_rigid(scenario).tau  # the oscillating part of the moments is tau - tau_rigid
    rows = []
    for chain, pairs in enumerate(levels):
        previous = None
        for n, h in pairs:
            start = time.perf_counter()
            r = simulate(scenario, links="ancf", time_step=h, elements_per_link=n)
            wall = time.perf_counter() - start
            row: dict = {"chain": chain + 1, "elements_per_link": n, "time_step": h, "wall_time_s": round(wall, 3)}
            for c, series in zip(CHANNELS, r.errors.T):
                row[f"peak_{c}"] = float(np.max(np.abs(series)))
            row["peak_tau1"] = float(np.max(np.abs(r.tau[:, 0])))
            if previous is not None:
                for c, now, before in zip(CHANNELS, r.errors.T, previous.errors.T):
                    p_now, p_before = np.max(np.abs(now)), np.max(np.abs(before))
                    row[f"peak_change_{c}"] = float(abs(p_before - p_now) / p_now)
                    row[f"l2_change_{c}"] = float(np.linalg.norm(before - now) / np.linalg.norm(now))
                osc_now, osc_before = r.tau - tau_rigid, previous.tau - tau_rigid
                row["l2_change_tau_osc"] = float(np.max(
                    np.linalg.norm(osc_before - osc_now, axis=0) / np.linalg.norm(osc_now, axis=0)))
            rows.append(row)
            previous = r
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame) -> str:
    lines = [
        "# Convergence of the Exudyn ANCF reference (paper case)",
        "",
        "Each row refines the previous row of its chain by 2 in both the elements per link n and the",
        "time step h. `peak change` is | max|c| (coarser) - max|c| (this row) | / max|c| (this row);",
        "`L2 change` is the relative L2 difference of the histories (for the moments: of their oscillating",
        "part tau - tau_rigid, largest of the three motors). Converged when the peak changes",
        f"are below {100 * CRITERION:.1f} % (issue 3). Regenerate: `python -m reference_exudyn convergence`.",
        "",
        "| chain | n | h [s] | peak dx [mm] | peak dy [mm] | peak dphi [rad] | peak change dx, dy, dphi [%] | L2 change dx, dy, dphi [%] | L2 change tau - tau_rigid [%] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        if np.isfinite(r.get("peak_change_dx", np.nan)):
            pc = ", ".join(f"{100 * r[f'peak_change_{c}']:.3f}" for c in CHANNELS)
            lc = ", ".join(f"{100 * r[f'l2_change_{c}']:.3f}" for c in CHANNELS)
            tc = f"{100 * r['l2_change_tau_osc']:.3f}"
        else:
            pc = lc = tc = "-"
        lines.append(
            f"| {int(r.chain)} | {int(r.elements_per_link)} | {r.time_step:g} | "
            f"{1e3 * r.peak_dx:.4f} | {1e3 * r.peak_dy:.4f} | {r.peak_dphi:.5f} | {pc} | {lc} | {tc} |")
    return "\n".join(lines) + "\n"


def newton_check(scenario: Scenario | None = None, tight: float = 1e-8) -> str:
    """How much the default Newton relative tolerance moves the default run (against `tight`)."""
    scenario = paper_case() if scenario is None else scenario
    default = simulate(scenario, links="ancf")
    strict = simulate(scenario.with_values({"exudyn.newton_relative_tolerance": tight}), links="ancf")
    peak = np.max(np.abs(strict.errors), axis=0)
    dev = np.max(np.abs(default.errors - strict.errors), axis=0) / peak
    dtau = np.max(np.abs(default.tau - strict.tau)) / np.max(np.abs(strict.tau))
    ex = scenario.exudyn
    return (
        f"Newton tolerances of the default (absolute {ex.newton_absolute_tolerance:g}, relative "
        f"{ex.newton_relative_tolerance:g}) against relative {tight:g}: largest difference of dx, dy, "
        f"dphi per peak {', '.join(f'{100 * d:.4f}' for d in dev)} %, of the moments {100 * dtau:.4f} % "
        "of their peak.\n")


CHOICE = """Why this default: by the peak criterion alone even (4, 5e-3 s) would pass (chain 2), but
its histories still move by 2 % in L2 under refinement. From (4, 1e-3 s) on, every channel, the
errors and the oscillating part of the driving moments, changes by less than 0.5 % in peak and in
L2 (chain 3); at (4, 2e-3 s) the peaks and the errors' L2 pass too, but the moments' oscillating
part still changes by about 0.8 % (chain 1). 1e-3 s is also the output step, so the response is
sampled on the integration grid without interpolation.
"""


def main(out: Path = Path("results/exudyn_convergence")) -> None:
    scenario = paper_case()
    table = study(scenario)
    ex, n = scenario.exudyn, scenario.discretization.elements_per_link
    text = (markdown(table) + f"\nDefault: n = {n} ANCF elements per link, h = {ex.time_step:g} s "
            f"(`[discretization] elements_per_link`, `[exudyn] time_step`).\n\n" + CHOICE + "\n" + newton_check(scenario))
    write_table(out / "timings.csv", table[["chain", "elements_per_link", "time_step", "wall_time_s"]])
    write_table(out / "table.csv", table.drop(columns=["wall_time_s"]))
    write_atomic(out / "README.md", text)
    print(text)


if __name__ == "__main__":
    main()
