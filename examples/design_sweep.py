"""A design sweep written in Python: the link height against the pick-and-place residual vibration,
KED beside the Exudyn reference; then the same as a study (tables and plots in a folder).

    .venv/bin/python examples/design_sweep.py
"""
import tempfile
from pathlib import Path

import pandas as pd

import flex3rrr as fx

base = fx.paper_case().with_values({
    "discretization.time_step": 1e-3,
    "trajectory.kind": "point_to_point",
    "trajectory.waypoints": [[0.0, 0.15, 0.0], [0.03, 0.13, 0.01]],
    "trajectory.segment_times": [0.3],
    "trajectory.dwell": 0.3,
})

rows = []
for height in [0.003, 0.004, 0.005]:
    scenario = base.with_values({"links.height": height})
    ked, reference = fx.run(scenario, "ked"), fx.run(scenario, "exudyn-ancf")
    d = fx.compare(ked, reference, scenario)
    rows.append({"height_mm": 1e3 * height,
                 "residual_dy_mm (ked)": 1e3 * fx.summary(ked, scenario)["residual_dy"],
                 "residual_dy_mm (exudyn)": 1e3 * fx.summary(reference, scenario)["residual_dy"],
                 "peak discrepancy dy %": 100 * d["peak_dy"]})
print(pd.DataFrame(rows).to_string(index=False, float_format="%.4g"))

# The same sweep as a study: validated, run in parallel, cached, written to <out>/<name>/.
with tempfile.TemporaryDirectory() as folder:
    table = fx.run_study({
        "name": "height", "models": ["ked", "exudyn-ancf"], "reference": "exudyn-ancf",
        "base": base.values, "sweep": {"grid": {"links.height": [0.003, 0.005]}},
    }, out=Path(folder) / "results", cache=Path(folder) / "cache", jobs=1)
    print(sorted(p.name for p in (Path(folder) / "results" / "height").iterdir()))
print(table[["case", "model", "max_dy", "residual_dy", "peak_dy"]].to_string(index=False))
