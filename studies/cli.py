"""The command line `flex3rrr` (also `python -m studies`): run a scenario on a model.

    flex3rrr run SCENARIO.toml --model MODEL --out DIR [--joint-motion FILE.csv]  -> DIR/response.csv

Every input is checked before any simulation starts; on an error the command prints it, exits
non-zero and writes no file.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planar3rrr.joint_motion import read_joint_motion
from planar3rrr.scenario import ScenarioError, load_scenario
from studies.models import MODELS, run_model
from studies.runner import DEFAULT_CACHE
from studies.study import StudyError


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    joint_motion = read_joint_motion(args.joint_motion) if args.joint_motion else None
    if joint_motion is not None:
        joint_motion.evaluate(scenario.output_times())  # refuses a file that does not cover the run
    response = run_model(args.model, scenario, joint_motion)
    out = Path(args.out) / "response.csv"
    response.write_csv(out)
    print(f"wrote {out}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from studies.sweep import sweep

    records = sweep(Path(args.study), Path(args.out), jobs=args.jobs, scheduler=args.scheduler,
                    cache=Path(args.cache), retry_failed=args.retry_failed, progress=not args.quiet)
    failed = sum(r.status != "ok" for r in records)
    print(f"{len(records)} case(s), {failed} did not run; see {Path(args.out)}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from studies.paper import reproduce

    reproduce(Path(args.out), jobs=args.jobs)
    return 0


def _sweep_all(args: argparse.Namespace) -> int:
    """The paper reproduction, then every other standard study."""
    import time

    from studies.paper import reproduce
    from studies.study import load_study, standard_studies
    from studies.sweep import sweep

    start = time.perf_counter()
    reproduce(Path(args.out), jobs=args.jobs)
    for path in standard_studies():
        if load_study(path).name not in ("paper", "small_amplitude"):
            sweep(path, Path(args.out), jobs=args.jobs)
    print(f"all standard studies: {time.perf_counter() - start:.0f} s wall time")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flex3rrr", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario on one model and write DIR/response.csv")
    run.add_argument("scenario", help="scenario TOML file (an empty file is the paper case)")
    run.add_argument("--model", required=True, choices=list(MODELS))
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--joint-motion", help="CSV with columns t, theta1, theta2, theta3 (rad)")
    run.set_defaults(func=_run)
    sw = sub.add_parser("sweep", help="run a study (TOML) and write results/<study>/")
    sw.add_argument("study", help="study TOML file (see studies/definitions/)")
    sw.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler to run the cases on")
    sw.add_argument("--out", default="results", help="results folder (default: results)")
    sw.add_argument("--cache", default=str(DEFAULT_CACHE), help="case cache folder")
    sw.add_argument("--retry-failed", action="store_true", help="run again the cases that failed before")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=_sweep)
    rep = sub.add_parser("reproduce", help="the paper reproduction: write results/paper/")
    rep.add_argument("--out", default="results", help="results folder (default: results)")
    rep.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    rep.set_defaults(func=_reproduce)
    every = sub.add_parser("sweep-all", help="the paper reproduction and every standard study")
    every.add_argument("--out", default="results", help="results folder (default: results)")
    every.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    every.set_defaults(func=_sweep_all)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, StudyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
