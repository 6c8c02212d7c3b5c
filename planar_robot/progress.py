"""Progress bars: tqdm's notebook display (a widget) inside a Jupyter notebook, its text bar on a
terminal, none elsewhere (a pipe, a log file, CI) unless asked for. Every bar of the project is
made here, so that a notebook shows them all the same way. tqdm is imported only when a bar is
made (a `run` of the cheap models loads none of it).

While a bar is shown, a line written to stderr lands inside its line: so Python warnings are
written above it (tqdm.write clears the bar, writes the line, redraws the bar), and so is every
`note` (the project's own "warning: ..." lines). A pool worker cannot write above its parent's
bar: within `relayed_warnings` a task's warnings and notes are collected as lines, which the parent
then `note`s."""
from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

_RELAYED: list[list[str]] = []  # the open `relayed_warnings` blocks' lines, innermost last


def in_notebook() -> bool:
    """True inside a Jupyter kernel (IPython's kernel app), not in a plain or IPython terminal."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
        return shell is not None and "IPKernelApp" in shell.config
    except Exception:  # an IPython too old or too odd to ask: not a notebook we can draw in
        return False


def interactive() -> bool:
    """Someone watches: a notebook, or stderr is a terminal."""
    return in_notebook() or sys.stderr.isatty()


def bar_class() -> type:
    """tqdm's notebook bar in a notebook with ipywidgets (what draws it), else its text bar."""
    if in_notebook():
        from tqdm import notebook

        if notebook.IProgress is not None:
            return notebook.tqdm
    from tqdm.std import tqdm

    return tqdm


def progress_bar(iterable: Any = None, *, enabled: bool | None = None, **options: Any) -> Any:
    """A tqdm bar (`bar_class`) on stderr; `enabled` None: shown when `interactive()`."""
    show = interactive() if enabled is None else bool(enabled)
    options.setdefault("file", sys.stderr)
    return _writing_warnings_above(bar_class())(iterable, disable=not show, **options)


@cache
def _writing_warnings_above(cls: type) -> type:
    """The bar class `cls` made to write Python warnings above its line while it is shown."""

    class Bar(cls):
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

    Bar.__name__ = Bar.__qualname__ = cls.__name__
    return Bar


def note(message: str) -> None:
    """"warning: <message>" on stderr, above any open progress bar (or relayed to the parent)."""
    line = message if message.startswith("warning: ") else f"warning: {message}"
    if _RELAYED:
        _RELAYED[-1].append(line)
    else:
        from tqdm import tqdm

        tqdm.write(line, file=sys.stderr)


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
