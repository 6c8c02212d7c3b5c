"""Studies: the command line, the model registry, the sweep runner, metrics, tables, plots, reports.

`import studies` also gives the Python API (`studies.api`): load or build a scenario, run any model
by name, compare two responses, run a study. The API is loaded on first use, so the command line
(`studies.cli`) does not pay for what it does not run."""
from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CACHE = ROOT / "cache"  # the sweeps' case cache


def __getattr__(name: str) -> Any:
    api = importlib.import_module("studies.api")

    if name == "__all__":
        return api.__all__
    try:
        return getattr(api, name)
    except AttributeError:
        raise AttributeError(f"module 'studies' has no attribute {name!r}") from None


def __dir__() -> list[str]:
    api = importlib.import_module("studies.api")

    return sorted(set(globals()) | set(api.__all__))
