"""Test helper: the example robots (examples/robots/*.toml) as mappings to change, and a mapping
written back as TOML text (sections of scalars and lists, the legs as [[robot.legs]] tables), so
that a test can give the command line a description that differs from an example in one key."""
from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path
from typing import Any

ROBOTS = Path(__file__).resolve().parent.parent / "examples" / "robots"


def example(name: str) -> dict[str, Any]:
    """The mapping of examples/robots/<name>.toml (a fresh copy each call)."""
    return copy.deepcopy(tomllib.loads((ROBOTS / f"{name}.toml").read_text()))


def value(v: Any) -> str:
    """One TOML value: booleans, strings, numbers (nan, inf), lists of them."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return repr(v)


def toml_text(doc: dict[str, Any]) -> str:
    """TOML text of a scenario mapping; the tables of robot.legs come after the [robot] keys."""
    lines: list[str] = []
    for section, table in doc.items():
        scalars = {k: v for k, v in table.items() if not (section == "robot" and k == "legs")}
        lines.append(f"[{section}]")
        lines += [f"{k} = {value(v)}" for k, v in scalars.items()]
        for leg in table.get("legs", []) if section == "robot" else []:
            lines.append("[[robot.legs]]")
            lines += [f"{k} = {value(v)}" for k, v in leg.items()]
        lines.append("")
    return "\n".join(lines)


def write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(toml_text(doc))
    return path
