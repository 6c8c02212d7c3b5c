"""Committed result files: the precision their numbers are written at, and keeping a file's bytes
when a regeneration agrees with it, so that results do not depend on the CPU's last bits.

Precision. A number is written with 6 significant digits (`DIGITS`). A table's float column also
has a resolution (`column_resolution`): one unit in the 6th significant digit of the column's
largest magnitude (1e-6 to 1e-5 of it), never finer than `ROUNDOFF_FLOOR`; a number below half
of it is written 0 (`resolved`). The round-off of a model's number is relative to the scale of its
quantity (the column), not to the number itself. Measured: between OpenBLAS kernels a ked2 response
moves by up to 5e-11 of its channel's peak (1e-14 in a passive link's strain whose own peak is 100x
smaller); between this machine and another, the Exudyn rigid reference's moments by up to 5e-8 of
their peak (its Newton tolerance is 1e-8), so their oscillating part, a difference of two moments,
by up to 2.3e-8 N m where its column's peak is 0.1 N m. The resolution is above that and far below
what the models resolve (mesh and time-step convergence: 1e-3 at best). A quantity that is zero by
construction comes out as round-off and is written 0: the rigid models' platform errors
(exudyn-rigid: 2.5e-16 m, the round-off of a pose of 0.3 m), the rigid model's moments against
themselves (the cache's 11 digits: 5e-12 N m). ROUNDOFF_FLOOR = 1e-12 (in the column's SI unit: m,
rad, N m, s, kg, or a ratio) is the resolution of a column holding round-off only: the numbers here
are of the order of the robot (0.1 m, 1 rad, 0.1 N m) and its double-precision arithmetic, some 1e3
operations deep, leaves about 1e-13; the smallest physical numbers committed are 1e-9 (early
moments) to 1e-7 m (the 3-PRR's errors). A single number (a TOML or JSON value) has `DIGITS`
significant digits (`significant`). A writer whose numbers carry less (an iterative solver's
tolerance) passes fewer `digits`, or the resolution of a named column (`resolutions`).

Tolerance. A regenerated file keeps the committed bytes (`write_result`) when its text is the
same outside the numbers and every number agrees with the committed one within one resolution of
its column (`agree`): a table's column is a CSV field or a Markdown table cell ('|' rows), any
other number is a column of its own (one unit in its 6th significant digit). Round-off then
changes a written number by at most one unit, a rounding flip, and keeps the file; a change of
the physics, two units or more, rewrites it. Pictures (`write_picture`) are kept when at most
`PIXEL_FRACTION` of their pixels differ by more than `PIXEL_LEVELS` (`pictures_agree`).
"""
from __future__ import annotations

import math
import os
import re
from decimal import Decimal
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

DIGITS = 6
ROUNDOFF_FLOOR = 1e-12
# Pictures: round-off moves single anti-aliased pixels by a level (measured between OpenBLAS kernels:
# 3013 of 11.6 M pixels of robot.gif, +-1 level) and a GIF's adaptive palette, rebuilt from them,
# moves some more by up to 37 levels (965 pixels by more than 8); a line moved by a tenth of a
# pixel (1 % of the paper case's magnified deflection) changes each of its edge pixels by ~25 levels,
# hundreds per frame, and a line moved by a pixel, its whole length.
PIXEL_LEVELS = 16
PIXEL_FRACTION = 1e-3

# a number, not the digits of a name (tau1, ked2, mode_1.png, fig6_dx)
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def column_resolution(values: np.ndarray, digits: int = DIGITS) -> float:
    """One unit in the `digits`-th significant digit of the largest finite magnitude of `values`,
    at least ROUNDOFF_FLOOR."""
    finite = np.abs(np.asarray(values, float))
    finite = finite[np.isfinite(finite)]
    peak = float(finite.max()) if finite.size else 0.0
    if peak < ROUNDOFF_FLOOR:
        return ROUNDOFF_FLOOR
    return max(10.0 ** (math.floor(math.log10(peak)) - (digits - 1)), ROUNDOFF_FLOOR)


def significant(x: float, digits: int = DIGITS) -> float:
    """One number with `digits` significant digits; 0 below ROUNDOFF_FLOOR."""
    x = float(x)
    if not math.isfinite(x):
        return x
    return 0.0 if abs(x) < ROUNDOFF_FLOOR else float(f"{x:.{digits}g}")


def resolved(values: np.ndarray, digits: int = DIGITS) -> np.ndarray:
    """A float column at the committed precision: every number with `digits` significant digits,
    0 where it is below half the column's resolution (`column_resolution`); NaN stays NaN, -0 is 0."""
    values = np.asarray(values, float)
    half = column_resolution(values, digits) / 2
    return np.array([0.0 if abs(v) < half else significant(v, digits) for v in values.tolist()]) + 0.0


def significant_all(value, digits: int = DIGITS):
    """`significant` applied to every float in a JSON-like value (dicts, lists, numpy arrays)."""
    if isinstance(value, dict):
        return {k: significant_all(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [significant_all(v, digits) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (float, np.floating)):
        return significant(value, digits)
    return value


def resolved_table(table: "pd.DataFrame | dict", digits: int = DIGITS) -> "pd.DataFrame | dict":
    """Every float column of a table (a DataFrame or a dict of columns) `resolved`."""
    import pandas as pd

    if isinstance(table, pd.DataFrame):
        out = table.copy()
        for c in out.columns:
            if out[c].dtype.kind == "f":
                out[c] = resolved(out[c].to_numpy(), digits)
        return out
    return {k: resolved(v, digits) if np.asarray(v).dtype.kind == "f" else v for k, v in table.items()}


def table_text(table: "pd.DataFrame | dict", digits: int = DIGITS, resolutions: dict[str, float] | None = None) -> str:
    """The CSV text of a committed table: float columns `resolved` (a column named in `resolutions`
    first rounded to that resolution), each number written exactly."""
    if isinstance(table, dict) and all(np.asarray(v).dtype.kind in "fi" and np.ndim(v) == 1 for v in table.values()):
        return _numeric_csv(table, digits, resolutions)  # without loading pandas, the same text
    import pandas as pd

    frame = table.copy() if isinstance(table, pd.DataFrame) else pd.DataFrame(table)
    for name, r in (resolutions or {}).items():
        if name in frame.columns and frame[name].dtype.kind == "f":
            frame[name] = np.round(frame[name].to_numpy() / r) * r
    return resolved_table(frame, digits).to_csv(index=False, float_format=f"%.{digits}g")


def _numeric_csv(table: dict, digits: int, resolutions: dict[str, float] | None) -> str:
    """`table_text` of a dict of numeric columns, as pandas' to_csv writes it (NaN as an empty cell)."""
    columns = []
    for name, v in table.items():
        v = np.asarray(v)
        if v.dtype.kind == "i":
            columns.append([str(int(x)) for x in v.tolist()])
            continue
        if name in (resolutions or {}):
            v = np.round(v / resolutions[name]) * resolutions[name]
        columns.append(["" if x != x else f"%.{digits}g" % x for x in resolved(v, digits).tolist()])
    rows = [",".join(cells) for cells in zip(*columns)]
    return "\n".join([",".join(table)] + rows) + "\n"


def write_result_table(path: str | Path, table: "pd.DataFrame | dict", digits: int = DIGITS,
                       resolutions: dict[str, float] | None = None) -> None:
    """Write a committed table (`table_text`) unless the file there agrees with it (`write_result`)."""
    write_result(path, table_text(table, digits, resolutions), digits, resolutions)


def write_result(path: str | Path, text: str, digits: int = DIGITS, resolutions: dict[str, float] | None = None) -> None:
    """Write a committed text file atomically, unless the file there agrees with `text` (`agree`):
    then its bytes are kept."""
    from planar_robot.response import write_atomic

    path = Path(path)
    if path.is_file() and not path.is_symlink():
        try:
            old = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            old = None
        if old is not None and agree(old, text, path.suffix == ".csv", digits, resolutions):
            return
    write_atomic(path, text)


def _cells(line: str, csv: bool) -> list[str] | None:
    """The cells of a table row (a CSV line; a Markdown line starting with '|'), else None."""
    if csv:
        return line.split(",")
    if line.startswith("|"):
        return line.split("|")
    return None


def _split(text: str, csv: bool) -> list[tuple[str, list[tuple[tuple, str]]]]:
    """Per line: its template (numbers replaced by '#') and its numbers, each with the key of its
    column: (table block, cell, its header) in a table, (line, position) elsewhere."""
    out, block, header = [], 0, []
    for n, line in enumerate(text.split("\n")):
        cells = _cells(line, csv)
        if cells is None:
            block, header = block + 1, []
            numbers = [((n, k), m.group()) for k, m in enumerate(_NUMBER.finditer(line))]
            out.append((_NUMBER.sub("#", line), numbers))
            continue
        header = header or [c.strip() for c in cells]  # a table's first row names its columns
        numbers, template = [], []
        for c, cell in enumerate(cells):
            template.append(_NUMBER.sub("#", cell))
            name = header[c] if c < len(header) else ""
            numbers += [(("table", block, c, k, name), m.group()) for k, m in enumerate(_NUMBER.finditer(cell))]
        out.append(("|".join(template), numbers))
    return out


def _resolution(tokens: list[str], digits: int, at_least: float) -> Decimal:
    floor = max(Decimal(repr(ROUNDOFF_FLOOR)), Decimal(repr(float(at_least))))
    peak = max(abs(Decimal(t)) for t in tokens)
    if peak < floor:
        return floor
    return max(Decimal(10) ** (peak.adjusted() - (digits - 1)), floor)


def agree(old: str, new: str, csv: bool = False, digits: int = DIGITS,
          resolutions: dict[str, float] | None = None) -> bool:
    """Whether a regenerated text `new` says what `old` says: the same text outside the numbers,
    and every number within one resolution of its column (the module's rule, at `digits`; a
    table's column named in `resolutions` is resolved to at least that; `csv`: the whole text
    is one table)."""
    if old == new:
        return True
    a, b = _split(old, csv), _split(new, csv)
    if len(a) != len(b) or any(ta != tb or len(na) != len(nb) for (ta, na), (tb, nb) in zip(a, b)):
        return False
    tokens: dict[tuple, list[str]] = {}
    pairs: list[tuple[tuple, str, str]] = []
    for (_, na), (_, nb) in zip(a, b):
        for (key, x), (_, y) in zip(na, nb):
            tokens.setdefault(key, []).extend((x, y))
            if x != y:
                pairs.append((key, x, y))
    named = resolutions or {}
    return all(abs(Decimal(x) - Decimal(y)) <= _resolution(tokens[key], digits, named.get(key[-1], 0.0)
                                                           if key[0] == "table" else 0.0)
               for key, x, y in pairs)


def pictures_agree(old: Path, new: Path) -> bool:
    """Whether two pictures (PNG, GIF: every frame) show the same: same size and frame count, and
    at most PIXEL_FRACTION of the pixels differ by more than PIXEL_LEVELS in a channel (one frame
    of each decoded at a time)."""
    from PIL import Image, ImageSequence

    try:
        with Image.open(old) as a, Image.open(new) as b:
            if a.size != b.size or getattr(a, "n_frames", 1) != getattr(b, "n_frames", 1):
                return False
            differing = pixels = 0
            for x, y in zip(ImageSequence.Iterator(a), ImageSequence.Iterator(b)):
                x, y = (np.asarray(f.convert("RGBA"), dtype=np.int16) for f in (x, y))
                differing += int(np.count_nonzero(np.abs(x - y).max(axis=2) > PIXEL_LEVELS))
                pixels += x.shape[0] * x.shape[1]
    except (OSError, ValueError):  # not a picture (or a damaged one): it does not agree
        return False
    return differing <= PIXEL_FRACTION * pixels


def files_agree(old: str | Path, new: str | Path, digits: int = DIGITS, resolutions: dict[str, float] | None = None) -> bool:
    """Whether a regenerated result file says what the committed one says: a picture by
    `pictures_agree`, any other file by `agree` on its text (at its writer's `digits`, `resolutions`)."""
    old, new = Path(old), Path(new)
    if old.suffix.lower() in (".png", ".gif"):
        return pictures_agree(old, new)
    return agree(old.read_text(encoding="utf-8"), new.read_text(encoding="utf-8"), old.suffix == ".csv", digits,
                 resolutions)


def write_picture(tmp: str | Path, path: str | Path) -> None:
    """Move a finished picture `tmp` to `path`, unless the picture there agrees with it
    (`pictures_agree`): then the committed bytes are kept and `tmp` removed."""
    from planar_robot.response import usual_permissions

    tmp, path = Path(tmp), Path(path)
    if path.suffix.lower() in (".png", ".gif") and path.is_file() and not path.is_symlink() \
            and pictures_agree(path, tmp):
        tmp.unlink(missing_ok=True)
        return
    usual_permissions(tmp)
    os.replace(tmp, path)
