"""Running the cases of a study: in local processes or on a Dask cluster, cached by content.

Each (case, model) is a task. Its cache entry `cache/<key>/` is named by a hash of what determines
the result: the scenario values the model reads, the model, and the source code of the packages it
runs (so an edit to a model invalidates its entries). An entry holds `response.csv` (the seven
channels the studies read, without the strain gauges) and `meta.json` (or `failure.json` with the
reason; a KED run's `estimate.csv` beside its response, its digest in meta.json too), each
written atomically: an interrupted sweep leaves only
complete entries, and a rerun only runs what is missing. A case that raises is recorded with its
reason and the sweep goes on.

Trust in the cache: `meta.json` carries the SHA-256 of `response.csv`, the model and the content
the key stands for (the scenario values the model reads, the code version, what is computed); an
entry whose files do not parse, whose digest does not match, or whose meta.json does not hash to
the entry's key or names another model is named on stderr and recomputed. A task carries its validated scenario (a pose
table's numbers included), so a worker never reads an input file again: what runs is what was
keyed. Only a failure of the case itself is cached (the model failed, `SolverError`, or raised on
these inputs); one caused by the environment (a missing file, memory, disk, an import, a signal:
`ENVIRONMENT_ERRORS`) is reported and tried again by the next run. An interrupt (Ctrl-C) is never a
result: it is not cached, it stops the sweep at once (the pool's workers are ended with SIGTERM,
which no task outcome survives, whatever a library turns it into) and a rerun resumes. Pool
workers are forked once per sweep with the model packages already imported (pandas and matplotlib
not: the parent loads them for its report in a thread while the workers run, `meanwhile`), limit
BLAS to one thread once, and end themselves when their parent dies; a Dask sweep asks each worker first
whether it can run the tasks (the package installed, the same code, the cache folder shared:
`studies.scheduler.check_workers`), warns when the cluster has no workers and fails after
`NO_WORKER_TIMEOUT` s without one.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import sys
import threading
import time
import traceback
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from planar_robot.discrepancy import ESTIMATE_FILE, read_estimate
from planar_robot.errors import InputError
from planar_robot.progress import note, relayed_warnings
from planar_robot.response import Response, read_response, write_atomic, write_table
from planar_robot.scenario import Scenario, ScenarioError
from studies import DEFAULT_CACHE  # noqa: F401 (re-exported: where the cache lives)
from studies.models import (
    FEEDFORWARD_READS, MODEL_IGNORES, MODEL_PACKAGES, check_input, feedforward_model, natural_frequencies, run_model,
)
from studies.scheduler import ClusterError  # noqa: F401 (re-exported: what a Dask run raises)
from studies.study import Study

if TYPE_CHECKING:  # pandas is loaded when a table is made: a sweep's workers are forked without it
    import pandas as pd

SOURCES = Path(__file__).resolve().parent.parent  # where the project's packages are (a checkout or site-packages)
CONNECT_TIMEOUT = 10.0    # s to reach a Dask scheduler
NO_WORKER_TIMEOUT = 60.0  # s a Dask sweep waits with no worker before it fails
PARENT_POLL = 0.5         # s between a pool worker's checks that its parent is alive


# Failures that say nothing about the case: never cached (a rerun tries the task again). An input
# error at this stage is one too: every input was validated when the sweep was planned.
ENVIRONMENT_ERRORS = (OSError, MemoryError, ImportError, SystemError, InputError)
_TERMINATING = {"now": False}  # set by a pool worker's SIGTERM handler: nothing it finishes is kept


@dataclass(frozen=True)
class Task:
    case: int
    label: str
    model: str
    scenario: Scenario          # validated (pickles to any worker, a pose table's numbers included)
    content: dict[str, Any]     # what the key stands for (`case_content`), written to meta.json
    action: str = "response"    # or "frequencies" (args: t, count)
    args: tuple = ()

    @cached_property
    def key(self) -> str:
        """The cache key: the hash of the content."""
        return content_key(self.content)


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
        """The cached response, with its estimate (`estimate.csv` beside it: a KED run's, docs/models.md)."""
        if not self.response_path:
            return None
        response = read_response(self.response_path)
        estimate = Path(self.response_path).with_name(ESTIMATE_FILE)
        return replace(response, estimate=read_estimate(estimate)) if estimate.exists() else response

    def table(self) -> pd.DataFrame | None:
        import pandas as pd

        return pd.read_csv(self.response_path) if self.response_path else None


def sources_digest(packages: list[str]) -> str:
    """Hash of the `.py` and `.pyx` sources of the packages (names of SOURCES' folders), in order."""
    h = hashlib.sha256()
    for package in packages:
        for f in sorted(p for p in (SOURCES / package).rglob("*") if p.suffix in (".py", ".pyx")):
            h.update(f.relative_to(SOURCES).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def code_version(model: str) -> str:
    """Hash of the source of the shared package and of the model's package."""
    return sources_digest(["planar_robot", *MODEL_PACKAGES[model]])


# The packages whose sources a Dask worker must share with the client: those the cache keys name
# (`code_version`) and the runner's own.
WORKER_PACKAGES = ("planar_robot", "ked_method", "reference_exudyn", "studies")


def worker_fingerprint(marker: str | None) -> dict:
    """What a Dask worker runs (`studies.scheduler.WORKER_PROBE` asks it): the package version, a
    digest of each package's sources, and whether it sees `marker`, a file the client wrote in
    the cache folder."""
    import flex3rrr

    return {"version": flex3rrr.__version__, "code": {p: sources_digest([p]) for p in WORKER_PACKAGES},
            "sees_cache": marker is None or os.path.exists(marker)}


def case_key(scenario_dict: dict[str, dict[str, Any]], model: str, version: str,
             action: str = "response", args: tuple = ()) -> str:
    """Content hash of a task: the scenario values this model reads, the model, the code, and what
    is computed (a response, or frequencies at an instant)."""
    return content_key(case_content(scenario_dict, model, version, action, args))


def content_key(content: dict[str, Any]) -> str:
    """The cache key of a task's content (`case_content`)."""
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:24]


def case_content(scenario_dict: dict[str, dict[str, Any]], model: str, version: str,
                 action: str = "response", args: tuple = ()) -> dict[str, Any]:
    """What a task's key stands for (written to its meta.json, which is checked against the key). A
    servo's computed feedforward ("ked2") adds the keys and the code it reads (`FEEDFORWARD_READS`)."""
    content = {s: dict(v) for s, v in scenario_dict.items()}
    feedforward = feedforward_model(scenario_dict)
    reads = FEEDFORWARD_READS.get(feedforward, [])
    for dotted in (d for d in MODEL_IGNORES[model] if d.partition(".")[0] not in reads):
        section, _, key = dotted.partition(".")
        if key:
            content.get(section, {}).pop(key, None)
        else:
            content.pop(section, None)
    extra = {"feedforward_code": code_version(feedforward)} if feedforward else {}
    return json.loads(json.dumps({"scenario": content, "model": model, "code": version, "action": action,
                                  "args": list(args), **extra}))


def frequency_table(frequencies: np.ndarray) -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame({"mode": np.arange(1, len(frequencies) + 1), "frequency_hz": frequencies})


def plan(study: Study) -> tuple[list[Task], list[Record]]:
    """Validate every case, for every model, before anything runs; an invalid (case, model) becomes
    a record with its reason."""
    versions = {m: code_version(m) for m in study.models}
    tasks, invalid = [], []
    for i, case in enumerate(study.cases):
        try:
            scenario = study.scenario(case)
        except ScenarioError as err:
            invalid += [Record(i, case.label, m, "", "invalid", str(err), 0.0, False, None) for m in study.models]
            continue
        values = scenario.to_dict()
        for m in study.models:
            try:
                check_input(m, scenario)
            except ScenarioError as err:
                invalid.append(Record(i, case.label, m, "", "invalid", str(err), 0.0, False, None))
                continue
            tasks.append(Task(i, case.label, m, scenario, case_content(values, m, versions[m])))
    return tasks, invalid


def _compute(task: Task) -> Response | pd.DataFrame:
    """The result of one task: a response, or a frequency table (its scenario was validated, its
    trajectory checked, when the task was made)."""
    if task.action == "frequencies":
        t, count = task.args
        return frequency_table(natural_frequencies(task.model, task.scenario, t, count))
    return run_model(task.model, task.scenario)


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def cached_record(task: Task, entry: Path, retry_failed: bool) -> Record | None:
    """The record of a verified cache entry, or None (missing, or damaged: named on stderr)."""
    done, failure, table = entry / "meta.json", entry / "failure.json", entry / "response.csv"
    try:
        if done.exists():
            meta = json.loads(done.read_text())
            if meta.get("digest") != file_digest(table):
                raise ValueError("response.csv does not match the digest in meta.json")
            if "estimate_digest" in meta and meta["estimate_digest"] != file_digest(entry / ESTIMATE_FILE):
                raise ValueError(f"{ESTIMATE_FILE} does not match the digest in meta.json")
            # the entry's name is the hash of what meta.json says it holds: a model or scenario
            # edited in it, or another task's meta.json, no longer hashes to it
            if meta.get("model") != task.model or content_key(meta.get("content")) != entry.name:
                raise ValueError("meta.json names another model or scenario than this task")
            return Record(task.case, task.label, task.model, task.key, "ok", "", float(meta["seconds"]),
                          True, str(table))
        if failure.exists() and not retry_failed:
            meta = json.loads(failure.read_text())
            return Record(task.case, task.label, task.model, task.key, "failed", str(meta["reason"]),
                          float(meta["seconds"]), True, None)
    except (OSError, ValueError, KeyError, TypeError) as err:  # truncated, garbage or missing file
        note(f"damaged cache entry {entry} ({task.label}, {task.model}): {err}; recomputing it")
        done.unlink(missing_ok=True)
        failure.unlink(missing_ok=True)
    return None


@contextmanager
def noting_interrupts():
    """Note a SIGINT that arrives while a task runs (Exudyn wraps the KeyboardInterrupt raised in its
    callbacks in its own error, which must still stop the sweep, not be cached as a failure)."""
    state = {"interrupted": False}
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def on_sigint(signum, frame):
        state["interrupted"] = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)


def wraps_interrupt(err: BaseException) -> bool:
    """True if err is, or was caused by, an interrupt (also when a library kept only its text)."""
    seen = 0
    while err is not None and seen < 20:
        if isinstance(err, KeyboardInterrupt) or "KeyboardInterrupt" in str(err):
            return True
        err, seen = err.__cause__ or err.__context__, seen + 1
    return False


@contextmanager
def one_blas_thread():
    """One BLAS thread while a task runs: parallel tasks on a small machine must not oversubscribe
    it (the libraries are looked up once per process, not per task)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    with _CONTROLLER.limit(limits=1):
        yield


_CONTROLLER = None


def run_task(task: Task, cache: str, retry_failed: bool = False) -> Record:
    """Run one task unless a verified cache entry exists (runs in a worker process)."""
    entry = Path(cache) / task.key
    done, failure = entry / "meta.json", entry / "failure.json"
    record = cached_record(task, entry, retry_failed)
    if record is not None:
        return record
    start = time.perf_counter()
    with noting_interrupts() as state:
        try:
            with one_blas_thread():
                result = _compute(task)
        except Exception as err:  # a failing case is recorded, the sweep goes on
            if _TERMINATING["now"]:  # ended by the parent, whatever the exception became on its way
                raise SystemExit(1) from None
            if state["interrupted"] or wraps_interrupt(err):
                raise KeyboardInterrupt(f"interrupted during {task.label}, {task.model}") from None
            seconds = time.perf_counter() - start
            reason = f"{type(err).__name__}: {err}"
            if isinstance(err, ENVIRONMENT_ERRORS):  # not the case's: reported, never cached
                return Record(task.case, task.label, task.model, task.key, "failed",
                              f"{reason} (caused by the environment, not cached: a rerun tries it again)",
                              seconds, False, None)
            write_atomic(failure, json.dumps({"reason": reason, "seconds": seconds,
                                              "traceback": traceback.format_exc()}, indent=1))
            return Record(task.case, task.label, task.model, task.key, "failed", reason, seconds, False, None)
    if _TERMINATING["now"]:
        raise SystemExit(1)
    seconds = time.perf_counter() - start
    table = entry / "response.csv"
    if isinstance(result, Response):
        # the response studies read the platform errors and moments only: the strain gauges (12 more
        # columns for a flexible model, 2.5x the text and its writing time) stay out of their cache;
        # a "gauged" task (the architectures study) keeps them
        (result if task.action == "gauged" else replace(result, gauges={})).write_csv(table)
    else:
        write_table(table, result)
    meta = {"model": task.model, "content": task.content, "seconds": seconds, "digest": file_digest(table)}
    estimate = entry / ESTIMATE_FILE
    if isinstance(result, Response) and result.estimate is not None:  # kept with its response, checked like it
        result.estimate.write_csv(estimate)
        meta["estimate_digest"] = file_digest(estimate)
    else:
        estimate.unlink(missing_ok=True)
    failure.unlink(missing_ok=True)
    write_atomic(done, json.dumps(meta, indent=1))
    return Record(task.case, task.label, task.model, task.key, "ok", "", seconds, False, str(table))


def _end_with_parent(parent: int) -> None:
    """Pool-worker initializer: ignore Ctrl-C (the parent ends the workers with SIGTERM) and exit as
    soon as the parent is gone (SIGKILL of a sweep must not leave idle workers behind)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def on_sigterm(signum, frame):
        # ended by the parent: unwind (atomic writes remove their temporary file), then exit; the
        # flag keeps whatever the exit turns into inside a library (SystemError) out of the cache
        _TERMINATING["now"] = True
        sys.exit(1)

    signal.signal(signal.SIGTERM, on_sigterm)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _pool_task(task: Task, cache: str, retry_failed: bool) -> tuple[Record, list[str]]:
    """run_task in a pool worker, with the warning lines it gave (for the parent to write above
    its progress bar); ended by the parent (SIGTERM -> SystemExit), it exits for good once the
    unwinding has removed any temporary file (the pool would otherwise catch the exit)."""
    try:
        with relayed_warnings() as lines:
            record = run_task(task, cache, retry_failed)
        return record, lines
    except SystemExit:
        os._exit(1)


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what has not started, end the workers running a task."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def _dask_client(scheduler: str):
    from distributed import Client

    from studies.scheduler import check_scheduler

    check_scheduler(scheduler, CONNECT_TIMEOUT)  # the Client's own handshake has no timeout
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"--scheduler {scheduler}: no Dask scheduler answers there within "
                         f"{CONNECT_TIMEOUT:g} s ({type(err).__name__}: {err})") from None


@contextmanager
def _quiet_reconnects():
    """Without the Client's own log of its failed reconnections (a traceback on stderr) while it
    runs a sweep: a lost scheduler is reported once, as a ClusterError."""
    import logging

    logger = logging.getLogger("distributed.client")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def dask_map(scheduler: str, function, arguments: list[tuple], bar=None, shared: Path | None = None) -> list:
    """function(*a) for every a of `arguments` on the Dask cluster at `scheduler` (the address of a
    running `dask scheduler`), the results in the order of `arguments`; `bar` (a progress bar) is
    advanced as each finishes. An unreachable scheduler is an InputError; each worker is asked
    whether it can run the tasks as it joins (`studies.scheduler.check_workers`: the package, the
    same code, the folder `shared` visible) and a ClusterError names the first that cannot; a
    cluster without workers is warned about, and a ClusterError after NO_WORKER_TIMEOUT s. The
    mechanism of `--scheduler`, shared by the sweeps, the optimisation and `simulate_many`."""
    from distributed import wait

    from studies.scheduler import NEEDS, check_workers

    results: dict[Any, Any] = {}
    with _quiet_reconnects(), _dask_client(scheduler) as client:  # quiet until the client is closed
        checked: set[str] = set()
        here = worker_fingerprint(None)

        def check_new_workers() -> int:
            """Ask the workers that joined since the last call; how many the cluster has."""
            workers = set(client.scheduler_info().get("workers", {}))
            check_workers(client, sorted(workers - checked), scheduler, here, shared)
            checked.update(workers)
            return len(workers)

        check_new_workers()  # before any task is sent: a worker without the package dies on its first
        futures = [client.submit(function, *a, pure=False) for a in arguments]
        order = {f.key: k for k, f in enumerate(futures)}
        pending = set(futures)
        alone_since = None
        try:
            while pending:
                try:
                    finished, pending = wait(list(pending), timeout=min(2.0, NO_WORKER_TIMEOUT),
                                             return_when="FIRST_COMPLETED")
                except TimeoutError:  # nothing finished in this interval
                    finished = set()
                for f in finished:
                    results[order[f.key]] = f.result()
                    if bar is not None:
                        bar.update()
                if check_new_workers() > 0:
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                    note(f"the Dask cluster at {scheduler} has no workers; waiting up to "
                         f"{NO_WORKER_TIMEOUT:g} s for one")
                elif time.monotonic() - alone_since > NO_WORKER_TIMEOUT:
                    left = (f"; {len(checked)} worker(s) joined and left (one that cannot import the package "
                            f"ends on its first task: {NEEDS}; see the workers' logs)") if checked else ""
                    raise ClusterError(f"the Dask cluster at {scheduler} had no workers for "
                                       f"{NO_WORKER_TIMEOUT:g} s; {len(pending)} task(s) not run{left}")
        except (CancelledError, OSError) as err:  # the futures cancelled, a comm closed: the scheduler is gone
            reason = "its tasks were cancelled" if isinstance(err, CancelledError) else f"{type(err).__name__}: {err}"
            raise ClusterError(f"the Dask scheduler at {scheduler} was lost during the run ({reason}); "
                               f"{len(arguments) - len(results)} of {len(arguments)} task(s) not received: those "
                               "that finished are kept (a sweep's in its cache: a rerun resumes from them)") from None
        except BaseException:
            client.cancel(list(pending))
            raise
    return [results[k] for k in range(len(arguments))]


def _run_on_dask(tasks: list[Task], cache: Path, scheduler: str, retry_failed: bool, bar) -> list[Record]:
    """Every task on the cluster (`dask_map`)."""
    return dask_map(scheduler, run_task, [(t, str(cache), retry_failed) for t in tasks], bar, shared=cache)


def preload(models) -> None:
    """Import the packages of the models (names) before a pool's workers are forked: each worker
    starts with them loaded."""
    import importlib

    for package in sorted({p for m in models for p in MODEL_PACKAGES.get(m, [])}):
        importlib.import_module(package)


def run_tasks(tasks: list[Task], cache: Path, jobs: int = 2, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False, desc: str = "cases",
              meanwhile: Callable[[], None] | None = None) -> list[Record]:
    """Run the tasks in parallel: local processes (default) or the Dask cluster at `scheduler`.
    meanwhile: work of this process's own that does not need the results (`studies.report_prep`),
    run in a thread while the workers run the tasks, finished when this returns (once the tasks
    have run, with one job)."""
    from planar_robot.progress import progress_bar

    cache = Path(cache).expanduser().resolve()  # workers elsewhere must find the same folder
    cache.mkdir(parents=True, exist_ok=True)
    everything, tasks = tasks, list({t.key: t for t in tasks}.values())  # cases a model cannot tell apart run once
    bar = progress_bar(total=len(tasks), desc=desc, enabled=progress, unit="case")
    records: list[Record] = []
    helper = None
    if scheduler is not None:
        helper = _started(meanwhile)
        records = _run_on_dask(tasks, cache, scheduler, retry_failed, bar)
    elif jobs <= 1:
        for t in tasks:
            records.append(run_task(t, str(cache), retry_failed))
            bar.update()
        if meanwhile is not None:
            meanwhile()
    else:
        preload({t.model for t in tasks})  # the workers are forked with the model packages loaded: start-up paid once
        pool = ProcessPoolExecutor(max_workers=jobs, initializer=_end_with_parent, initargs=(os.getpid(),))
        try:
            futures = [pool.submit(_pool_task, t, str(cache), retry_failed) for t in tasks]
            # only now: the pool forks all its workers at the first submit, and a fork while another
            # thread imports could leave a worker with an import lock nobody will release
            helper = _started(meanwhile)
            for f in as_completed(futures):
                record, lines = f.result()
                for line in lines:
                    note(line)
                records.append(record)
                bar.update()
        except BaseException:
            _end_workers(pool)
            raise
        pool.shutdown()
    if helper is not None:
        helper.join()
    bar.close()
    by_key = {r.key: r for r in records}
    records = [still_there(replace(by_key[t.key], case=t.case, label=t.label)) for t in everything]
    return sorted(records, key=lambda r: (r.case, r.model))


def _started(work: Callable[[], None] | None) -> threading.Thread | None:
    """`work` running in a daemon thread (an interrupt of the sweep does not wait for it)."""
    if work is None:
        return None
    thread = threading.Thread(target=work, daemon=True, name="meanwhile")
    thread.start()
    return thread


def still_there(record: Record) -> Record:
    """The record, or a failure saying so when its cache entry was removed while the sweep ran (the
    report reads every response from the cache: the sweep goes on without it)."""
    if record.response_path is None or Path(record.response_path).is_file():
        return record
    return replace(record, status="failed", response_path=None,
                   reason="its cache entry was removed while the sweep ran (not cached: a rerun computes it again)")


def run_study(study: Study, cache: Path = DEFAULT_CACHE, jobs: int = 2, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False,
              meanwhile: Callable[[], None] | None = None) -> list[Record]:
    """Plan, validate and run every case of a response study; returns one record per (case, model)
    (`meanwhile`: as `run_tasks`)."""
    tasks, invalid = plan(study)
    records = run_tasks(tasks, cache, jobs, scheduler, progress, retry_failed, desc=study.name, meanwhile=meanwhile)
    return sorted(records + invalid, key=lambda r: (r.case, r.model))
