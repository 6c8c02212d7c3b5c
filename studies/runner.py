"""Running the cases of a study: in local processes or on a Dask cluster, cached by content.

Each (case, model) is a task. Its cache entry `cache/<key>/` is named by a hash of what determines
the result: the scenario values the model reads, the model, and the source code of the packages it
runs (so an edit to a model invalidates its entries). An entry holds `response.csv` and `meta.json`
(or `failure.json` with the reason), each written atomically: an interrupted sweep leaves only
complete entries, and a rerun only runs what is missing. A case that raises is recorded with its
reason and the sweep goes on.
"""
from __future__ import annotations

import hashlib
import json
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from planar3rrr.response import read_response, write_atomic, write_table
from planar3rrr.scenario import ScenarioError, scenario_from_dict
from studies.models import MODEL_IGNORES, MODEL_PACKAGES, natural_frequencies, run_model
from studies.study import Study

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CACHE = ROOT / "cache"


@dataclass(frozen=True)
class Task:
    case: int
    label: str
    model: str
    raw: dict[str, dict[str, Any]]  # the scenario as a raw mapping (pickles to any worker)
    key: str
    action: str = "response"  # or "frequencies" (args: t, count)
    args: tuple = ()


@dataclass(frozen=True)
class Record:
    """The outcome of one task."""

    case: int
    label: str
    model: str
    key: str
    status: str  # "ok", "failed" or "invalid"
    reason: str
    seconds: float
    cached: bool
    response_path: str | None

    def response(self):
        return read_response(self.response_path) if self.response_path else None

    def table(self) -> pd.DataFrame | None:
        return pd.read_csv(self.response_path) if self.response_path else None


def code_version(model: str) -> str:
    """Hash of the source of the shared package and of the model's package."""
    h = hashlib.sha256()
    for package in ["planar3rrr", *MODEL_PACKAGES[model]]:
        for f in sorted((ROOT / package).rglob("*.py")):
            h.update(f.relative_to(ROOT).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def case_key(scenario_dict: dict[str, dict[str, Any]], model: str, version: str,
             action: str = "response", args: tuple = ()) -> str:
    """Content hash of a task: the scenario values this model reads, the model, the code, and what
    is computed (a response, or frequencies at an instant)."""
    content = {s: dict(v) for s, v in scenario_dict.items()}
    for dotted in MODEL_IGNORES[model]:
        section, _, key = dotted.partition(".")
        if key:
            content.get(section, {}).pop(key, None)
        else:
            content.pop(section, None)
    blob = json.dumps({"scenario": content, "model": model, "code": version, "action": action,
                       "args": list(args)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def frequency_table(frequencies: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame({"mode": np.arange(1, len(frequencies) + 1), "frequency_hz": frequencies})


def plan(study: Study) -> tuple[list[Task], list[Record]]:
    """Validate every case before anything runs; an invalid case becomes a record with its reason."""
    versions = {m: code_version(m) for m in study.models}
    tasks, invalid = [], []
    for i, case in enumerate(study.cases):
        raw = study.raw(case)
        try:
            scenario = scenario_from_dict(raw)
        except ScenarioError as err:
            invalid += [Record(i, case.label, m, "", "invalid", str(err), 0.0, False, None) for m in study.models]
            continue
        for m in study.models:
            tasks.append(Task(i, case.label, m, raw, case_key(scenario.to_dict(), m, versions[m])))
    return tasks, invalid


def _compute(task: Task) -> pd.DataFrame:
    """The result table of one task."""
    scenario = scenario_from_dict(task.raw)
    if task.action == "frequencies":
        t, count = task.args
        return frequency_table(natural_frequencies(task.model, scenario, t, count))
    return run_model(task.model, scenario).to_frame()


def run_task(task: Task, cache: str, retry_failed: bool = False) -> Record:
    """Run one task unless its cache entry exists (runs in a worker process)."""
    entry = Path(cache) / task.key
    done, failure = entry / "meta.json", entry / "failure.json"
    if done.exists():
        meta = json.loads(done.read_text())
        return Record(task.case, task.label, task.model, task.key, "ok", "", meta["seconds"], True,
                      str(entry / "response.csv"))
    if failure.exists() and not retry_failed:
        meta = json.loads(failure.read_text())
        return Record(task.case, task.label, task.model, task.key, "failed", meta["reason"],
                      meta["seconds"], True, None)
    start = time.perf_counter()
    try:
        # one BLAS thread per task: parallel tasks on a small machine must not oversubscribe it
        with threadpool_limits(limits=1):
            result = _compute(task)
    except Exception as err:  # a failing case is recorded, the sweep goes on
        seconds = time.perf_counter() - start
        reason = f"{type(err).__name__}: {err}"
        write_atomic(failure, json.dumps({"reason": reason, "seconds": seconds,
                                          "traceback": traceback.format_exc()}, indent=1))
        return Record(task.case, task.label, task.model, task.key, "failed", reason, seconds, False, None)
    seconds = time.perf_counter() - start
    write_table(entry / "response.csv", result)
    failure.unlink(missing_ok=True)
    write_atomic(done, json.dumps({"model": task.model, "scenario": task.raw, "seconds": seconds}, indent=1))
    return Record(task.case, task.label, task.model, task.key, "ok", "", seconds, False,
                  str(entry / "response.csv"))


def run_tasks(tasks: list[Task], cache: Path, jobs: int = 2, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False, desc: str = "cases") -> list[Record]:
    """Run the tasks in parallel: local processes (default) or the Dask cluster at `scheduler`."""
    from tqdm import tqdm

    cache.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(tasks), desc=desc, file=sys.stderr, disable=not progress, unit="case")
    records: list[Record] = []
    if scheduler is not None:
        from distributed import Client, as_completed as dask_completed

        with Client(scheduler) as client:
            futures = [client.submit(run_task, t, str(cache), retry_failed, pure=False) for t in tasks]
            for f in dask_completed(futures):
                records.append(f.result())
                bar.update()
    elif jobs <= 1:
        for t in tasks:
            records.append(run_task(t, str(cache), retry_failed))
            bar.update()
    else:
        if any(t.model.startswith("ked") for t in tasks):  # compile KED's kernel once, not per worker
            from ked_method.kernel import warm_up

            warm_up()
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(run_task, t, str(cache), retry_failed) for t in tasks]
            for f in as_completed(futures):
                records.append(f.result())
                bar.update()
    bar.close()
    return sorted(records, key=lambda r: (r.case, r.model))


def run_study(study: Study, cache: Path = DEFAULT_CACHE, jobs: int = 2, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False) -> list[Record]:
    """Plan, validate and run every case of a response study; returns one record per (case, model)."""
    tasks, invalid = plan(study)
    records = run_tasks(tasks, cache, jobs, scheduler, progress, retry_failed, desc=study.name)
    return sorted(records + invalid, key=lambda r: (r.case, r.model))
