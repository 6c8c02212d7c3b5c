"""flex3rrr: the project's Python API, `import flex3rrr as fx` (what the command line does, as
functions: load or build a scenario, run any model by name, compare two responses, run a study).

The functions live in `studies.api`; they are loaded on first use, so importing this package costs
nothing until one is called."""
from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"  # the package's version (pyproject.toml reads it from here)


def __getattr__(name: str) -> Any:
    api = importlib.import_module("studies.api")

    if name == "__all__":
        return api.__all__
    try:
        return getattr(api, name)
    except AttributeError:
        raise AttributeError(f"module 'flex3rrr' has no attribute {name!r}") from None


def __dir__() -> list[str]:
    api = importlib.import_module("studies.api")

    return sorted(set(globals()) | set(api.__all__))
