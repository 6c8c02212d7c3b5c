"""Benchmark of the KED engine (`ked_method.kernel`, the compiled `ked_method.time_loop`): KED and
ked2 against exudyn-ancf, and how KED's cost grows. Every ratio is measured in this one run, in
this process (warm, best of --repeat), on the paper case. Whole processes and sweeps, what a user
waits for, are `benchmarks/bench_end_to_end.py`.

Run:  .venv/bin/python benchmarks/bench_ked.py [--repeat 3]

1. paper case: ked and ked2 at the scenario's default step and at h = 1e-3 s, against exudyn-ancf
   at its converged default; ratios and agreement;
2. where ked's time goes (rigid motion, the kernel's rigid-motion inputs, kernel, output, the
   strain gauges after the loop);
3. the full FE model (modes_per_link = -1) against the reduced model, elements per link 1..16;
4. cost against the number of time steps.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout, installed or not

import ked_method  # noqa: E402
from ked_method.axial_force import rigid_joint_forces  # noqa: E402
from ked_method.layout import build_robot, modes_of  # noqa: E402
from ked_method.simulation import simulate_motion, time_loop  # noqa: E402
from planar_robot import paper_case  # noqa: E402
from planar_robot.kinematics import commanded_motion  # noqa: E402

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


def profile(sc, repeat: int) -> list[tuple[str, float]]:
    """ked's time by stage on the scenario (best of repeat per stage)."""
    from ked_method import kernel
    from ked_method.gauges import strain_gauges
    from planar_robot.response import pose_errors

    t = sc.integration_times()
    terms = ked_method.Terms()
    model = build_robot(sc, terms, modes_of(sc))
    motion = commanded_motion(sc, t)
    Q = simulate_motion(sc, motion).Q
    idx = np.rint(sc.output_times() / (t[1] - t[0])).astype(int)
    stages = [
        ("rigid motion (IK, rates)", lambda: commanded_motion(sc, t)),
        ("the loop's rigid-motion inputs (joint forces)",
         lambda: kernel.rigid_motion_inputs(model, motion, rigid_joint_forces(model, motion))),
        ("kernel (inputs, time loop and moments)", lambda: time_loop(model, motion, t[1] - t[0],
                                                                     np.full(model.size, np.inf))),
        ("output errors", lambda: pose_errors(sc, sc.output_times(),
                                              motion.pose[::round(sc.discretization.output_step / (t[1] - t[0]))])),
        ("strain gauges (after the loop)", lambda: strain_gauges(sc, motion, Q[idx], idx)),
        ("whole ked_method.simulate", lambda: ked_method.simulate(sc)),
    ]
    return [(name, best_time(fn, repeat)[0]) for name, fn in stages]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    base = paper_case()
    sc = base.with_values(KED_CONVERGED)

    ked_method.simulate(sc)
    ked_method.simulate(sc, order=2)
    ked_method.simulate(base)
    import reference_exudyn

    t_ref, ref = best_time(lambda: reference_exudyn.simulate(base, links="ancf"), args.repeat)
    t_ked, ked = best_time(lambda: ked_method.simulate(sc), args.repeat)
    t_ked2, ked2 = best_time(lambda: ked_method.simulate(sc, order=2), args.repeat)
    t_fine, _ = best_time(lambda: ked_method.simulate(base), args.repeat)
    t_fine2, _ = best_time(lambda: ked_method.simulate(base, order=2), args.repeat)
    print(f"\npaper case, warm, best of {args.repeat} (4 elements/link, {sc.ked.modes_per_link} modes/link):")
    print(f"  exudyn-ancf (h = {base.exudyn.time_step:g} s)     {1e3 * t_ref:8.1f} ms")
    print(f"  ked  (h = 1e-3 s)                 {1e3 * t_ked:8.1f} ms   exudyn-ancf / ked  = {t_ref / t_ked:5.1f}")
    print(f"  ked2 (h = 1e-3 s)                 {1e3 * t_ked2:8.1f} ms   exudyn-ancf / ked2 = {t_ref / t_ked2:5.1f}"
          f"   ked2 / ked = {t_ked2 / t_ked:4.2f}")
    print(f"  ked  (h = {base.discretization.time_step:g} s, the default) {1e3 * t_fine:8.1f} ms   "
          f"exudyn-ancf / ked  = {t_ref / t_fine:5.1f}")
    print(f"  ked2 (h = {base.discretization.time_step:g} s, the default) {1e3 * t_fine2:8.1f} ms   "
          f"exudyn-ancf / ked2 = {t_ref / t_fine2:5.1f}")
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


if __name__ == "__main__":
    main()
