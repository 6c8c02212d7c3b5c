"""The estimate study (kind = "estimate"): a KED run's estimate of its own discrepancy
(`ked_method.estimate`, docs/models.md) against the discrepancy measured against the reference.

Its cases are the cases of other studies (`options.studies`, study files relative to this one; not
a servo case fed forward by ked2's inverse, which carries no relative discrepancy:
`studies.servo_report.inverse_residual_only`) and the example robots (`options.robots`, scenario files); every one runs in the study's models (the
KED models and the reference), cached like any sweep (the same entries as those studies'). Per
case, KED model, channel (dx, dy, dphi, tau_i - tau_i,rigid) and measure (peak, l2): the measured
discrepancy, the estimate and their ratio. The criterion (issue 29): wherever the measured
discrepancy exceeds `APPLIES_ABOVE`, the estimate lies within a factor 3 of it and not below half of
it, RATIO_RANGE. `options.map_robots` x `options.map_frequencies` adds a speed map: each of those
robots (scenario files) at each trajectory frequency.

The measured discrepancy is only as good as the reference: each case's reference also runs in the
`SPREAD` variants (refined: twice the elements per link and half its step; a Newton relative
tolerance a thousand times tighter), and a row's `spread` is the largest discrepancy of a variant
against the reference in that channel and measure. Where the spread exceeds half the measured
discrepancy, the reference does not resolve it to a factor 2 (the 3-PRR's slider forces, whose
flexible part is 1.8e-4 N on 3.3 N: a Newton tolerance 1e3 times tighter moves it by 30 % of
itself): the row is `unresolved`, listed on the page, and the criterion does not apply to it.

Writes cases.csv, summary.md (the ratio's range per source, every case outside the range, the
unresolved rows) and estimate.png (estimate against measured, log-log, the factor-3 band drawn).
"""
from __future__ import annotations

import io
from dataclasses import replace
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
from studies.servo_report import inverse_residual_only
from studies.study import Study, StudyError, load_study

APPLIES_ABOVE = 0.003        # the criterion applies where the measured discrepancy exceeds 0.3 %
RATIO_RANGE = (0.5, 3.0)     # estimate / measured: not below half, within a factor 3 above
RESOLVED_BY = 2.0            # ... and where it exceeds this many times the reference's spread
# the reference's variants whose discrepancy against it is its spread: (model, values set over the
# case's; "x2" / "/2": twice / half the case's value). Not exudyn-ge: on the reference's settings it
# is the less converged of the two (2-4 % in the moments' L2 at 4 elements, 0.4 % at 8).
SPREAD = ((None, {"discretization.elements_per_link": "x2", "exudyn.time_step": "/2"}),
          (None, {"exudyn.newton_relative_tolerance": 1e-7}))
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
                scenario = source.scenario(case)
            except ScenarioError as err:
                raise StudyError(f"options.studies: {name}: case {case.label}: {err}") from None
            if not inverse_residual_only(scenario):  # else no relative discrepancy to compare with
                cases.append((source.name, case.label, scenario))
    if study.options.get("robots"):
        cases += [("robots", label, scenario) for label, scenario in robots_of(study)]
    cases += speed_map(study)
    if not cases:
        raise StudyError("an estimate study needs options.studies, options.robots or options.map_robots: "
                         "the cases to run")
    return cases


def speed_map(study: Study) -> list[tuple[str, str, object]]:
    """("speed map", "<robot> <f> Hz", scenario) of every robot of `options.map_robots` at every
    trajectory frequency of `options.map_frequencies` (both or neither)."""
    from studies.architectures import robots_of

    robots, frequencies = study.options.get("map_robots"), study.options.get("map_frequencies")
    if bool(robots) != bool(frequencies):
        raise StudyError("options.map_robots and options.map_frequencies go together (the speed map's robots "
                         "and trajectory frequencies)")
    if not robots:
        return []
    cases = []
    for label, scenario in robots_of(replace(study, options={**study.options, "robots": robots})):
        for f in frequencies:
            try:
                cases.append(("speed map", f"{label} {f:g} Hz", scenario.with_values({"trajectory.frequency": f})))
            except ScenarioError as err:
                raise StudyError(f"options.map_robots: {label} at {f:g} Hz: {err}") from None
    return cases


def spread_scenario(scenario, values: dict):
    """The case's scenario with a spread variant's values set ("x2" / "/2": twice / half the case's value)."""
    current = scenario.to_dict()
    factor = {"x2": 2, "/2": 0.5}
    return scenario.with_values({k: factor[v] * current[k.split(".")[0]][k.split(".")[1]] if v in factor else v
                                 for k, v in values.items()})


def spread_tasks(study: Study, cases: list, first: int) -> list[tuple[int, Task]]:
    """(case, task) of every spread variant of every case's reference (`SPREAD`), numbered from
    `first` on (one runner case each: the runner keeps one record per case and model)."""
    out = []
    for i, (source, label, scenario) in enumerate(cases):
        for j, (model, values) in enumerate(SPREAD):
            model = model or study.reference
            try:
                variant = spread_scenario(scenario, values)
                check_input(model, variant)
            except ScenarioError:
                continue  # a variant the model refuses: the spread is the others'
            out.append((i, Task(first + i * len(SPREAD) + j, f"{source}: {label} (spread {j + 1})", model, variant,
                                case_content(variant.to_dict(), model, code_version(model)))))
    return out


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


def comparison_rows(source: str, label: str, model: str, measured: dict[str, float], estimate,
                    spread: dict[str, float] | None = None) -> list[dict]:
    """One row per channel and measure: measured, estimate, their ratio, the reference's spread
    (`SPREAD`; none given: 0), whether the reference resolves the measured discrepancy, whether
    the criterion applies there and holds."""
    rows = []
    for c in CHANNELS:
        for kind, table in (("peak", estimate.peak), ("l2", estimate.l2)):
            key = f"{kind}_{c}"
            m, e, s = measured[key], table[c], (spread or {}).get(key, 0.0)
            resolved = bool(np.isfinite(m) and m > RESOLVED_BY * s)
            applies = bool(np.isfinite(m) and m > APPLIES_ABOVE and resolved)
            ratio = e / m if np.isfinite(m) and m > 0 else float("nan")
            rows.append({"source": source, "case": label, "model": model, "channel": c, "measure": kind,
                         "measured": m, "estimate": e, "ratio": ratio, "spread": s, "resolved": resolved,
                         "applies": applies,
                         "holds": bool(RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1]) if applies else True})
    return rows


def reference_spread(reference, variants: list, rigid) -> dict[str, float]:
    """Per peak_<c> / l2_<c>: the largest discrepancy of a variant's response against the reference's."""
    spread: dict[str, float] = {}
    for variant in variants:
        for key, v in discrepancies(variant, reference, rigid).items():
            spread[key] = max(spread.get(key, 0.0), v if np.isfinite(v) else 0.0)
    return spread


def estimate_study(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                   cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    """Run every case in every model; write cases.csv, summary.md and estimate.png."""
    if study.reference is None or not set(KED_MODELS) & set(study.models):
        raise StudyError("an estimate study needs a reference and ked or ked2 among its models")
    cases = study_cases(study)
    tasks, invalid = tasks_of(study, cases)
    spreads = spread_tasks(study, cases, len(cases))
    records = run_tasks(tasks + [t for _, t in spreads], cache, jobs, scheduler, progress, desc=study.name) + invalid
    ok = {(r.case, r.model): r for r in records if r.status == "ok"}
    variants: dict[int, list] = {}
    for i, t in spreads:
        if (t.case, t.model) in ok:
            variants.setdefault(i, []).append(ok[(t.case, t.model)].response())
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
            response, rigid = ok[(i, m)].response(), simulate_rigid(scenario)
            measured = discrepancies(response, reference.response(), rigid)
            spread = reference_spread(reference.response(), variants.get(i, []), rigid)
            rows += comparison_rows(source, label, m, measured, response.estimate, spread)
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
    unresolved = table[~table.resolved & (table.measured > APPLIES_ABOVE)]
    md = (f"Criterion: wherever the measured discrepancy exceeds {100 * APPLIES_ABOVE:g} % and {RESOLVED_BY:g} "
          f"times the reference's spread, {low:g} <= estimate / measured <= {high:g}. The spread: the largest "
          f"discrepancy against the reference of its variants (refined: twice the elements per link and half its "
          f"step; a Newton relative tolerance of 1e-7), in that channel and measure; where it exceeds half the measured "
          f"discrepancy, the reference does not resolve that discrepancy to a factor 2 and the row is unresolved "
          f"({len(unresolved)} above {100 * APPLIES_ABOVE:g} %, listed below). It applies to {len(applies)} of "
          f"{len(table)} (case, model, channel, measure); it holds for {int(applies.holds.sum())}.\n\n")
    if not applies.empty:
        groups = applies.groupby(["source", "model"], sort=False)
        summary = groups.ratio.agg(["count", "min", "median", "max"]).reset_index()
        summary["outside"] = groups.holds.apply(lambda h: int((~h).sum())).to_numpy()
        md += markdown_table(summary, list(summary.columns)) + "\n\n"
    outside = applies[~applies.holds].copy()
    if not outside.empty:
        for c in ("measured", "estimate", "spread"):
            outside[c] = 100 * outside[c]
        md += ("Outside the range (per cent):\n\n"
               + markdown_table(outside, ["source", "case", "model", "channel", "measure", "measured", "estimate",
                                          "ratio", "spread"]) + "\n\n")
    if not unresolved.empty:
        unresolved = unresolved.copy()
        for c in ("measured", "estimate", "spread"):
            unresolved[c] = 100 * unresolved[c]
        md += ("Unresolved by the reference (its spread above half the measured discrepancy; per cent):\n\n"
               + markdown_table(unresolved, ["source", "case", "model", "channel", "measure", "measured",
                                             "estimate", "spread"]) + "\n\n")
    return md


def scatter(table: pd.DataFrame, reference: str, path: Path) -> None:
    """Estimate against measured, every row with both positive, log-log; the diagonal, the factor-3
    band and the half line drawn, the criterion's threshold shaded off, the rows the reference does
    not resolve as grey crosses."""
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
    unresolved = shown[~shown.resolved] if "resolved" in shown else shown.iloc[:0]
    if not unresolved.empty:
        ax.scatter(unresolved.measured, unresolved.estimate, s=18, marker="x", color="0.45", zorder=3,
                   label="unresolved by the reference")
        shown = shown[shown.resolved]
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
