"""Benchmark of the Exudyn reference on the paper case (issue 3): the converged default against the
same model driven through plain Python callbacks at h = 1e-4 s, measured in one run.

    python benchmarks/bench_exudyn.py [--repeat 3]

The callback model evaluates the closed-form rigid IK of the trajectory in a Python callback that
Exudyn calls at every evaluation of the motor joints. The default drive ("step") writes the drive
angle into the motor joints' offsets once per step, and Exudyn's Newton loop reads it through a
recorded symbolic function; the other rows separate the levers (callback vs symbolic, step size). Each configuration is run
`repeat` times (interleaved) and its fastest run is reported (wall time of the whole
`reference_exudyn.simulate` call: model build, recording of symbolic functions, integration and
output). The goal is a ratio default / callback model of at most 1/6.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout, installed or not

from planar_robot.scenario import paper_case  # noqa: E402
from reference_exudyn import simulate  # noqa: E402
from reference_exudyn.solver import default_time_step  # noqa: E402


CONFIGS = [
    ("Python callback (closed-form IK), h = 1e-4 s  [baseline]", dict(drive="python-ik", time_step=1e-4)),
    ("Python callback (table),          h = 1e-4 s", dict(drive="python", time_step=1e-4)),
    ("symbolic closed-form IK,          h = 1e-4 s", dict(drive="symbolic", time_step=1e-4)),
    ("step drive (angle as offset),     h = 1e-4 s", dict(drive="step", time_step=1e-4)),
    ("symbolic closed-form IK,          h = 1e-3 s", dict(drive="symbolic", time_step=1e-3)),
    ("step drive,                       h = 2e-3 s  [info]", dict(time_step=2e-3)),
    ("converged default (step drive, h = {h:g} s)", dict()),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = paper_case()
    h_default = default_time_step(scenario, "ancf")

    # interleaved repetitions, so that a change of the machine's load hits every configuration
    best = [float("inf")] * len(CONFIGS)
    responses: list = [None] * len(CONFIGS)
    for _ in range(args.repeat):
        for k, (_, options) in enumerate(CONFIGS):
            start = time.perf_counter()
            responses[k] = simulate(scenario, links="ancf", **options)
            best[k] = min(best[k], time.perf_counter() - start)

    print(f"paper case, ANCF links, 4 elements per link, fastest of {args.repeat} interleaved runs")
    print(f"{'configuration':<60} {'time [s]':>9}   peak dx, dy [mm], dphi [rad]")
    for (name, _), t, r in zip(CONFIGS, best, responses):
        peaks = np.max(np.abs(r.errors), axis=0)
        print(f"{name.format(h=h_default):<60} {t:9.3f}   {1e3 * peaks[0]:.4f}, {1e3 * peaks[1]:.4f}, {peaks[2]:.5f}")
    ratio = best[-1] / best[0]
    print(f"ratio default / baseline = {ratio:.3f} (1/{1 / ratio:.1f}); goal <= 1/6: "
          f"{'met' if ratio <= 1 / 6 else 'NOT met'}")
    print(f"(h = 2e-3 s: ratio {best[-2] / best[0]:.3f}; its peaks also change < 0.5 % under refinement, "
          "but the moments' oscillating part by 0.8 % in L2: see results/exudyn_convergence)")
    base, default = responses[0], responses[-1]
    diff = np.max(np.abs(default.errors - base.errors), axis=0) / np.max(np.abs(base.errors), axis=0)
    print("largest difference default vs baseline, per peak (dx, dy, dphi): "
          + ", ".join(f"{100 * d:.3f} %" for d in diff))


if __name__ == "__main__":
    main()
