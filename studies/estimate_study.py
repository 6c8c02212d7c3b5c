"""The estimate study (kind = "estimate"): a KED run's estimate of its own discrepancy
(`ked_method.estimate`, SPEC section 14) against the discrepancy measured against the reference.

Its cases are the cases of other studies (`options.studies`, study files relative to this one) and
the example robots (`options.robots`, scenario files); every one runs in the study's models (the
KED models and the reference), cached like any sweep (the same entries as those studies'). Per
case, KED model, channel (dx, dy, dphi, tau_i - tau_i,rigid) and measure (peak, l2): the measured
discrepancy, the estimate and their ratio. The criterion (issue 29): wherever the measured
discrepancy exceeds `APPLIES_ABOVE`, the estimate lies within a factor 3 of it and not below half of
it, RATIO_RANGE. Writes cases.csv, summary.md (the ratio's range per source, every case outside the
range) and estimate.png (estimate against measured, log-log, the factor-3 band drawn).
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from planar_robot.dynamics import simulate_rigid
from planar_robot.result_files import resolved_table, write_result, write_result_table
from planar_robot.scenario import ScenarioError
from studies.metrics import discrepancies
from studies.models import check_input
from studies.report import markdown_table, pyplot, save_figure, write_index
from studies.runner import DEFAULT_CACHE, Record, Task, case_content, code_version, run_tasks
from studies.study import Study, StudyError, load_study

APPLIES_ABOVE = 0.003        # the criterion applies where the measured discrepancy exceeds 0.3 %
RATIO_RANGE = (0.5, 3.0)     # estimate / measured: not below half, within a factor 3 above
CHANNELS = ["dx", "dy", "dphi", "tau1", "tau2", "tau3"]
KED_MODELS = ("ked", "ked2")


# The significant digits of the estimate study's table and page: it compares an estimate with a
# measured discrepancy, a factor-level check, and the ratio of the two carries the round-off of a
# measured discrepancy near zero (229.725 and 229.734 under the default and the Sandybridge OpenBLAS
# kernels: speed, frequency=1.0, ked2, dy) beyond 6 digits.
ESTIMATE_DIGITS = 4

def study_cases(study: Study) -> list[tuple[str, str, object]]:
    """(source, case label, scenario) of every case of `options.studies` and robot of `options.robots`."""
    from studies.architectures import robots_of

    folder = Path(study.folder or ".")
    cases = []
    for name in study.options.get("studies", []):
        try:
            source = load_study(folder / name)
        except (StudyError, OSError) as err:
            raise StudyError(f"options.studies: {name}: {err}") from None
        for case in source.cases:
            try:
                cases.append((source.name, case.label, source.scenario(case)))
            except ScenarioError as err:
                raise StudyError(f"options.studies: {name}: case {case.label}: {err}") from None
    if study.options.get("robots"):
        cases += [("robots", label, scenario) for label, scenario in robots_of(study)]
    if not cases:
        raise StudyError("an estimate study needs options.studies or options.robots: the cases to run")
    return cases


def tasks_of(study: Study, cases: list) -> tuple[list[Task], list[Record]]:
    versions = {m: code_version(m) for m in study.models}
    tasks, invalid = [], []
    for i, (source, label, scenario) in enumerate(cases):
        values = scenario.to_dict()
        for m in study.models:
            try:
                check_input(m, scenario)
            except ScenarioError as err:
                invalid.append(Record(i, f"{source}: {label}", m, "", "invalid", str(err), 0.0, False, None))
                continue
            tasks.append(Task(i, f"{source}: {label}", m, scenario, case_content(values, m, versions[m])))
    return tasks, invalid


def comparison_rows(source: str, label: str, model: str, measured: dict[str, float], estimate) -> list[dict]:
    """One row per channel and measure: measured, estimate, their ratio, whether the criterion
    applies there and holds."""
    rows = []
    for c in CHANNELS:
        for kind, table in (("peak", estimate.peak), ("l2", estimate.l2)):
            m, e = measured[f"{kind}_{c}"], table[c]
            applies = bool(np.isfinite(m) and m > APPLIES_ABOVE)
            ratio = e / m if np.isfinite(m) and m > 0 else float("nan")
            rows.append({"source": source, "case": label, "model": model, "channel": c, "measure": kind,
                         "measured": m, "estimate": e, "ratio": ratio, "applies": applies,
                         "holds": bool(RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1]) if applies else True})
    return rows


def estimate_study(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                   cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    """Run every case in every model; write cases.csv, summary.md and estimate.png."""
    if study.reference is None or not set(KED_MODELS) & set(study.models):
        raise StudyError("an estimate study needs a reference and ked or ked2 among its models")
    cases = study_cases(study)
    tasks, invalid = tasks_of(study, cases)
    records = run_tasks(tasks, cache, jobs, scheduler, progress, desc=study.name) + invalid
    ok = {(r.case, r.model): r for r in records if r.status == "ok"}
    rows, failed = [], []
    for i, (source, label, scenario) in enumerate(cases):
        reference = ok.get((i, study.reference))
        for m in (m for m in study.models if m in KED_MODELS):
            if (i, m) not in ok or reference is None:
                bad = next((r for r in records if r.case == i and r.model in (m, study.reference) and r.status != "ok"),
                           None)
                failed.append({"source": source, "case": label, "model": m,
                               "reason": bad.reason if bad else "not run"})
                continue
            response = ok[(i, m)].response()
            measured = discrepancies(response, reference.response(), simulate_rigid(scenario))
            rows += comparison_rows(source, label, m, measured, response.estimate)
    table = pd.DataFrame(rows)
    out = results / study.name
    write_result_table(out / "cases.csv", resolved_table(table, ESTIMATE_DIGITS) if not table.empty
                       else pd.DataFrame(columns=["source"]), ESTIMATE_DIGITS)
    md = io.StringIO()
    md.write(f"# {study.title}\n\n{study.description}\n\n")
    md.write(criterion_text(table))
    if failed:
        md.write(f"{len(failed)} (case, model) did not run or have no reference:\n\n"
                 + markdown_table(pd.DataFrame(failed), ["source", "case", "model", "reason"]) + "\n\n")
    if not table.empty:
        scatter(table, study.reference, out / "estimate.png")
        md.write("![estimate.png](estimate.png)\n\n")
    md.write("Full table (fractions): [cases.csv](cases.csv).\n")
    write_result(out / "summary.md", md.getvalue(), ESTIMATE_DIGITS)
    write_index(results)
    return records


def criterion_text(table: pd.DataFrame) -> str:
    """The criterion's outcome: per source and model the range of estimate / measured where it
    applies, and every row outside RATIO_RANGE."""
    if table.empty:
        return "No case ran with its reference.\n\n"
    low, high = RATIO_RANGE
    applies = table[table.applies]
    md = (f"Criterion: wherever the measured discrepancy exceeds {100 * APPLIES_ABOVE:g} %, "
          f"{low:g} <= estimate / measured <= {high:g}. It applies to {len(applies)} of {len(table)} "
          f"(case, model, channel, measure); it holds for {int(applies.holds.sum())}.\n\n")
    if not applies.empty:
        groups = applies.groupby(["source", "model"], sort=False)
        summary = groups.ratio.agg(["count", "min", "median", "max"]).reset_index()
        summary["outside"] = groups.holds.apply(lambda h: int((~h).sum())).to_numpy()
        md += markdown_table(summary, list(summary.columns)) + "\n\n"
    outside = applies[~applies.holds].copy()
    if not outside.empty:
        for c in ("measured", "estimate"):
            outside[c] = 100 * outside[c]
        md += ("Outside the range (per cent):\n\n"
               + markdown_table(outside, ["source", "case", "model", "channel", "measure", "measured", "estimate",
                                          "ratio"]) + "\n\n")
    return md


def scatter(table: pd.DataFrame, reference: str, path: Path) -> None:
    """Estimate against measured, every row with both positive, log-log; the diagonal, the factor-3
    band and the half line drawn, the criterion's threshold shaded off."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.2, 5.6))
    shown = table[(table.measured > 0) & (table.estimate > 0)]
    lo = max(1e-6, 0.5 * min(shown.measured.min(), shown.estimate.min())) if not shown.empty else 1e-5
    hi = 2 * max(shown.measured.max(), shown.estimate.max()) if not shown.empty else 1.0
    line = np.array([lo, hi])
    ax.fill_between(line, line / 3, line * 3, color="0.88", label="factor 3")
    ax.plot(line, line, "k-", lw=0.8, label="estimate = measured")
    ax.plot(line, line * RATIO_RANGE[0], "k:", lw=0.8, label="half")
    ax.axvspan(lo, APPLIES_ABOVE, color="0.96", zorder=0)
    markers = {"ked": "o", "ked2": "s"}
    for (model, measure), part in shown.groupby(["model", "measure"]):
        color = f"C{sorted(set(shown.model)).index(model)}"
        ax.scatter(part.measured, part.estimate, s=16, marker=markers.get(model, "^"), edgecolors=color,
                   facecolors="none" if measure == "peak" else color, label=f"{model} {measure}", alpha=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel(f"measured discrepancy against {reference} (fraction)")
    ax.set_ylabel("the run's own estimate (fraction)")
    ax.set_title(f"estimate against measured (criterion right of {100 * APPLIES_ABOVE:g} %)", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="upper left")
    save_figure(fig, path)
