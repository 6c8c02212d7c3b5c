"""Bounded reads of input files: scenario and study TOML files, pose tables, joint-motion files.

Every input file is read by `read_input`: it must be a regular file (a FIFO would block the read,
a device such as /dev/zero never ends it; both are refused), no larger than the limit of its kind,
and it is read with one bounded read of at most that many bytes (so a file that grows while it is
read cannot exceed it either). Each refusal is an input error naming the file and the limit.

Limits (far above any real input, far below what would strain memory):
- `MAX_TOML_BYTES`: scenario and study files, 1 MiB (the largest standard study is 3 KB);
- `MAX_TABLE_BYTES` and `MAX_TABLE_ROWS`: pose tables and joint-motion files, 32 MiB and 250,000
  rows (e.g. 250 s sampled every 1 ms). Parsing and fitting a table takes about `TABLE_ROW_BYTES`
  a row (measured: 1.7-2.2 KiB for a pose table, the pandas strings and the quintic spline), so the
  largest table accepted needs about 0.5 GiB, an eighth of `planar_robot.limits.MEMORY_LIMIT`. The
  rows are counted on the bytes read, before any parsing;
- `MAX_TABLE_COLUMNS`: the fields of any line of a table, 64 (a table has t and one column per
  coordinate: 4). pandas parses a wide line in time that grows faster than its width (measured: a
  header of 4,000 repeated names 0.5 s, rows of 200,000 fields 99 s), so the fields are counted on
  the bytes too, line by line, before any parsing.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

MIB = 2**20
MAX_TOML_BYTES = 1 * MIB
MAX_TABLE_BYTES = 32 * MIB
MAX_TABLE_ROWS = 250_000
MAX_TABLE_COLUMNS = 64
TABLE_ROW_BYTES = 2048


def _size(n: int) -> str:
    return f"{n / MIB:.3g} MiB" if n >= MIB else f"{n} bytes"


def read_input(path: str | Path, what: str, max_bytes: int, error: type[Exception]) -> bytes:
    """The bytes of the input file `path` (`what`: "scenario file", "pose table", ...); `error`
    (naming the file) if it is missing, a folder, not a regular file, or larger than max_bytes."""
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO without a writer returns at once (and is then refused)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise error(f"{what} {path}: is a folder, not a file") from None
    except OSError as err:
        raise error(f"{what} {path}: cannot be read ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"{what} {path}: is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "a device" if
                    stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "a socket" if
                    stat.S_ISSOCK(info.st_mode) else "not a regular file")
            raise error(f"{what} {path}: is {kind}, not a regular file; give a file")
        if info.st_size > max_bytes:
            raise error(f"{what} {path}: is {info.st_size} bytes, more than the {max_bytes} bytes "
                        f"({_size(max_bytes)}) allowed")
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as err:
        raise error(f"{what} {path}: cannot be read ({err.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise error(f"{what} {path}: more than the {max_bytes} bytes ({_size(max_bytes)}) allowed (it grew "
                    "while it was read)")
    return data


def read_table_bytes(path: str | Path, what: str, error: type[Exception]) -> bytes:
    """The bytes of a CSV table (`read_input` with MAX_TABLE_BYTES), refused (`error`) above
    MAX_TABLE_ROWS rows or with a line of more than MAX_TABLE_COLUMNS fields, counted before any
    parsing."""
    data = read_input(path, what, MAX_TABLE_BYTES, error)
    breaks = max(data.count(b"\n"), data.count(b"\r"))  # lines end in LF, CRLF or CR alone
    rows = breaks + (0 if data.endswith((b"\n", b"\r")) or not data else 1) - 1  # without the header
    if rows > MAX_TABLE_ROWS:
        raise error(f"{what} {path}: {rows} rows, more than the {MAX_TABLE_ROWS} allowed (parsing takes "
                    f"about {TABLE_ROW_BYTES} bytes a row: {rows * TABLE_ROW_BYTES / 2**30:.2g} GiB); sample it "
                    "more coarsely")
    for number, line in enumerate(data.splitlines(), 1):
        # a line of more fields is longer than MAX_TABLE_COLUMNS: the count only for those
        if len(line) > MAX_TABLE_COLUMNS and line.count(b",") >= MAX_TABLE_COLUMNS:
            raise error(f"{what} {path}: line {number} has {line.count(b',') + 1} fields (comma-separated), more "
                        f"than the {MAX_TABLE_COLUMNS} allowed; the table has t and one column per coordinate")
    return data
