"""Benchmark: parallel efficiency of the study runner, a sweep of 8 KED cases on 2 local worker
processes against 1 (same run, fresh caches). Efficiency = T1 / (2 T2)."""
import tempfile
import time
from pathlib import Path

from studies.runner import run_study
from studies.study import study_from_dict

STUDY = study_from_dict({
    "name": "bench", "models": ["ked"],
    "sweep": {"grid": {"trajectory.frequency": [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]}},
})


def timed(jobs: int) -> float:
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        records = run_study(STUDY, Path(cache), jobs=jobs, progress=False)
        elapsed = time.perf_counter() - start
    bad = [r.reason for r in records if r.status != "ok"]
    if bad:
        raise SystemExit(f"cases failed: {bad}")
    return elapsed


def main() -> None:
    timed(1)  # warm-up: imports, file caches
    t1, t2 = timed(1), timed(2)
    print(f"8 KED cases: 1 worker {t1:.2f} s, 2 workers {t2:.2f} s, speed-up {t1 / t2:.2f}, "
          f"parallel efficiency {100 * t1 / (2 * t2):.0f} %")


if __name__ == "__main__":
    main()
