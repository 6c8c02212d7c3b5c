"""Test helper: the example robots (studies/robots/*.toml) as mappings to change, and a mapping
written back as TOML text (`planar_robot.scenario.scenario_text`), so
that a test can give the command line a description that differs from an example in one key."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from planar_robot.scenario import scenario_text
from studies.study import ROBOTS  # noqa: F401 (the example robots: package data of studies)


def example(name: str) -> dict[str, Any]:
    """The mapping of studies/robots/<name>.toml (a fresh copy each call)."""
    return copy.deepcopy(tomllib.loads((ROBOTS / f"{name}.toml").read_text()))


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(scenario_text(doc))
    return path
