"""Test helper: the example robots (examples/robots/*.toml) as mappings to change, and a mapping
written back as TOML text (`planar_robot.scenario.scenario_text`), so
that a test can give the command line a description that differs from an example in one key."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from planar_robot.scenario import scenario_text

ROBOTS = Path(__file__).resolve().parent.parent / "examples" / "robots"


def example(name: str) -> dict[str, Any]:
    """The mapping of examples/robots/<name>.toml (a fresh copy each call)."""
    return copy.deepcopy(tomllib.loads((ROBOTS / f"{name}.toml").read_text()))


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(scenario_text(doc))
    return path
