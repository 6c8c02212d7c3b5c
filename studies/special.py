"""Studies that are not a sweep of responses: natural frequencies along the trajectory, the
architectures, the inverse dynamics (modified driving force method) and design optimisation."""
from __future__ import annotations

import io
from pathlib import Path

import pandas as pd

from planar_robot.result_files import resolved_table, write_result, write_result_table
from studies.models import NO_MODES, check_flexible
from studies.report import markdown_table, pyplot, save_figure, write_index
from studies.runner import DEFAULT_CACHE, Record, Task, case_content, code_version, run_tasks
from studies.study import Study, StudyError


# The relative differences of the frequencies (per cent) on the page: each frequency is resolved to
# its 6 significant digits (Exudyn's eigenvalues move by 2e-7 of themselves between OpenBLAS kernels).
DIFFERENCE_RESOLUTION = 1e-4


def frequencies_study(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                      cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    """First natural frequencies (motors locked) at the poses of options.times, per model."""
    times = [float(t) for t in study.options.get("times", [0.0])]
    count = int(study.options.get("count", 6))
    scenario = study.scenario(study.cases[0])
    check_flexible(scenario, f"{study.name}: {NO_MODES}")  # before any task
    if max(times) > scenario.trajectory.duration or min(times) < 0:
        raise StudyError(f"options.times must lie in [0, {scenario.trajectory.duration}] s")
    versions = {m: code_version(m) for m in study.models}
    content = scenario.to_dict()
    tasks = []
    for i, t in enumerate(times):
        for m in study.models:
            tasks.append(Task(i, f"t={t:g}", m, scenario, case_content(content, m, versions[m], "frequencies",
                                                                           (t, count)), "frequencies", (t, count)))
    records = run_tasks(tasks, cache, jobs, scheduler, progress, desc=study.name)
    rows = []
    for r in records:
        row = {"t": times[r.case], "model": r.model, "status": r.status, "reason": r.reason}
        if r.status == "ok":
            row.update({f"f{k + 1}": f for k, f in enumerate(r.table()["frequency_hz"])})
        rows.append(row)
    raw = pd.DataFrame(rows)
    table = resolved_table(raw)
    out = results / study.name
    write_result_table(out / "cases.csv", table)
    modes = [c for c in table.columns if c.startswith("f") and c[1:].isdigit()]
    md = io.StringIO()
    md.write(f"# {study.title}\n\n{study.description}\n\nFrequencies in Hz, the first {count} modes.\n\n")
    md.write(markdown_table(table, ["t", "model", "status", *modes, "reason"]) + "\n\n")
    if study.reference and len(study.models) > 1 and not table.empty:
        ok = raw[raw.status == "ok"].set_index(["t", "model"])  # the differences from the unrounded frequencies
        diff = []
        for t in times:
            for m in study.models:
                if m != study.reference and (t, m) in ok.index and (t, study.reference) in ok.index:
                    a, b = ok.loc[(t, m), modes].to_numpy(float), ok.loc[(t, study.reference), modes].to_numpy(float)
                    diff.append({"t": t, "model": m, **{c: 100 * (x - y) / y for c, x, y in zip(modes, a, b)}})
        if diff:
            frame = pd.DataFrame(diff)
            md.write(f"Relative difference against `{study.reference}` (per cent):\n\n"
                     + markdown_table(frame, list(frame.columns)) + "\n\n")
    if not table[table.status == "ok"].empty:
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(7.5, 4))
        for (m, part), style in zip(table[table.status == "ok"].groupby("model"), ["o-", "s--", "^:"]):
            for k, c in enumerate(modes[:4]):
                ax.plot(part["t"], part[c], style, color=f"C{k}", label=f"{m} mode {k + 1}")
        ax.set_xlabel("time t of the pose along the trajectory (s)")
        ax.set_ylabel("natural frequency (Hz)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        save_figure(fig, out / "frequencies.png")
        md.write("![frequencies.png](frequencies.png)\n\n")
    md.write(mode_shape_section(study, scenario, times[0], count, out))
    md.write("Full table: [cases.csv](cases.csv).\n")
    write_result(out / "summary.md", md.getvalue(), resolutions={c: DIFFERENCE_RESOLUTION for c in modes})
    write_index(results)
    return records


def mode_shape_section(study: Study, scenario, t: float, count: int, out: Path) -> str:
    """mode_<k>.png: the mode shapes of the study's models at the pose of time t, overlaid;
    returns the Markdown that shows them."""
    from studies.models import MODE_SHAPES, mode_shapes
    from studies.pictures import mode_figures

    modes = {m: mode_shapes(m, scenario, t, count) for m in study.models if m in MODE_SHAPES}
    if not modes:
        return ""
    files = mode_figures(modes, out)
    return (f"Mode shapes at the pose of t = {t:g} s ({', '.join(modes)} overlaid; "
            "`flex3rrr modes` draws them for any scenario):\n\n" + "".join(f"![{f}]({f})\n" for f in files) + "\n")


def run_special(study: Study, results: Path, jobs: int = 2, scheduler: str | None = None,
                cache: Path = DEFAULT_CACHE, progress: bool = True) -> list[Record]:
    if study.kind == "frequencies":
        return frequencies_study(study, results, jobs, scheduler, cache, progress)
    if study.kind == "architectures":
        from studies.architectures import architectures_study

        return architectures_study(study, results, jobs, scheduler, cache, progress)
    if study.kind == "estimate":
        from studies.estimate_study import estimate_study

        return estimate_study(study, results, jobs, scheduler, cache, progress)
    if study.kind == "optimize":
        from studies.optimize import optimize_study

        try:
            optimize_study(study, results / study.name, cache, jobs, scheduler, progress)
        finally:  # the page of a failed optimisation (its best point) is written and listed too
            if (results / study.name / "summary.md").exists():
                write_index(results)
        return []
    if study.kind == "inverse":
        from studies.inverse import inverse_study

        return inverse_study(study, results, jobs, scheduler, cache, progress)
    raise StudyError(f"no runner for study kind '{study.kind}'")
