"""Benchmark of the KED engine (`ked_method.kernel`, the compiled `ked_method.time_loop`): KED and
ked2 against exudyn-ancf, and how KED's cost grows. Every ratio is measured in this one run, in
this process (warm, best of --repeat), on the paper case. Whole processes and sweeps, what a user
waits for, are `benchmarks/bench_end_to_end.py`.

Run:  .venv/bin/python benchmarks/bench_ked.py [--repeat 3]

1. paper case, the models alternated in each round (best of --repeat): exudyn-ancf at its converged
   default against ked and ked2 at their defaults (the Richardson-extrapolated Newmark at 1e-3 s),
   with Newmark at its own converged default 2.5e-4 s and at 1e-3 s; ratios, each KED run's
   largest discrepancy from its converged answer (every channel), agreement with exudyn-ancf;
2. where ked's time goes (rigid motion, the kernel's rigid-motion inputs, kernel, the
   extrapolation's coarse run, output, the strain gauges after the loop);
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
from planar_robot.shapes import sample_motion  # noqa: E402
from ked_method.extrapolation import coarse_indices  # noqa: E402

KED_CONVERGED = {"discretization.time_step": 1e-3}
NEWMARK = {"ked.integrator": "newmark"}  # at its own default step, 2.5e-4 s
NEWMARK_1MS = {"ked.integrator": "newmark", "discretization.time_step": 1e-3}
CONVERGED = {"ked.integrator": "richardson", "discretization.time_step": 1.25e-4}  # within 1e-6 of the limit


def best_time(fn, repeat: int) -> tuple[float, object]:
    """Smallest wall time of `repeat` calls, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def alternated(runs: dict[str, object], repeat: int) -> tuple[dict[str, float], dict[str, object]]:
    """Smallest wall time of each call and its result, the calls alternated in every round so that
    the machine's load hits all alike."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    results: dict[str, object] = {}
    for _ in range(repeat):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            results[name] = fn()
            times[name].append(time.perf_counter() - t0)
    return {name: min(v) for name, v in times.items()}, results


def self_discrepancy(run, converged, rigid) -> float:
    """The largest channel discrepancy (peak and L2, moments by their oscillating part) of a run
    from the same model's converged answer."""
    from studies.metrics import discrepancies

    d = discrepancies(run, converged, rigid)
    return max(v for k, v in d.items() if k.startswith(("peak_", "l2_")))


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
    half = sample_motion(motion, coarse_indices(len(t)))
    stages = [
        ("rigid motion (IK, rates)", lambda: commanded_motion(sc, t)),
        ("the loop's rigid-motion inputs (joint forces)",
         lambda: kernel.rigid_motion_inputs(model, motion, rigid_joint_forces(model, motion))),
        ("kernel (inputs, time loop and moments)", lambda: time_loop(model, motion, t[1] - t[0],
                                                                     np.full(model.size, np.inf))),
        ("kernel at 2 h (the extrapolation's coarse run)", lambda: time_loop(model, half, 2 * (t[1] - t[0]),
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
    import reference_exudyn
    from planar_robot.dynamics import simulate_rigid

    runs = {"exudyn-ancf": lambda: reference_exudyn.simulate(base, links="ancf")}
    for label, values in (("default", {}), ("newmark", NEWMARK), ("newmark 1e-3", NEWMARK_1MS)):
        for model, order in (("ked", 1), ("ked2", 2)):
            scenario = base.with_values(values)
            runs[f"{model} {label}"] = lambda scenario=scenario, order=order: ked_method.simulate(scenario, order=order)
    for fn in runs.values():   # warm: imports, the built robot, the compiled loop
        fn()
    best, results = alternated(runs, args.repeat)
    rigid = simulate_rigid(base)
    converged = {m: ked_method.simulate(base.with_values(CONVERGED), order=o) for m, o in (("ked", 1), ("ked2", 2))}
    t_ref, ref = best["exudyn-ancf"], results["exudyn-ancf"]
    print(f"\npaper case, warm, models alternated, best of {args.repeat} (4 elements/link, "
          f"{sc.ked.modes_per_link} modes/link):")
    print(f"  {'run':<16} {'integrator, step':<24} {'time [ms]':>9} {'exudyn-ancf / it':>17} "
          f"{'from its converged [%]':>23}")
    print(f"  {'exudyn-ancf':<16} {f'h = {base.exudyn.time_step:g} s':<24} {1e3 * t_ref:>9.1f}")
    for name, seconds in best.items():
        if name == "exudyn-ancf":
            continue
        model = name.split()[0]
        scenario = base.with_values({"default": {}, "newmark": NEWMARK}.get(name.split(maxsplit=1)[1], NEWMARK_1MS))
        how = f"{scenario.ked.integrator}, h = {scenario.discretization.time_step:g} s"
        error = self_discrepancy(results[name], converged[model], rigid)
        print(f"  {name:<16} {how:<24} {1e3 * seconds:>9.1f} {t_ref / seconds:>17.1f} {100 * error:>23.4f}")
    print(f"  ked2 / ked at the default: {best['ked2 default'] / best['ked default']:.2f}; "
          f"the default against Newmark at 2.5e-4 s: ked {best['ked newmark'] / best['ked default']:.2f}x, "
          f"ked2 {best['ked2 newmark'] / best['ked2 default']:.2f}x faster")
    print(f"  agreement ked  (default) with exudyn-ancf: {discrepancy(results['ked default'], ref)}")
    print(f"  agreement ked2 (default) with exudyn-ancf: {discrepancy(results['ked2 default'], ref)}")

    print("\nwhere ked's time goes (h = 1e-3 s):")
    for name, seconds in profile(sc, args.repeat):
        print(f"  {name:<48} {1e3 * seconds:8.2f} ms")

    sc = base.with_values(NEWMARK_1MS)   # one Newmark run per case below: the cost of a step
    print("\ncost against elements per link (Newmark, h = 1e-3 s):")
    print(f"{'elements':>9} {'reduced [ms]':>13} {'full FE [ms]':>13} {'full / reduced':>15} {'full DOFs':>10}")
    for n in (1, 2, 4, 8, 16):
        scn = sc.with_values({"discretization.elements_per_link": n})
        full = scn.with_values({"ked.modes_per_link": -1})
        ked_method.simulate(full)
        t_red, _ = best_time(lambda: ked_method.simulate(scn), args.repeat)
        t_full, _ = best_time(lambda: ked_method.simulate(full), args.repeat)
        dofs = 3 * (2 * 4 * (n + 1) - 3 - 4) + 3
        print(f"{n:>9} {1e3 * t_red:>13.1f} {1e3 * t_full:>13.1f} {t_full / t_red:>15.1f} {dofs:>10}")

    print("\ncost against the number of time steps (Newmark, 4 elements/link, reduced):")
    print(f"{'h [s]':>9} {'steps':>7} {'time [ms]':>10} {'us/step':>8}")
    for h in (1e-3, 5e-4, 2.5e-4, 1e-4):
        sch = base.with_values({**NEWMARK, "discretization.time_step": h})
        t_h, _ = best_time(lambda: ked_method.simulate(sch), args.repeat)
        steps = int(round(base.trajectory.duration / h))
        print(f"{h:>9.1e} {steps:>7} {1e3 * t_h:>10.1f} {1e6 * t_h / steps:>8.1f}")


if __name__ == "__main__":
    main()
