"""Progress bars on stderr, and the warning lines written while one is shown.

A bar redraws its line in place; a line written to stderr meanwhile lands inside it. So while a bar
of `progress_bar` is open, Python warnings are written above it (tqdm.write clears the bar, writes
the line, redraws the bar), and so is every `note` (the project's own "warning: ..." lines). A pool
worker cannot write above its parent's bar: within `relayed_warnings` a task's warnings and notes
are collected as lines, which the parent then `note`s.
"""
from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

_RELAYED: list[list[str]] = []  # the open `relayed_warnings` blocks' lines, innermost last


def note(message: str) -> None:
    """"warning: <message>" on stderr, above any open progress bar (or relayed to the parent)."""
    line = message if message.startswith("warning: ") else f"warning: {message}"
    if _RELAYED:
        _RELAYED[-1].append(line)
    else:
        from tqdm import tqdm

        tqdm.write(line, file=sys.stderr)


@cache
def _bar_class() -> type:
    from tqdm import tqdm  # here: a command without a bar does not load it

    class Bar(tqdm):
        """A tqdm bar that, while shown, writes Python warnings above its line."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._shown = None
            if not self.disable:
                self._shown, warnings.showwarning = warnings.showwarning, self._show

        def _show(self, message, category, filename, lineno, file=None, line=None) -> None:
            self.write(warnings.formatwarning(message, category, filename, lineno, line).rstrip("\n"),
                       file=sys.stderr)

        def close(self) -> None:
            if self._shown is not None and warnings.showwarning == self._show:  # not another bar's since
                warnings.showwarning = self._shown
            self._shown = None
            super().close()

    return Bar


def progress_bar(iterable: Any = None, **kwargs: Any) -> Any:
    """A tqdm bar on stderr that writes warnings above itself while shown (tqdm's keywords: total,
    desc, unit, disable, delay, leave, ...)."""
    return _bar_class()(iterable, file=sys.stderr, **kwargs)


@contextmanager
def relayed_warnings() -> Iterator[list[str]]:
    """Within the block (a task in a pool worker), warnings and notes are collected as lines into
    the list it gives, not written."""
    lines: list[str] = []
    _RELAYED.append(lines)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            yield lines
    finally:
        _RELAYED.pop()
    lines += [warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line).rstrip("\n")
              for w in caught]
