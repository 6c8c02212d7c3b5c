"""`flex3rrr sweep STUDY.toml`: load a study, run its cases, write results/<study>/ and the index."""
from __future__ import annotations

from pathlib import Path

from studies.report import check_index, write_index, write_study
from studies.runner import DEFAULT_CACHE, Record, run_study
from studies.study import Study, load_study


def sweep(path: Path | Study, results: Path, jobs: int = 2, scheduler: str | None = None,
          cache: Path = DEFAULT_CACHE, retry_failed: bool = False, progress: bool = True) -> list[Record]:
    study = path if isinstance(path, Study) else load_study(path)
    check_index(results)  # before anything runs: a README.md there that is not the project's is refused
    if study.kind != "response":
        from studies.special import run_special

        return run_special(study, results, jobs=jobs, scheduler=scheduler, cache=cache, progress=progress)
    records = run_study(study, cache, jobs, scheduler, progress, retry_failed)
    write_study(study, records, results / study.name)
    write_index(results)
    return records
