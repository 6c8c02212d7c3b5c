"""Mesh and time-step convergence study of the Exudyn reference, for the paper case or any scenario.

Runs the scenario at pairs (elements per link n, time step h) in chains, each row the previous one
refined by 2 (in both n and h for the paper case; for another scenario also in h alone and in n
alone, so that the two errors can be told apart), and reports the peak errors and how much they
(and the relative L2 of the histories) change from one level to the next. A setting is converged
when every later refinement of its chain changes every channel by less than 0.5 % (`CRITERION`).
Writes `table.csv` and `README.md` to the output folder (nothing machine-dependent: the run times
go to `timings.csv`, git-ignored):

    python -m reference_exudyn convergence --out results/exudyn_convergence
    python -m reference_exudyn convergence --scenario studies/robots/3prr.toml --out results/exudyn_convergence_3prr
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from planar_robot.response import write_table
from planar_robot.result_files import resolved_table, write_result, write_result_table
from planar_robot.scenario import Scenario, load_scenario, paper_case
from reference_exudyn.solver import simulate

# (elements per link, time step): three chains, each level the previous refined by 2 in both
LEVELS = [
    [(2, 4e-3), (4, 2e-3), (8, 1e-3), (16, 5e-4)],
    [(4, 5e-3), (8, 2.5e-3)],
    [(4, 1e-3), (8, 5e-4), (16, 2.5e-4)],
]
CHANNELS = ["dx", "dy", "dphi"]
CRITERION = 0.005


def scenario_levels(scenario: Scenario) -> list[list[tuple[int, float]]]:
    """Chains for any scenario around its defaults (n0 = `elements_per_link`, h0 = `exudyn.time_step`):
    both refined from (n0/2, 2 h0); the step alone at n0 down to h0/8; the elements alone at h0/4."""
    n0, h0 = scenario.discretization.elements_per_link, scenario.exudyn.time_step
    half = max(1, n0 // 2)
    return [
        [(half, 2 * h0), (n0, h0), (2 * n0, h0 / 2), (4 * n0, h0 / 4)],
        [(n0, h0), (n0, h0 / 2), (n0, h0 / 4), (n0, h0 / 8)],
        [(half, h0 / 4), (n0, h0 / 4), (2 * n0, h0 / 4), (4 * n0, h0 / 4)],
    ]


def study(scenario: Scenario | None = None, levels: list | None = None, links: str = "ancf") -> pd.DataFrame:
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
            r = simulate(scenario, links=links, time_step=h, elements_per_link=n)
            wall = time.perf_counter() - start
            row: dict = {"chain": chain + 1, "elements_per_link": n, "time_step": h, "wall_time_s": round(wall, 3)}
            for c, series in zip(CHANNELS, r.errors.T):
                row[f"peak_{c}"] = float(np.max(np.abs(series)))
            row["peak_tau1"] = float(np.max(np.abs(r.tau[:, 0])))
            # size of the moments' oscillating part against the moments (largest actuator)
            row["tau_osc_ratio"] = float(np.max(np.max(np.abs(r.tau - tau_rigid), axis=0) / np.max(np.abs(tau_rigid), axis=0)))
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


def _refines_both(levels: list) -> bool:
    return all(b[0] == 2 * a[0] and b[1] == a[1] / 2 for chain in levels for a, b in zip(chain, chain[1:]))


def markdown(table: pd.DataFrame, title: str = "paper case", both: bool = True,
             command: str = "python -m reference_exudyn convergence") -> str:
    """The table as markdown; `both`: every chain refines n and h together (the paper case's text);
    `command`: the command that regenerates it."""
    refinement = (["Each row refines the previous row of its chain by 2 in both the elements per link n and the",
                   "time step h. `peak change` is | max|c| (coarser) - max|c| (this row) | / max|c| (this row);"]
                  if both else
                  ["Each row refines the previous row of its chain by 2: in both the elements per link n and the",
                   "time step h (chain 1), in h alone (chain 2), in n alone (chain 3). `peak change` is",
                   "| max|c| (coarser) - max|c| (this row) | / max|c| (this row);"])
    lines = [
        f"# Convergence of the Exudyn ANCF reference ({title})",
        "",
        *refinement,
        "`L2 change` is the relative L2 difference of the histories (for the moments: of their oscillating",
        "part tau - tau_rigid, largest of the three motors). Converged when the peak changes",
        f"are below {100 * CRITERION:.1f} % (issue 3). Regenerate: `{command}`.",
        "",
        "| chain | n | h [s] | peak dx [mm] | peak dy [mm] | peak dphi [rad] | peak change dx, dy, dphi [%] | L2 change dx, dy, dphi [%] | L2 change tau - tau_rigid [%] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    small = table.peak_dx.max() < 1e-5  # sub-micrometre errors (links pinned at both ends): more digits
    for _, r in table.iterrows():
        if np.isfinite(r.get("peak_change_dx", np.nan)):
            pc = ", ".join(f"{100 * r[f'peak_change_{c}']:.3f}" for c in CHANNELS)
            lc = ", ".join(f"{100 * r[f'l2_change_{c}']:.3f}" for c in CHANNELS)
            tc = f"{100 * r['l2_change_tau_osc']:.3f}"
        else:
            pc = lc = tc = "-"
        peaks = (f"{1e3 * r.peak_dx:.4e} | {1e3 * r.peak_dy:.4e} | {r.peak_dphi:.4e}" if small else
                 f"{1e3 * r.peak_dx:.4f} | {1e3 * r.peak_dy:.4f} | {r.peak_dphi:.5f}")
        lines.append(f"| {int(r.chain)} | {int(r.elements_per_link)} | {r.time_step:g} | {peaks} | {pc} | {lc} | {tc} |")
    return "\n".join(lines) + "\n"


def converged_settings(table: pd.DataFrame, moments: bool = True) -> pd.DataFrame:
    """Per chain the coarsest row from which every later refinement changes every channel (peak and
    L2 of dx, dy, dphi; with `moments` also the L2 of the moments' oscillating part) by less than
    `CRITERION`; no row when the chain's last refinement still changes more."""
    cols = [f"{k}_change_{c}" for k in ("peak", "l2") for c in CHANNELS] + (["l2_change_tau_osc"] if moments else [])
    out = []
    for _, rows in table.groupby("chain", sort=True):
        ok = (rows[cols] < CRITERION).all(axis=1).to_numpy()
        for k in range(len(rows) - 1):
            if ok[k + 1:].all():
                out.append(rows.iloc[k])
                break
    return pd.DataFrame(out)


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


def _found(table: pd.DataFrame, moments: bool) -> str:
    found = converged_settings(table, moments)
    if found.empty:
        return "none (every chain's last refinement still changes a channel by more)"
    rows = ", ".join(f"chain {int(r.chain)}: (n = {int(r.elements_per_link)}, h = {r.time_step:g} s)"
                     for _, r in found.iterrows())
    missing = sorted(set(table.chain) - set(found.chain))
    return rows + (f"; chain {', '.join(str(int(c)) for c in missing)} does not converge within its levels"
                   if missing else "")


def verdict(table: pd.DataFrame) -> str:
    """The converged settings of each chain, in words: on every channel, and on the platform errors
    alone (the moments' oscillating part can be too small to converge: its size is given)."""
    return (f"Converged (every later refinement of its chain changes the channel by less than "
            f"{100 * CRITERION:.1f} %, peak and L2), on every channel: {_found(table, True)}; on the platform "
            f"errors dx, dy, dphi alone: {_found(table, False)}. The moments' oscillating part tau - tau_rigid "
            f"is at most {100 * table.tau_osc_ratio.max():.2g} % of the rigid moments' peak.\n")


def main(out: Path = Path("results/exudyn_convergence"), scenario_file: Path | None = None) -> None:
    """The study of the paper case (its chains `LEVELS` and the reasons for its default), or of a
    scenario file (`scenario_levels` around its defaults, and the converged settings found)."""
    scenario = paper_case() if scenario_file is None else load_scenario(scenario_file)
    levels = LEVELS if scenario_file is None else scenario_levels(scenario)
    table = study(scenario, levels)
    table = resolved_table(table.drop(columns=["wall_time_s"])).assign(wall_time_s=table["wall_time_s"])
    ex, n = scenario.exudyn, scenario.discretization.elements_per_link
    title = "paper case" if scenario_file is None else Path(scenario_file).as_posix()
    command = "python -m reference_exudyn convergence" + (
        "" if scenario_file is None else f" --scenario {title} --out {Path(out).as_posix()}")
    text = (markdown(table, title, _refines_both(levels), command) + f"\nDefault: n = {n} ANCF elements per link, h = {ex.time_step:g} s "
            f"(`[discretization] elements_per_link`, `[exudyn] time_step`).\n\n"
            + (CHOICE if scenario_file is None else verdict(table)) + "\n" + newton_check(scenario))
    write_table(out / "timings.csv", table[["chain", "elements_per_link", "time_step", "wall_time_s"]])
    write_result_table(out / "table.csv", table.drop(columns=["wall_time_s"]))
    write_result(out / "README.md", text)
    print(text)


if __name__ == "__main__":
    main()
