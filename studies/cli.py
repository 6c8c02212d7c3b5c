"""The command line `flex3rrr` (also `python -m studies`): run a scenario on a model.

    flex3rrr run SCENARIO.toml --model MODEL --out DIR [--joint-motion FILE.csv]  -> DIR/response.csv

Every input is checked before any simulation starts; on an error the command prints it, exits
non-zero and writes no file. Exit codes: 0 ok, 1 model failure (naming the time reached), 2 input
error (naming the file, key, option or instant), 3 non-convergence of `inverse`, 130 interrupted.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from planar3rrr.errors import InputError
from planar3rrr.joint_motion import read_joint_motion
from planar3rrr.scenario import load_scenario
from studies.models import MODELS, check_input, run_model
from studies.runner import DEFAULT_CACHE


def out_folder(path: str, option: str = "--out") -> Path:
    """The output folder, resolved; refused (InputError) if it names an existing file or cannot be
    created, before any simulation."""
    out = Path(path).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {path}: is an existing file, not a folder")
    for parent in [out, *out.parents]:
        if parent.exists():
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError(f"{option} {path}: {parent} is not writable")
            break
    return out


def positive(option: str, value: float, allow_zero: bool = False) -> None:
    """Refuse (InputError) a non-finite or non-positive option value, naming the option."""
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{option} {value!r}: must be a finite {'non-negative' if allow_zero else 'positive'} number")


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    check_input(args.model, scenario)
    out = out_folder(args.out) / "response.csv"
    joint_motion = read_joint_motion(args.joint_motion) if args.joint_motion else None
    if joint_motion is not None:
        joint_motion.evaluate(scenario.output_times())  # refuses a file that does not cover the run
    response = run_model(args.model, scenario, joint_motion)
    response.write_csv(out)
    print(f"wrote {out}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from studies.sweep import sweep

    positive("--jobs", args.jobs)
    records = sweep(Path(args.study), out_folder(args.out), jobs=args.jobs, scheduler=args.scheduler,
                    cache=out_folder(args.cache, "--cache"), retry_failed=args.retry_failed,
                    progress=not args.quiet)
    failed = sum(r.status != "ok" for r in records)
    print(f"{len(records)} case(s), {failed} did not run; see {Path(args.out)}")
    return 0


def _frequencies(args: argparse.Namespace) -> int:
    from studies.models import natural_frequencies

    positive("--count", args.count)
    scenario = load_scenario(args.scenario)
    if not 0.0 <= args.time <= scenario.trajectory.duration:
        raise InputError(f"--time {args.time} s lies outside the trajectory (0 .. {scenario.trajectory.duration} s)")
    check_input(args.model, scenario)
    frequencies = natural_frequencies(args.model, scenario, args.time, args.count)
    print(f"natural frequencies (Hz) of {args.model}, motors locked at the pose of t = {args.time} s:")
    for k, f in enumerate(frequencies, 1):
        print(f"{k:3d}  {f:12.4f}")
    return 0


def _inverse(args: argparse.Namespace) -> int:
    from studies.inverse import run_inverse

    positive("--tolerance", args.tolerance)
    positive("--max-iterations", args.max_iterations)
    positive("--cutoff-ratio", args.cutoff_ratio)
    scenario = load_scenario(args.scenario)
    check_input("ked", scenario)
    out = out_folder(args.out)
    result = run_inverse(scenario, out, tolerance=args.tolerance, max_iterations=args.max_iterations,
                         cutoff_ratio=args.cutoff_ratio)
    last = result.history[-1]
    print(f"modified driving force method: {result.status} after {len(result.history) - 1} correction(s); "
          f"predicted peak errors dx {last.max_dx:.3e} m, dy {last.max_dy:.3e} m, dphi {last.max_dphi:.3e} rad "
          f"(driving force method: {result.history[0].max_dx:.3e}, {result.history[0].max_dy:.3e}, "
          f"{result.history[0].max_dphi:.3e})")
    if not result.converged:
        print(f"error: the iteration {result.status}; history in {out / 'history.csv'}", file=sys.stderr)
        return 3
    print(f"wrote {out / 'joint_motion.csv'}, {out / 'moments.csv'}, {out / 'history.csv'}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from studies.paper import reproduce

    positive("--jobs", args.jobs)
    reproduce(out_folder(args.out), jobs=args.jobs, cache=out_folder(args.cache, "--cache"))
    return 0


def _sweep_all(args: argparse.Namespace) -> int:
    """The paper reproduction, then every other standard study."""
    import time

    from studies.paper import reproduce
    from studies.study import load_study, standard_studies
    from studies.sweep import sweep

    positive("--jobs", args.jobs)
    out, cache = out_folder(args.out), out_folder(args.cache, "--cache")
    start = time.perf_counter()
    reproduce(out, jobs=args.jobs, cache=cache)
    for path in standard_studies():
        if load_study(path).name not in ("paper", "small_amplitude"):
            sweep(path, out, jobs=args.jobs, cache=cache)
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
    fr = sub.add_parser("frequencies", help="natural frequencies with the motors locked at a pose")
    fr.add_argument("scenario", help="scenario TOML file")
    fr.add_argument("--model", default="exudyn-ancf", choices=["ked", "exudyn-ancf", "exudyn-ge"])
    fr.add_argument("--time", type=float, default=0.0, help="instant of the pose along the trajectory (s)")
    fr.add_argument("--count", type=int, default=6, help="how many (default 6)")
    fr.set_defaults(func=_frequencies)
    inv = sub.add_parser("inverse", help="modified driving force method: corrected joint motion -> DIR/")
    inv.add_argument("scenario", help="scenario TOML file")
    inv.add_argument("--out", required=True, help="output folder")
    inv.add_argument("--tolerance", type=float, default=0.01,
                     help="stop when the corrected error is below this fraction of the first (default 0.01)")
    inv.add_argument("--max-iterations", type=int, default=12, help="iteration limit (default 12)")
    inv.add_argument("--cutoff-ratio", type=float, default=0.6,
                     help="low-pass cutoff of the correction / first natural frequency (default 0.6)")
    inv.set_defaults(func=_inverse)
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
    rep.add_argument("--cache", default=str(DEFAULT_CACHE), help="case cache folder")
    rep.set_defaults(func=_reproduce)
    every = sub.add_parser("sweep-all", help="the paper reproduction and every standard study")
    every.add_argument("--out", default="results", help="results folder (default: results)")
    every.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    every.add_argument("--cache", default=str(DEFAULT_CACHE), help="case cache folder")
    every.set_defaults(func=_sweep_all)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 ok, 1 model failure, 2 input error, 3 non-convergence (inverse), 130 interrupted."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: nothing of the unfinished work was kept; a rerun resumes from the cache",
              file=sys.stderr)
        return 130
    except (RuntimeError, ValueError, ArithmeticError, MemoryError) as err:  # a model failed (SolverError, ...)
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # a file could not be written (disk full, permissions): named by the OS
        print(f"error: {err}", file=sys.stderr)
        return 2
