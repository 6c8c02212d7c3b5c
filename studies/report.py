"""Tables, plots and Markdown pages of a study, and the report page results/README.md.

Per study, in results/<study>/: `cases.csv` (one row per case and model: swept values, status and
reason, peak errors, discrepancies against the reference), `summary.md` (the discrepancy table),
and PNG plots: nothing that depends on the run, at the precision of the committed results, and a
rerun that agrees with a file keeps its bytes (`planar_robot.result_files`). The run times go to
`timings.csv` beside them (git-ignored). Every file is written atomically.
"""
from __future__ import annotations

import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planar_robot.dynamics import simulate_rigid
from planar_robot.errors import InputError
from planar_robot.response import ERRORS, MOMENTS, Response, naming_file, write_table
from planar_robot.result_files import resolved_table, write_picture, write_result, write_result_table
from planar_robot.units import channel_label, channel_unit, displayed, key_label, with_unit
from planar_robot.trajectory import rest_windows
from studies.metrics import amplitudes, discrepancies, residual_discrepancies, residual_vibration, servo_amplitudes
from studies.models import FLEXIBLE_MODELS
from studies.report_prep import pyplot, rigid_responses  # pyplot: re-exported, the figures' one way to it
from studies.runner import Record
from studies.servo_report import SERVO_FIGURE, inverse_residual_only, servo_columns, servo_figure
from studies.study import Study

if TYPE_CHECKING:  # pandas is loaded when a table is made (a sweep's workers are forked without it)
    import pandas as pd

TIMINGS = "timings.csv"  # per study, git-ignored
CHANNEL_UNITS = {c: channel_unit(c) for c in ERRORS + MOMENTS}  # SI units of the table's channels
# Each model's line in every plot that overlays models: a dash pattern and width of its own, the
# first drawn widest, so that a curve lying on another still shows at its edges.
MODEL_STYLES = {"ked": ("-", 2.2), "ked2": ("-", 1.4), "exudyn-ancf": ("--", 1.8), "exudyn-ge": (":", 1.6),
                "exudyn-rigid": ("-.", 1.6), "rigid": ((0, (1, 3)), 1.2)}
HIDDEN = 5e-3  # within this fraction of its panel's span of a later curve, a curve lies under it (about a pixel)


def case_table(study: Study, records: list[Record], rigid: dict[int, Response] | None = None) -> pd.DataFrame:
    """One row per (case, model) with the metrics, at the precision of the committed results
    (`planar_robot.result_files`); discrepancies against `study.reference`. rigid: the rigid
    responses of cases already computed (`studies.report_prep`), by case index."""
    responses: dict[tuple[int, str], Response] = {
        (r.case, r.model): r.response() for r in records if r.status == "ok"}
    scenarios = {i: study.scenario(study.cases[i]) for i in sorted({r.case for r in records if r.status == "ok"})}
    rigid = {**rigid_responses({i: s for i, s in scenarios.items() if i not in (rigid or {})}), **(rigid or {})}
    rows = []
    for r in records:
        case = study.cases[r.case]
        row: dict[str, Any] = {"case": r.label, **case.values, "model": r.model, "status": r.status,
                               "reason": r.reason}
        if r.status == "ok":
            scenario = scenarios[r.case]
            windows = rest_windows(scenario.trajectory)
            row.update(amplitudes(responses[(r.case, r.model)], rigid[r.case]))
            row.update({**servo_columns(scenario), **servo_amplitudes(responses[(r.case, r.model)])})
            row.update(residual_vibration(responses[(r.case, r.model)], windows))
            ref = responses.get((r.case, study.reference)) if study.reference else None
            if (ref is not None and r.model != study.reference and r.model in FLEXIBLE_MODELS
                    and not inverse_residual_only(scenario)):
                row.update(discrepancies(responses[(r.case, r.model)], ref, rigid[r.case]))
                row.update(residual_discrepancies(residual_vibration(responses[(r.case, r.model)], windows),
                                                  residual_vibration(ref, windows)))
            if not inverse_residual_only(scenario):  # after the measured ones; none where they are left out
                row.update(estimate_columns(responses[(r.case, r.model)]))
        rows.append(row)
    import pandas as pd

    return resolved_table(pd.DataFrame(rows))


def estimate_columns(response: Response) -> dict[str, float]:
    """est_peak_<c> and est_l2_<c> (fractions) of a KED run's estimate (docs/models.md), for the
    channels cases.csv compares (dx, dy, dphi, tau1..3); none for the other models."""
    if response.estimate is None:
        return {}
    compared = set(CHANNEL_UNITS)
    return {k: v for k, v in response.estimate.columns().items() if k.split("_", 2)[2] in compared}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if np.isnan(v):
            return ""
        return f"{v:.4g}"
    return str(v)


def markdown_table(frame: pd.DataFrame, columns: list[str]) -> str:
    cols = [c for c in columns if c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in frame[cols].iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]) for c in cols) + " |")
    return "\n".join(lines)


def percent(frame: pd.DataFrame) -> pd.DataFrame:
    """Discrepancy columns in per cent, for reading."""
    out = frame.copy()
    for c in out.columns:
        if c.startswith(("peak_", "l2_", "est_peak_", "est_l2_")):
            out[c] = 100.0 * out[c]
    return out


def save_figure(fig, path: Path) -> None:
    """Save a matplotlib figure atomically (temporary file, then rename), keeping the picture
    there if it shows the same (`write_picture`)."""
    plt = pyplot()
    tmp = None
    try:
        with naming_file(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
            os.close(fd)
            # no Software key: the PNG's bytes then depend on the picture alone (reproducible results)
            fig.savefig(tmp, dpi=110, bbox_inches="tight", metadata={"Software": None})
            write_picture(tmp, path)
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        plt.close(fig)


@contextmanager
def all_or_nothing(out: Path) -> Iterator[Path]:
    """A staging folder inside `out` for files that belong together (a table and its figures):
    what the block writes there is moved into `out` when the block completes, and removed with
    the folder when it raises, so `out` gets all of them or none."""
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out, prefix=".staging."))
    try:
        yield stage
        for f in sorted(stage.iterdir()):
            os.replace(f, out / f.name)
    except OSError as err:  # named as the file it was to become, not its staged copy
        if err.filename is None or Path(err.filename).parent != stage:
            raise
        raise OSError(err.errno, err.strerror, str(out / Path(err.filename).name)) from err
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def sweep_plots(study: Study, table: pd.DataFrame, out: Path) -> list[str]:
    """Peak errors and discrepancies against the swept parameter (one line per model)."""
    plt = pyplot()
    x = study.x or (study.parameters[0] if len(study.parameters) == 1 else None)
    ok = table[table.status == "ok"]
    if x is None or x not in ok.columns or ok.empty:
        return []
    files = []
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, c in zip(axes, ERRORS):
        for model, part in ok.groupby("model"):
            ax.plot(part[x], part[f"max_{c}"], "o-", label=model)
        ax.set_xlabel(key_label(x))
        ax.set_ylabel(with_unit(f"max |{c}|", CHANNEL_UNITS[c]))
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{study.title}: peak platform errors")
    save_figure(fig, out / "peak_errors.png")
    files.append("peak_errors.png")
    if "peak_dx" in ok.columns:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
        for ax, metric in zip(axes, ["peak", "l2"]):
            compared = ok[(ok.model != study.reference) & ok.model.isin(FLEXIBLE_MODELS)]
            for model, part in compared.groupby("model"):
                for c, style in zip(ERRORS, ["o-", "s--", "^:"]):
                    ax.plot(part[x], 100 * part[f"{metric}_{c}"], style, label=f"{model} {c}")
            ax.set_xlabel(key_label(x))
            ax.set_ylabel(f"{metric} discrepancy vs {study.reference} (%)")
            ax.set_yscale("log")
            ax.grid(True, alpha=0.3, which="both")
        axes[0].axhline(10, color="k", lw=0.8)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{study.title}: discrepancy against {study.reference}")
        save_figure(fig, out / "discrepancy.png")
        files.append("discrepancy.png")
    return files


def summary_columns(study: Study, table: pd.DataFrame) -> list[str]:
    metric_cols = [f"{m}_{c}" for c in ERRORS for m in ("peak", "l2")] + ["peak_tau1", "l2_tau1"]
    if study.reference:  # a KED run's estimate of its discrepancy beside the measured one
        metric_cols = [x for m in metric_cols for x in (m, f"est_{m}")]
    residual_cols = [f"{p}residual_{c}" for p in ("", "peak_") for c in ERRORS]
    parameters = [p for p in study.parameters if p not in LONG_PARAMETERS]
    servo_cols = ["max_position", "max_e_1", "max_drive_tau1"]  # a servo run's (`servo_amplitudes`); else absent
    return ["case", *parameters, "model", "status", "max_dx", "max_dy", "max_dphi", *servo_cols[:1],
            "max_tau1", *servo_cols[1:], *metric_cols, *residual_cols, "reason"]


# Swept values too long for a table cell (they stay in cases.csv).
LONG_PARAMETERS = {"trajectory.waypoints", "trajectory.file"}


def history_names(labels: list[str]) -> list[str]:
    """The figure file of each case label: errors_<label>.png with every character that is not a
    letter or digit written '_'; labels that would share a file (also on a case-insensitive file
    system: "h-3", "h_3", "H 3") each get the first 8 hex digits of their label's SHA-256 added."""
    import hashlib

    plain = ["errors_" + "".join(ch if ch.isalnum() else "_" for ch in label) for label in labels]
    counts: dict[str, int] = {}
    for name in plain:
        counts[name.casefold()] = counts.get(name.casefold(), 0) + 1
    return [f"{name}_{hashlib.sha256(label.encode()).hexdigest()[:8]}.png" if counts[name.casefold()] > 1
            else f"{name}.png" for name, label in zip(plain, labels)]


def history_plots(study: Study, records: list[Record], out: Path) -> list[str]:
    """Per case: the platform errors against time of every model, the rest windows shaded."""
    plt = pyplot()
    files = []
    names = history_names([case.label for case in study.cases])
    for i, case in enumerate(study.cases):
        done = {r.model: r.response() for r in records if r.case == i and r.status == "ok"}
        if not done:
            continue
        windows = rest_windows(study.scenario(case).trajectory)
        fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
        hidden = hidden_under({m: [r.channel(c) for c in ERRORS] for m, r in done.items()})
        for ax, c in zip(axes, ERRORS):
            for t0, t1 in windows:
                ax.axvspan(t0, t1, color="0.9")
            for k, (model, response) in enumerate(done.items()):
                style, width = MODEL_STYLES.get(model, ("-", 1.1))
                label = model + (f" (under {hidden[model]})" if model in hidden else "")
                ax.plot(response.t, displayed(CHANNEL_UNITS[c])[0] * response.channel(c), linestyle=style, lw=width,
                        color=f"C{k}", label=label)
            ax.set_ylabel(channel_label(c))
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"{case.label}: platform errors (shaded: at rest after a stop)")
        axes[-1].set_xlabel(channel_label("t"))
        name = names[i]
        save_figure(fig, out / name)
        files.append(name)
    return files


def hidden_under(curves: dict[str, list[np.ndarray]]) -> dict[str, str]:
    """The curves a plot draws over one another (per model, one array per panel, drawn in this
    order): model -> the later-drawn model whose curve covers it in every panel (within HIDDEN of
    the panel's span), so that its legend can say so."""
    names = list(curves)
    spans = [max(float(np.ptp(np.concatenate([curves[m][k] for m in names]))), 1e-300)
             for k in range(len(curves[names[0]]))] if names else []
    out = {}
    for i, below in enumerate(names):
        for above in reversed(names[i + 1:]):
            if all(len(a) == len(b) and float(np.max(np.abs(a - b), initial=0.0)) <= HIDDEN * span
                   for a, b, span in zip(curves[below], curves[above], spans)):
                out[below] = above
                break
    return out


CONVERGED = 1e-3  # a case is converged when every channel is within this of the finest case


def refinement_groups(study: Study) -> dict[tuple, list[int]]:
    """The study's cases grouped by their values other than the discretization's and Exudyn's
    (what a refinement changes), in study order: the last case of a group is its finest."""
    groups: dict[tuple, list[int]] = {}
    for i, case in enumerate(study.cases):
        fixed = tuple(sorted((k, repr(v)) for k, v in case.values.items()
                             if not k.startswith(("discretization.", "exudyn."))))
        groups.setdefault(fixed, []).append(i)
    return groups


# The resolution (per cent) of a discrepancy between two runs of one model: between OPENBLAS_CORETYPE
# Prescott and the default kernels the discrepancy of ked's 8 elements against its 16 moved from
# 9.571e-08 % to 9.08e-08 % (round-off of 1e-11 of the reference's peak, through the Richardson
# extrapolation); 1e-6 % is above that and far below the convergence criterion CONVERGED.
SELF_CONVERGENCE_RESOLUTION = 1e-6


def self_convergence(study: Study, records: list[Record]) -> str:
    """Markdown table: each case of each model against that model's finest case of the same
    refinement group (`refinement_groups`), every channel (the moments by their oscillating part),
    and the worst of them; a case the model does not tell apart from the finest (same cache entry)
    is left out."""
    channels = [f"{kind}_{c}" for c in ("dx", "dy", "dphi", "tau1", "tau2", "tau3") for kind in ("peak", "l2")]
    rows = []
    for model in study.models:
        for cases in refinement_groups(study).values():
            ok = [r for r in records if r.model == model and r.status == "ok" and r.case in cases]
            if len(ok) < 2:
                continue
            finest = ok[-1].response()
            rigid = simulate_rigid(study.scenario(study.cases[ok[-1].case]))
            for r in ok[:-1]:
                if r.key == ok[-1].key:
                    continue
                d = discrepancies(r.response(), finest, rigid)
                rows.append({"model": model, "case": r.label, "against": ok[-1].label,
                             **{k: d[k] for k in channels}, "worst": max(d[k] for k in channels)})
    if not rows:
        return ""
    import pandas as pd

    frame = pd.DataFrame(rows)
    frame["converged"] = np.where(frame["worst"] < CONVERGED, "yes", "no")
    frame = percent(frame)
    frame["worst"] = 100.0 * frame["worst"]
    numbers = [c for c in frame.columns if c in channels or c == "worst"]
    frame[numbers] = np.round(frame[numbers] / SELF_CONVERGENCE_RESOLUTION) * SELF_CONVERGENCE_RESOLUTION
    return (f"Self-convergence: each case against the same model's finest case (per cent; the moments "
            f"tau_i by their oscillating part tau_i - tau_i,rigid; worst: the largest of the channels; "
            f"converged: worst below {100 * CONVERGED:g} %).\n\n"
            + markdown_table(frame, list(frame.columns)) + "\n\n")


def write_study(study: Study, records: list[Record], out: Path, extra_md: str = "",
                figures: list[str] | None = None, table: pd.DataFrame | None = None,
                rigid: dict[int, Response] | None = None) -> pd.DataFrame:
    """Write cases.csv, summary.md and the plots of a study to `out` (`table`: its case table,
    if already computed; `rigid`: the rigid responses of its cases computed so far, `case_table`)."""
    table = case_table(study, records, rigid) if table is None else table
    if study.options.get("self_convergence"):
        extra_md = self_convergence(study, records) + extra_md
    write_result_table(out / "cases.csv", table)
    write_timings(records, out)
    figures = list(figures or []) + sweep_plots(study, table, out)
    if (servo := servo_figure(table, study.title)) is not None:
        save_figure(servo, out / SERVO_FIGURE)
        figures.append(SERVO_FIGURE)
    if study.options.get("histories"):
        figures += history_plots(study, records, out)
    failed = table[table.status != "ok"]
    md = io.StringIO()
    md.write(f"# {study.title}\n\n{study.description}\n\n")
    md.write(f"Models: {', '.join(study.models)}; discrepancies against `{study.reference}` "
             "(peak: | max|c_K| - max|c_R| | / max|c_R|; l2: ||c_K - c_R|| / ||c_R||; in per cent; "
             "tau1: the oscillating part tau1 - tau1_rigid; est_*: a KED run's estimate of that discrepancy from "
             "its own perturbation series, docs/models.md). max_* in m, rad, N m."
             + (" residual_*: peak error after the stops (within the rest windows), peak_residual_*: its "
                "discrepancy." if any(c.startswith("residual_") for c in table.columns) else "") + "\n\n")
    md.write(extra_md)
    md.write(markdown_table(percent(table), summary_columns(study, table)) + "\n\n")
    if not failed.empty:
        md.write(f"{len(failed)} case(s) did not run; the reasons are in the table and in cases.csv.\n\n")
    for f in figures:
        md.write(f"![{f}]({f})\n\n")
    md.write("Full table: [cases.csv](cases.csv).\n")
    self_resolution = {c: SELF_CONVERGENCE_RESOLUTION for c in table.columns if c.startswith(("peak_", "l2_"))}
    write_result(out / "summary.md", md.getvalue(), resolutions=self_resolution | {"worst": SELF_CONVERGENCE_RESOLUTION})
    return table


def write_timings(records: list[Record], out: Path) -> None:
    """timings.csv: the run time of each task (machine-dependent, so kept out of the committed
    tables and git-ignored; cached: it came from the cache, with the time of its first run)."""
    import pandas as pd

    write_table(out / TIMINGS, pd.DataFrame([{"case": r.label, "model": r.model, "status": r.status,
                                              "seconds": r.seconds, "cached": r.cached} for r in records]))


def headline(cases: Path, model: str = "ked") -> str:
    """The largest peak discrepancy of `model` per channel over a study's cases, with the case."""
    if not cases.exists():
        return ""
    import pandas as pd

    table = pd.read_csv(cases)
    rows = table[(table.model == model) & (table.status == "ok")]
    parts = []
    for c in ERRORS:
        column = f"peak_{c}"
        if column in rows.columns and rows[column].notna().any():
            worst = rows.loc[rows[column].idxmax()]
            parts.append(f"{c} {100 * worst[column]:.2g} % ({worst['case']})")
    not_run = int((table.status != "ok").sum())
    return "; ".join(parts) + (f"; {not_run} case(s) did not run" if not_run else "")


# The report page results/README.md is the project's own: its first line is INDEX_MARKER. A sweep
# replaces a README.md in its --out folder only if it is absent or the project's (INDEX_MARKER
# first, or the page as written before the marker, LEGACY_INDEX_START); any other README.md is the
# user's, and the sweep refuses before it runs anything (`check_index`).
INDEX_MARKER = "<!-- written by flex3rrr (studies.report.write_index): rewritten by every sweep into this folder -->"
LEGACY_INDEX_START = "# Results\n\nRegenerated by `make reproduce` (the paper study) and `make studies`"


def file_start(path: Path, size: int) -> str | None:
    """The first `size` bytes of a regular file as text (a byte-order mark dropped), or None for a
    missing file, a symlink or anything else: how a command tells a file it wrote (its marker
    first) from a user's before it replaces it."""
    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return None
    with open(path, "rb") as f:
        start = f.read(3 + size)
    return start.decode("utf-8", "replace").lstrip("\ufeff")


def check_index(results: Path) -> None:
    """Refuse (InputError) a results folder whose README.md the project did not write: the sweep
    would replace it. Called before anything runs, and again just before the page is written."""
    page = Path(results) / "README.md"
    if not page.exists() and not page.is_symlink():
        return
    start = file_start(page, max(len(INDEX_MARKER.encode()), len(LEGACY_INDEX_START.encode())))
    if start is not None and (start.startswith(INDEX_MARKER) or start.startswith(LEGACY_INDEX_START)):
        return
    raise InputError(f"--out {results}: {page} exists and was not written by flex3rrr (its first line is not "
                     f"the report page's marker); the sweep would replace it with the report page: move it, "
                     f"or choose another --out")


def write_index(results: Path) -> None:
    """results/README.md: the report page linking every study's summary, with the largest
    discrepancy of each KED model (ked, ked2) in each. Refuses to replace a README.md the project
    did not write (`check_index`)."""
    from studies.study import standard_studies, load_study

    check_index(results)
    md = io.StringIO()
    md.write(INDEX_MARKER + "\n# Results\n\nRegenerated by `make reproduce` (the paper study) and `make studies` "
             "(every standard study); never edited by hand. Each study's page has its table and plots.\n\n")
    if (results / "paper" / "robot.png").exists():
        md.write("![The robot of the paper case](paper/robot.png)\n\n")
    if (results / "paper" / "robot.gif").exists():
        md.write("The paper case, KED and the Exudyn reference overlaid, the deformation magnified "
                 "(`paper/robot.gif`; tip deflections of the links: [paper/deflection.png](paper/deflection.png)):"
                 "\n\n![The deformed robot along the paper case](paper/robot.gif)\n\n")
    modes = sorted((results / "frequencies").glob("mode_*.png"), key=lambda p: int(p.stem.split("_")[-1]))
    if modes:
        md.write("Mode shapes of the locked robot: "
                 + ", ".join(f"[{p.stem.replace('_', ' ')}](frequencies/{p.name})" for p in modes) + ".\n\n")
    md.write("Assumptions: those of docs/models.md (vertex angles 250/130/10 deg, branches +1/-1/+1, the "
             "ramped circle, lumped masses 0.04 kg per link end, Rayleigh beta 9e-4 s, no gravity).\n\n")
    md.write("| study | page | against the reference, largest peak discrepancy (case): `ked` (the paper's) | "
             "`ked2` (second order) |\n|---|---|---|---|\n")
    studies = [load_study(p) for p in standard_studies()]
    for study in studies:
        page = results / study.name / "summary.md"
        if page.exists():
            cells = [headline(results / study.name / "cases.csv", m) if study.kind == "response" else ""
                     for m in ("ked", "ked2")]
            md.write(f"| {study.title} | [{study.name}/summary.md]({study.name}/summary.md) | "
                     f"{cells[0]} | {cells[1]} |\n")
    standard = {study.name for study in studies}
    for extra in sorted(results.iterdir()):
        page = next((extra / f for f in ("summary.md", "README.md") if (extra / f).exists()), None)
        if extra.is_dir() and extra.name not in standard and page is not None:
            title = next((line for line in page.read_text().splitlines() if line != INDEX_MARKER), "").lstrip("# ")
            md.write(f"| {title} | [{extra.name}/{page.name}]({extra.name}/{page.name}) | | |\n")
    write_result(results / "README.md", md.getvalue())
