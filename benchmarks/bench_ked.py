"""Benchmark of the KED model: paper case against exudyn-ancf, and how KED's cost grows.

Run:  .venv/bin/python benchmarks/bench_ked.py [--repeat 3]

1. KED and exudyn-ancf on the paper case, each at its converged settings (KED: time step 1e-3 s,
   relative-L2 change below 0.1 % against 1e-4 s; Exudyn: its `[exudyn]` defaults), wall time
   (best of --repeat), ratio, and the discrepancy of the two responses;
2. KED cost against elements per link (reduced model and full FE model);
3. KED cost against the number of time steps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import ked_method
from planar3rrr import paper_case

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    base = paper_case()
    sc = base.with_values(KED_CONVERGED)
    ked_method.simulate(sc)  # warm-up (imports, first allocations)
    t_ked, ked = best_time(lambda: ked_method.simulate(sc), args.repeat)
    print(f"KED paper case (h = {sc.discretization.time_step:g} s, "
          f"{sc.discretization.elements_per_link} elements/link, modes/link {sc.ked.modes_per_link}): "
          f"{1e3 * t_ked:.1f} ms")
    try:
        import reference_exudyn
    except ImportError:
        print("reference_exudyn not available: no ratio")
    else:
        t_ref, ref = best_time(lambda: reference_exudyn.simulate(base, links="ancf"), args.repeat)
        print(f"exudyn-ancf paper case (h = {base.exudyn.time_step:g} s): {1e3 * t_ref:.1f} ms")
        print(f"ratio exudyn-ancf / KED: {t_ref / t_ked:.1f}")
        print(f"agreement: {discrepancy(ked, ref)}")
        without_kg = ked_method.simulate(sc.with_values({"ked.geometric_stiffness": False}))
        print(f"agreement with geometric stiffness off: {discrepancy(without_kg, ref)}")

    print("\nKED cost against elements per link (h = 1e-3 s):")
    print(f"{'elements':>9} {'reduced [ms]':>13} {'full FE [ms]':>13} {'full DOFs':>10}")
    for n in (1, 2, 4, 8, 16):
        scn = sc.with_values({"discretization.elements_per_link": n})
        t_red, _ = best_time(lambda: ked_method.simulate(scn), args.repeat)
        dofs = 3 * (2 * 4 * (n + 1) - 3 - 4) + 3
        if n <= 8:  # the full model costs N^3 per step: 16 elements take about a minute
            full = scn.with_values({"ked.modes_per_link": -1})
            t_full, _ = best_time(lambda: ked_method.simulate(full), 1)
            print(f"{n:>9} {1e3 * t_red:>13.1f} {1e3 * t_full:>13.1f} {dofs:>10}")
        else:
            print(f"{n:>9} {1e3 * t_red:>13.1f} {'-':>13} {dofs:>10}")

    print("\nKED cost against the number of time steps (4 elements/link, reduced):")
    print(f"{'h [s]':>9} {'steps':>7} {'time [ms]':>10} {'us/step':>8}")
    for h in (1e-3, 5e-4, 2.5e-4, 1e-4):
        sch = base.with_values({"discretization.time_step": h})
        t_h, _ = best_time(lambda: ked_method.simulate(sch), args.repeat)
        steps = int(round(base.trajectory.duration / h))
        print(f"{h:>9.1e} {steps:>7} {1e3 * t_h:>10.1f} {1e6 * t_h / steps:>8.1f}")


if __name__ == "__main__":
    main()
