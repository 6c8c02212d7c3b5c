"""Test helper: the example robots (examples/robots/*.toml) as mappings to change, and a mapping
written back as TOML text (sections of scalars and lists, the legs as [[robot.legs]] tables), so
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


def toml_text(doc: dict[str, Any]) -> str:
    """TOML text of a scenario mapping (the project's writer, `planar_robot.scenario.scenario_text`)."""
    return scenario_text(doc)


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(toml_text(doc))
    return path
