"""Studies: the command line, the model registry, the sweep runner, metrics, tables, plots, reports.

The Python API (`studies.api`) is imported by users as `import flex3rrr as fx`."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CACHE = ROOT / "cache"  # the sweeps' case cache
