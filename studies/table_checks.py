"""The study files' error type and the checks of their TOML values that a study
(`studies.study`) and its design problem (`studies.design`, the [optimize] table) share: both read
parts of one file and report in one way, and neither imports the other for it."""
from __future__ import annotations

import math
from typing import Any

from planar_robot.errors import InputError


class StudyError(InputError):
    """The study file is malformed (unknown key, wrong type, unknown model or parameter, ...)."""


def is_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def as_table(value: Any, where: str) -> dict[str, Any]:
    """`value` if it is a TOML table, else a StudyError naming `where`."""
    if not isinstance(value, dict):
        raise StudyError(f"'{where}' = {value!r}: expected a table")
    return value
