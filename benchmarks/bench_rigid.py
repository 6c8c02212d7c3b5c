"""Benchmark: rigid kinematics and dynamics of the whole paper trajectory (1501 samples),
vectorised over time, against the same computed one instant at a time (ratio in one run)."""
import time

import numpy as np

from planar_robot import paper_case
from planar_robot.dynamics import driving_moments
from planar_robot.kinematics import commanded_motion


def best_of(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    scenario = paper_case()
    t = scenario.output_times()

    def vectorised():
        driving_moments(scenario, commanded_motion(scenario, t))

    def per_instant():
        for ti in t:
            driving_moments(scenario, commanded_motion(scenario, np.array([ti])))

    tv = best_of(vectorised, 20)
    ts = best_of(per_instant, 2)
    print(f"rigid IK + inverse dynamics, {len(t)} samples: vectorised {tv * 1e3:.2f} ms, "
          f"one instant at a time {ts * 1e3:.0f} ms, ratio {ts / tv:.0f}x")


if __name__ == "__main__":
    main()
