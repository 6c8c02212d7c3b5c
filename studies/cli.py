"""The command line `flex3rrr` (also `python -m studies`): run a scenario on a model.

    flex3rrr run SCENARIO.toml --model MODEL --out DIR [--joint-motion FILE.csv]  -> DIR/response.csv
    flex3rrr animate SCENARIO.toml --model MODEL [--model MODEL2] --out robot.gif  -> the deformed robot
    flex3rrr modes SCENARIO.toml --model ked|exudyn-ancf --out DIR  -> frequencies and mode shapes
    flex3rrr picture SCENARIO.toml --out robot.png [--time T]  -> the rigid robot at one instant
    flex3rrr optimize STUDY.toml --out DIR [--jobs N] [--scheduler ADDR]  -> a design optimum, verified

Every input is checked before any simulation starts; on an error the command prints it, exits
non-zero and writes no file. Beside its results a command writes what made them (scenario.toml,
the resolved scenario, and provenance.toml: `studies.provenance`); `flex3rrr --version` prints the
versions that go there. Exit codes: 0 ok, 1 model failure (naming the time reached), 2 input
error (naming the file, key, option or instant), 3 non-convergence of `inverse` or `optimize` (or an
optimum the verification refutes; the best point is written), 4 a `sweep` none of
whose cases ran (every one failed or was invalid), 130 interrupted (143 for SIGTERM while `animate`
writes its file).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planar_robot.errors import InputError, NotConverged
from planar_robot.scenario import load_scenario
from studies import commands
from studies.commands import OptionError, out_folder, positive  # noqa: F401 (OptionError: the CLI's, re-exported)
from studies.models import MODE_SHAPES, MODELS, check_input, run_model
from studies import DEFAULT_CACHE
from studies.provenance import PROVENANCE_FILE, SCENARIO_FILE, check_targets, version_line, write_run_provenance


CACHE_HELP = "case cache folder (default: cache, in the working directory)"
NOTHING_RAN = 4  # exit code of a sweep none of whose cases ran
NOT_CONVERGED = 3  # exit code of an inverse or an optimisation that did not converge
# Every exit code of every command, as the command-line reference of the documentation lists them.
EXIT_CODES = {
    0: "ok",
    1: "a model failure (naming the time reached) or a failure of the environment (a full disk, a quota, "
       "memory, a missing build, a Dask cluster that cannot run the tasks): not the input; nothing partial "
       "is kept, and a rerun tries again",
    2: "an input error, naming the file, key, option or instant; nothing is written",
    NOT_CONVERGED: "`inverse` or `optimize` did not converge, or the verification refutes the optimum "
                   "(what was found is written)",
    NOTHING_RAN: "a `sweep` none of whose cases ran (every one failed or was invalid; its table and the "
                 "reasons are written; a sweep with some cases run exits 0 and records the others)",
    130: "interrupted (Ctrl-C): nothing of the unfinished work is kept; a rerun resumes from the cache",
    143: "SIGTERM while `animate` writes its file",
}


def _progress() -> bool:
    """Progress bars only where someone watches (a terminal; a notebook calling `main`)."""
    from planar_robot.progress import interactive

    return interactive()


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    check_input(args.model, scenario)
    folder = out_folder(args.out)
    check_targets(folder, args.scenario, args.joint_motion)
    joint_motion = commands.as_joint_motion(args.joint_motion, scenario)  # refuses a file that does not cover the run
    response = run_model(args.model, scenario, joint_motion, progress=_progress())
    response.write_csv(folder / "response.csv")
    write_run_provenance(folder, "run", scenario, {"model": args.model}, args.joint_motion)
    print(f"wrote {folder / 'response.csv'} (what made it: {folder / SCENARIO_FILE}, {folder / PROVENANCE_FILE})")
    write_estimate(response, folder, args.model)
    return 0


def write_estimate(response, folder: Path, model: str) -> None:
    """A KED run's estimate.csv beside its response.csv (docs/models.md; another model's run
    removes one an earlier run left there), and a warning on stderr when an estimate exceeds 2 %."""
    from ked_method.series_regime import regime_warning
    from planar_robot.discrepancy import ESTIMATE_FILE, WARN_ABOVE

    path = folder / ESTIMATE_FILE
    if response.estimate is None:
        path.unlink(missing_ok=True)
        return
    response.estimate.write_csv(path)
    print(f"wrote {path}")
    above = response.estimate.above(WARN_ABOVE)
    if above:
        listed = ", ".join(f"{c} {m} {100 * v:.2g} %" for c, m, v in above[:6]) + (", ..." if len(above) > 6 else "")
        print(f"warning: {model} estimates its own discrepancy against the nonlinear reference above "
              f"{100 * WARN_ABOVE:g} % ({listed}; every channel in {path}): a higher-order model or the "
              f"reference may be needed", file=sys.stderr)
    regime = regime_warning(response.estimate, 2 if model == "ked2" else 1)
    if regime:
        print(f"warning: {model}'s estimate is outside the regime where it was validated: {regime}", file=sys.stderr)


def _sweep(args: argparse.Namespace) -> int:
    from studies.sweep import sweep

    positive("--jobs", args.jobs)
    records = sweep(Path(args.study), out_folder(args.out), jobs=args.jobs, scheduler=args.scheduler,
                    cache=out_folder(args.cache, "--cache"), retry_failed=args.retry_failed,
                    progress=not args.quiet)
    if not records:  # an optimize study: its own lines said what it did
        return 0
    failed = sum(r.status != "ok" for r in records)
    print(f"{len(records)} case(s), {failed} did not run; see {Path(args.out)}")
    if records and failed == len(records):
        print(f"error: no case of {args.study} ran (every one failed or was invalid: the reasons are in the "
              "study's cases.csv)", file=sys.stderr)
        return NOTHING_RAN
    return 0


def _held(scenario: str) -> str:
    """How the actuators hold the robot in its modes: locked, or by their servos (docs/howto/servo.md)."""
    return "held by their servos" if commands.as_scenario(scenario).drive.servo else "locked"


def _frequencies(args: argparse.Namespace) -> int:
    frequencies = commands.frequencies(args.scenario, model=args.model, time=args.time, count=args.count)
    print(f"natural frequencies (Hz) of {args.model}, actuators (motors, sliders) {_held(args.scenario)} at the pose of t = {args.time} s:")
    for k, f in enumerate(frequencies, 1):
        print(f"{k:3d}  {f:12.4f}")
    return 0


def _animate(args: argparse.Namespace) -> int:
    from studies.pictures import frame_count

    scenario = load_scenario(args.scenario)
    size = commands.parse_size(args.size) if args.size else None
    out = commands.animate(scenario, args.model, args.out, scale=args.scale, fps=args.fps,
                           frame_step=args.frame_step, joint_motion=args.joint_motion, size=size,
                           progress=_progress())
    frames = frame_count(scenario, args.frame_step)
    print(f"wrote {out} ({frames} frames, deformation x {args.scale:g})")
    return 0


def _picture(args: argparse.Namespace) -> int:
    out = commands.picture(args.scenario, args.out, time=args.time, joint_motion=args.joint_motion)
    print(f"wrote {out}")
    return 0


def _modes(args: argparse.Namespace) -> int:
    written = commands.modes(args.scenario, args.out, model=args.model, time=args.time, count=args.count)
    print(f"natural frequencies (Hz) of {args.model}, actuators (motors, sliders) {_held(args.scenario)} at the pose of t = {args.time} s:")
    for k, (f, figure) in enumerate(zip(written.frequencies, written.figures), 1):
        print(f"{k:3d}  {f:12.4f}  {figure}")
    print(f"wrote {written.table}")
    return 0


def _inverse(args: argparse.Namespace) -> int:
    settings = {k: getattr(args, k) for k in ("model", "tolerance", "max_iterations", "cutoff_ratio", "spacing",
                                               "max_correction", "time_step")}
    result = commands.inverse(args.scenario, args.out, method=args.method, **settings)
    out = Path(args.out).expanduser().resolve()
    first, last = result.history[0], result.history[-1]
    s = result.smoothness
    units = ["m" if p else "rad" for p in load_scenario(args.scenario).robot.prismatic]  # theta_i (RRR) or s_i (PRR)
    per_leg = lambda x, u="": ", ".join(f"{v:.3e} {unit}{u}" for v, unit in zip(x, units))  # noqa: E731
    print(f"{result.method} method with {result.model}: {result.status} after {len(result.history) - 1} step(s), "
          f"{last.model_runs} model runs, {last.wall_time:.1f} s; predicted peak errors dx {last.max_dx:.3e} m, "
          f"dy {last.max_dy:.3e} m, dphi {last.max_dphi:.3e} rad (driving force method: {first.max_dx:.3e}, "
          f"{first.max_dy:.3e}, {first.max_dphi:.3e}); peak joint corrections {per_leg(s.peak_correction)} "
          f"(bounds {per_leg(s.bound)}), their peak accelerations {per_leg(s.peak_correction_acceleration, '/s^2')}")
    if not result.converged:
        print(f"error: {result.reason}; history in {out / 'history.csv'}", file=sys.stderr)
        return NOT_CONVERGED
    print(f"wrote {out / 'joint_motion.csv'}, {out / 'moments.csv'}, {out / 'history.csv'}, {out / 'inverse.json'}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from studies.paper import reproduce

    positive("--jobs", args.jobs)
    reproduce(out_folder(args.out), jobs=args.jobs, cache=out_folder(args.cache, "--cache"))
    return 0


def _optimize(args: argparse.Namespace) -> int:
    from studies.optimize import optimize_study
    from studies.study import load_study

    positive("--jobs", args.jobs)
    optimize_study(load_study(args.study), out_folder(args.out), out_folder(args.cache, "--cache"), args.jobs, args.scheduler,
                   progress=not args.quiet)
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
    failed = []
    for path in standard_studies():
        if load_study(path).name not in ("paper", "small_amplitude"):
            try:
                sweep(path, out, jobs=args.jobs, cache=cache)
            except NotConverged as err:  # written with its best point; the other studies go on
                print(f"error: {err}", file=sys.stderr)
                failed.append(path.name)
    print(f"all standard studies: {time.perf_counter() - start:.0f} s wall time")
    if failed:
        print(f"error: {', '.join(failed)} did not converge", file=sys.stderr)
        return NOT_CONVERGED
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flex3rrr", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=version_line(),
                        help="the versions of flex3rrr, exudyn and numpy")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario on one model and write DIR/response.csv (and what made it: "
                                     "DIR/scenario.toml, DIR/provenance.toml)")
    run.add_argument("scenario", help="scenario TOML file (an empty file is the paper case)")
    run.add_argument("--model", required=True, choices=list(MODELS))
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--joint-motion", help="CSV with columns t and theta_i (rad) / s_i (m) per leg "
                                            "(t, theta1, theta2, theta3 for three RRR legs)")
    run.set_defaults(func=_run)
    fr = sub.add_parser("frequencies", help="natural frequencies with the actuators locked at a pose")
    fr.add_argument("scenario", help="scenario TOML file")
    fr.add_argument("--model", default="exudyn-ancf", choices=["ked", "ked2", "exudyn-ancf", "exudyn-ge"])
    fr.add_argument("--time", type=float, default=0.0, help="instant of the pose along the trajectory (s)")
    fr.add_argument("--count", type=int, default=6, help="how many (default 6)")
    fr.set_defaults(func=_frequencies)
    an = sub.add_parser("animate", help="animation of the deformed robot (GIF; MP4 if ffmpeg is installed)")
    an.add_argument("scenario", help="scenario TOML file")
    an.add_argument("--model", required=True, action="append", choices=list(MODELS),
                    help="model to draw; give it twice to overlay two models")
    an.add_argument("--out", required=True, help="output file, .gif (or .mp4 with ffmpeg)")
    an.add_argument("--scale", type=float, default=20.0, help="magnification of the deformation (default 20)")
    an.add_argument("--fps", type=float, default=25.0, help="frames per second of the file (default 25)")
    an.add_argument("--frame-step", type=float, default=0.02,
                    help="simulated time between frames, a multiple of the output step (default 0.02 s)")
    an.add_argument("--joint-motion", help="CSV with columns t and theta_i (rad) / s_i (m) per leg "
                                           "(t, theta1, theta2, theta3 for three RRR legs)")
    an.add_argument("--size", help="WIDTHxHEIGHT of the frames in pixels (default 384x396; the drawing "
                                   "scales with the width)")
    an.set_defaults(func=_animate)
    pic = sub.add_parser("picture", help="the rigid robot at one instant (bases or rails, links, platform, "
                                         "trajectory, dimensions) -> PNG")
    pic.add_argument("scenario", help="scenario TOML file")
    pic.add_argument("--out", required=True, help="output file (.png)")
    pic.add_argument("--time", type=float, default=0.0, help="instant of the pose along the trajectory (s)")
    pic.add_argument("--joint-motion", help="CSV with columns t and theta_i / s_i per leg")
    pic.set_defaults(func=_picture)
    mo = sub.add_parser("modes", help="natural frequencies and a figure of each mode shape, actuators locked")
    mo.add_argument("scenario", help="scenario TOML file")
    mo.add_argument("--model", default="exudyn-ancf", choices=list(MODE_SHAPES))
    mo.add_argument("--time", type=float, default=0.0, help="instant of the pose along the trajectory (s)")
    mo.add_argument("--count", type=int, default=6, help="how many (default 6)")
    mo.add_argument("--out", required=True, help="output folder: modes.csv and mode_<k>.png")
    mo.set_defaults(func=_modes)
    inv = sub.add_parser("inverse", help="modified driving force method: corrected joint motion -> DIR/")
    inv.add_argument("scenario", help="scenario TOML file")
    inv.add_argument("--out", required=True, help="output folder")
    inv.add_argument("--method", default="newton",
                     help="newton (Newton-Krylov, default), filtered (low-pass fixed point) or plain (the paper's "
                          "literal iteration, which diverges on the paper case)")
    inv.add_argument("--model", help="ked or ked2 (default: ked2)")
    inv.add_argument("--tolerance", type=float,
                     help="stop when the corrected error is below this fraction of the first "
                          "(default 1e-3 newton, 0.01 filtered and plain)")
    inv.add_argument("--max-iterations", type=int, help="iteration limit (default 8 newton, 12 filtered and plain)")
    inv.add_argument("--cutoff-ratio", type=float,
                     help="filtered: low-pass cutoff of the correction / first natural frequency, "
                          "in (0, 1) (default 0.6)")
    inv.add_argument("--spacing", type=float, help="newton: knot spacing of the correction's splines, s (default 0.01, finer for a robot whose first mode needs it)")
    inv.add_argument("--max-correction", type=float,
                     help="refuse a peak joint correction above this fraction of the rigid joint stroke (default 0.1)")
    inv.add_argument("--time-step", type=float, help="the inverse's internal KED time step, s (default 1e-3)")
    inv.set_defaults(func=_inverse)
    sw = sub.add_parser("sweep", help="run a study (TOML) and write results/<study>/")
    sw.add_argument("study", help="study TOML file, or the file name of a standard study (e.g. 01_paper.toml: "
                                  "studies/definitions/ in the package)")
    sw.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler to run the cases on")
    sw.add_argument("--out", default="results", help="results folder (default: results)")
    sw.add_argument("--cache", default=str(DEFAULT_CACHE), help=CACHE_HELP)
    sw.add_argument("--retry-failed", action="store_true", help="run again the cases that failed before")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=_sweep)
    rep = sub.add_parser("reproduce", help="the paper reproduction: write results/paper/")
    rep.add_argument("--out", default="results", help="results folder (default: results)")
    rep.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    rep.add_argument("--cache", default=str(DEFAULT_CACHE), help=CACHE_HELP)
    rep.set_defaults(func=_reproduce)
    op = sub.add_parser("optimize", help="design optimisation (a study of kind optimize): the optimum, its "
                                         "verification, the Pareto front -> DIR/")
    op.add_argument("study", help="study TOML file of kind \"optimize\", or the file name of a standard one "
                                  "(e.g. 18_lightest_links.toml: studies/definitions/ in the package)")
    op.add_argument("--out", required=True, help="output folder")
    op.add_argument("--jobs", type=int, default=2, help="local worker processes for the gradients (default 2)")
    op.add_argument("--scheduler", help="address of an existing Dask scheduler to run the designs on")
    op.add_argument("--cache", default=str(DEFAULT_CACHE), help=CACHE_HELP)
    op.add_argument("--quiet", action="store_true", help="no progress lines")
    op.set_defaults(func=_optimize)
    every = sub.add_parser("sweep-all", help="the paper reproduction and every standard study")
    every.add_argument("--out", default="results", help="results folder (default: results)")
    every.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    every.add_argument("--cache", default=str(DEFAULT_CACHE), help=CACHE_HELP)
    every.set_defaults(func=_sweep_all)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 ok, 1 model failure or an environment failure (a full disk, memory, a missing
    build), 2 input error, 3 non-convergence (inverse), 4 a sweep none of whose cases ran, 130
    interrupted."""
    for stream in (sys.stdout, sys.stderr):  # a path the terminal cannot encode is escaped, not an error
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError, OSError):
            pass
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        cached = args.command in ("sweep", "reproduce", "sweep-all", "optimize")  # the commands with a case cache
        print("interrupted: nothing of the unfinished work was kept"
              + ("; a rerun resumes from the cache" if cached else ""), file=sys.stderr)
        return 130
    except NotConverged as err:  # what it found was written
        print(f"error: {err}", file=sys.stderr)
        return NOT_CONVERGED
    except (RuntimeError, ValueError, ArithmeticError, MemoryError) as err:  # a model failed (SolverError, ...)
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    except ImportError as err:  # the compiled KED loop not built, or built from another source: said so
        print(f"error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # the environment failed (a full disk, a quota, a lost mount): not the input
        print(f"error: {err} (the environment failed, not the input: nothing partial was kept; "
              "free the space or fix the folder and run again)", file=sys.stderr)
        return 1
