"""`flex3rrr sweep STUDY.toml`: load a study, run its cases, write results/<study>/ (with what made
them: `studies.provenance`) and the index."""
from __future__ import annotations

from pathlib import Path

from planar_robot.errors import NotConverged
from studies.provenance import write_study_provenance
from studies.report import check_index, write_index, write_study
from studies.report_prep import Preparation
from studies.runner import DEFAULT_CACHE, Record, run_study
from studies.study import Study, load_study


def sweep(path: Path | Study, results: Path, jobs: int = 2, scheduler: str | None = None,
          cache: Path = DEFAULT_CACHE, retry_failed: bool = False, progress: bool = True) -> list[Record]:
    study = path if isinstance(path, Study) else load_study(path)
    check_index(results)  # before anything runs: a README.md there that is not the project's is refused
    if study.kind == "optimize":  # optimize_study writes what made its results, as `flex3rrr optimize` does
        from studies.special import run_special

        return run_special(study, results, jobs=jobs, scheduler=scheduler, cache=cache, progress=progress)
    try:
        if study.kind != "response":
            from studies.special import run_special

            records = run_special(study, results, jobs=jobs, scheduler=scheduler, cache=cache, progress=progress)
        else:
            prepared = Preparation(study)  # the report's rigid responses and matplotlib, while the cases run
            records = run_study(study, cache, jobs, scheduler, progress, retry_failed, meanwhile=prepared.run)
            write_study(study, records, results / study.name, rigid=prepared.rigid)
            write_index(results)
    except NotConverged:  # what it found was written: so is what made it
        write_study_provenance(study, results / study.name)
        raise
    write_study_provenance(study, results / study.name)
    return records
