"""Benchmark: the committed design optimisation (studies/definitions/18_lightest_links.toml: the
optimum and its Pareto points) end to end from an empty cache, with ked2 in the loop as committed
and with exudyn-ancf in the loop instead (the other one verifying), alternated; the wall time of
each, the designs evaluated, and their ratio in one run."""
import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from studies.optimize import optimize
from studies.study import DEFINITIONS, load_study


def one_run(study, jobs: int) -> tuple[float, int, dict]:
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        outcome, _ = optimize(study, cache=Path(cache), jobs=jobs, progress=False)
        return time.perf_counter() - start, outcome.evaluations, outcome.optimum.values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="alternated pairs (default 1)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    fast = load_study(DEFINITIONS / "18_lightest_links.toml")
    slow = replace(fast, models=list(reversed(fast.models)))  # exudyn-ancf in the loop, ked2 verifying
    runs = {m: [] for m in (fast.models[0], slow.models[0])}
    for _ in range(args.repeat):
        for study in (fast, slow):
            runs[study.models[0]].append(one_run(study, args.jobs))
    for model, found in runs.items():
        best = min(found)
        print(f"{model} in the loop: {best[1]} designs, {best[0]:.1f} s wall time (best of {len(found)}), "
              f"{best[0] / best[1] * 1e3:.0f} ms per design; optimum "
              + ", ".join(f"{k} = {v:.6g}" for k, v in best[2].items()))
    a, b = (min(found)[0] for found in runs.values())
    print(f"ratio exudyn-ancf / ked2 in the loop: {b / a:.2f}x (jobs = {args.jobs})")


if __name__ == "__main__":
    main()
