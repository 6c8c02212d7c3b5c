"""Your own trajectory: a pick-and-place cycle (point_to_point) and a path given as a pose table
(table), run on KED; the residual vibration after each stop.

    .venv/bin/python examples/custom_trajectory.py
"""
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import flex3rrr as fx

coarse = {"discretization.time_step": 1e-3}

# 1. Point to point: rest-to-rest 7th-order segments through waypoints [X, Y, phi], a dwell after each.
pick_and_place = fx.paper_case().with_values({
    **coarse,
    "trajectory.kind": "point_to_point",
    "trajectory.waypoints": [[0.0, 0.15, 0.0], [0.03, 0.13, 0.01], [0.0, 0.15, 0.0]],
    "trajectory.segment_times": [0.3, 0.3],
    "trajectory.dwell": 0.2,          # duration defaults to the cycle: 2 x (0.3 + 0.2) s
})
response = fx.run(pick_and_place, "ked")
print(f"pick-and-place, {pick_and_place.trajectory.duration:g} s:",
      {k: f"{v:.3g}" for k, v in fx.summary(response, pick_and_place).items() if k.startswith("residual")})

# 2. A pose table: columns t, X, Y, phi; it must start at rest (here a smooth start: 1 - cos).
with tempfile.TemporaryDirectory() as folder:
    t = np.arange(0.0, 0.801, 0.002)
    u = np.where(t < 0.6, 0.5 * (1 - np.cos(np.pi * t / 0.6)), 1.0) ** 3  # starts at rest, stops at 0.6 s
    table = pd.DataFrame({"t": t, "X": -0.02 * u, "Y": 0.15 + 0.01 * np.sin(np.pi * u), "phi": 0.005 * u})
    table.to_csv(Path(folder) / "poses.csv", index=False)
    # a relative `file` is relative to the scenario file; here the path is given in full
    path_scenario = fx.paper_case().with_values(
        {**coarse, "trajectory.kind": "table", "trajectory.file": str(Path(folder) / "poses.csv")})
    response = fx.run(path_scenario, "ked")
print(f"pose table, {path_scenario.trajectory.duration:g} s: max |dx| {np.max(np.abs(response.dx)):.3g} m,",
      {k: f"{v:.3g}" for k, v in fx.summary(response, path_scenario).items() if k.startswith("residual")})
