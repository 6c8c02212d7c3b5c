"""Benchmark of the KED engine (`ked_method.kernel`): KED and ked2 against exudyn-ancf, and how
KED's cost grows. Every ratio is measured in this one run, in this process (warm: compiled, best
of --repeat), on the paper case.

Run:  .venv/bin/python benchmarks/bench_ked.py [--repeat 3] [--quick]

1. compile: the kernel's first call in a fresh process with an empty numba cache (compile), and
   with the on-disk cache filled (what a second CLI run or a sweep worker pays);
2. paper case: ked and ked2 at h = 1e-3 s (converged to 0.1 % L2) and ked at the scenario's
   default 1e-4 s, against exudyn-ancf at its converged default; ratios and agreement;
3. where ked's time goes (rigid motion, axial forces, packing, kernel, output);
4. the full FE model (modes_per_link = -1) against the reduced model, elements per link 1..16;
5. cost against the number of time steps;
6. whole processes: `flex3rrr run` of the paper case with --model ked and with exudyn-ancf.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout, installed or not

import ked_method  # noqa: E402
from ked_method import robot  # noqa: E402
from planar3rrr import paper_case  # noqa: E402
from planar3rrr.kinematics import commanded_motion  # noqa: E402

KED_CONVERGED = {"discretization.time_step": 1e-3}


def best_time(fn, repeat: int) -> tuple[float, object]:
    """Smallest wall time of `repeat` calls, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def discrepancy(ked, ref) -> str:
    parts = []
    for c in ("dx", "dy", "dphi"):
        k, r = getattr(ked, c), getattr(ref, c)
        peak = abs(np.abs(k).max() - np.abs(r).max()) / np.abs(r).max()
        l2 = np.linalg.norm(k - r) / np.linalg.norm(r)
        parts.append(f"{c}: peak {100 * peak:.2f} %, L2 {100 * l2:.2f} %")
    return "; ".join(parts)


def first_call(cache_dir: str) -> float:
    """Wall time of the first KED run in a fresh process (numba cache in cache_dir)."""
    code = ("import time; t0 = time.perf_counter(); import ked_method; from planar3rrr import paper_case; "
            "ked_method.simulate(paper_case().with_values({'discretization.time_step': 1e-3}), order=2); "
            "print(time.perf_counter() - t0)")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def process_time(model: str, scenario: Path, out: Path, repeat: int) -> float:
    """Best wall time of a whole `flex3rrr run` process (imports, cached compile, run, output)."""
    cmd = [sys.executable, "-m", "studies", "run", str(scenario), "--model", model, "--out", str(out)]
    return best_time(lambda: subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True), repeat)[0]


def profile(sc, repeat: int) -> list[tuple[str, float]]:
    """ked's time by stage on the scenario (best of repeat per stage)."""
    from ked_method import kernel
    from planar3rrr.response import pose_errors

    t = sc.integration_times()
    terms = ked_method.Terms()
    model = robot.build_robot(sc, terms, robot.modes_of(sc))
    motion = commanded_motion(sc, t)
    idx = np.arange(len(t))
    frames = [robot.frame_motion(g, motion, idx, model.gravity) for g in robot.link_groups(model)]
    stages = [
        ("rigid motion (IK, rates)", lambda: commanded_motion(sc, t)),
        ("link frames (angle, rates, origin acceleration)",
         lambda: [robot.frame_motion(g, motion, idx, model.gravity) for g in robot.link_groups(model)]),
        ("axial force N0 of the rigid motion", lambda: robot.axial_forces(model, motion, idx, frames)),
        ("kernel inputs (per step, constants)", lambda: (kernel.link_constants(model),
                                                         kernel.frame_inputs(model, motion, frames, [None, None]))),
        ("kernel (time loop and moments)", lambda: robot.time_loop(model, motion, t[1] - t[0],
                                                                   np.full(model.size, np.inf))),
        ("output errors", lambda: pose_errors(sc, sc.output_times(),
                                              motion.pose[::round(sc.discretization.output_step / (t[1] - t[0]))])),
        ("whole ked_method.simulate", lambda: ked_method.simulate(sc)),
    ]
    return [(name, best_time(fn, repeat)[0]) for name, fn in stages]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="skip the process and compile measurements")
    args = parser.parse_args()
    base = paper_case()
    sc = base.with_values(KED_CONVERGED)

    if not args.quick:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_call(cache)
            warm_start = first_call(cache)
        print(f"first KED run in a fresh process (imports, ked and ked2 kernels, run): "
              f"empty numba cache {cold:.2f} s (compile), filled cache {warm_start:.2f} s")

    ked_method.simulate(sc)
    ked_method.simulate(sc, order=2)
    ked_method.simulate(base)
    import reference_exudyn

    t_ref, ref = best_time(lambda: reference_exudyn.simulate(base, links="ancf"), args.repeat)
    t_ked, ked = best_time(lambda: ked_method.simulate(sc), args.repeat)
    t_ked2, ked2 = best_time(lambda: ked_method.simulate(sc, order=2), args.repeat)
    t_fine, _ = best_time(lambda: ked_method.simulate(base), args.repeat)
    print(f"\npaper case, warm, best of {args.repeat} (4 elements/link, {sc.ked.modes_per_link} modes/link):")
    print(f"  exudyn-ancf (h = {base.exudyn.time_step:g} s)     {1e3 * t_ref:8.1f} ms")
    print(f"  ked  (h = 1e-3 s)                 {1e3 * t_ked:8.1f} ms   exudyn-ancf / ked  = {t_ref / t_ked:5.1f}")
    print(f"  ked2 (h = 1e-3 s)                 {1e3 * t_ked2:8.1f} ms   exudyn-ancf / ked2 = {t_ref / t_ked2:5.1f}"
          f"   ked2 / ked = {t_ked2 / t_ked:4.2f}")
    print(f"  ked  (h = {base.discretization.time_step:g} s, the default)   {1e3 * t_fine:8.1f} ms   "
          f"exudyn-ancf / ked  = {t_ref / t_fine:5.1f}")
    print(f"  agreement ked  with exudyn-ancf: {discrepancy(ked, ref)}")
    print(f"  agreement ked2 with exudyn-ancf: {discrepancy(ked2, ref)}")

    print("\nwhere ked's time goes (h = 1e-3 s):")
    for name, seconds in profile(sc, args.repeat):
        print(f"  {name:<38} {1e3 * seconds:8.2f} ms")

    print("\ncost against elements per link (h = 1e-3 s):")
    print(f"{'elements':>9} {'reduced [ms]':>13} {'full FE [ms]':>13} {'full / reduced':>15} {'full DOFs':>10}")
    for n in (1, 2, 4, 8, 16):
        scn = sc.with_values({"discretization.elements_per_link": n})
        full = scn.with_values({"ked.modes_per_link": -1})
        ked_method.simulate(full)
        t_red, _ = best_time(lambda: ked_method.simulate(scn), args.repeat)
        t_full, _ = best_time(lambda: ked_method.simulate(full), args.repeat)
        dofs = 3 * (2 * 4 * (n + 1) - 3 - 4) + 3
        print(f"{n:>9} {1e3 * t_red:>13.1f} {1e3 * t_full:>13.1f} {t_full / t_red:>15.1f} {dofs:>10}")

    print("\ncost against the number of time steps (4 elements/link, reduced):")
    print(f"{'h [s]':>9} {'steps':>7} {'time [ms]':>10} {'us/step':>8}")
    for h in (1e-3, 5e-4, 2.5e-4, 1e-4):
        sch = base.with_values({"discretization.time_step": h})
        t_h, _ = best_time(lambda: ked_method.simulate(sch), args.repeat)
        steps = int(round(base.trajectory.duration / h))
        print(f"{h:>9.1e} {steps:>7} {1e3 * t_h:>10.1f} {1e6 * t_h / steps:>8.1f}")

    if not args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            scenario = Path(tmp) / "paper.toml"
            scenario.write_text("")
            p_ked = process_time("ked", scenario, Path(tmp) / "ked", args.repeat)
            p_ref = process_time("exudyn-ancf", scenario, Path(tmp) / "ref", args.repeat)
        print(f"\nwhole `flex3rrr run` process, paper case (default KED step 1e-4 s), best of {args.repeat}: "
              f"ked {p_ked:.2f} s, exudyn-ancf {p_ref:.2f} s")


if __name__ == "__main__":
    main()
