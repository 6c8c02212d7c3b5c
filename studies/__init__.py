"""Studies: the command line, the model registry, the sweep runner, metrics, tables, plots, reports.

The Python API (`studies.api`) is imported by users as `import flex3rrr as fx`."""
from __future__ import annotations

from pathlib import Path

# The sweeps' case cache: cache/ in the working directory, beside the default results/ folder
# (resolved when a sweep starts), never inside the installed package.
DEFAULT_CACHE = Path("cache")
