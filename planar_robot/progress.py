"""Progress bars: tqdm's notebook display (a widget) inside a Jupyter notebook, its text bar on a
terminal, none elsewhere (a pipe, a log file, CI) unless asked for. Every bar of the project is
made here, so that a notebook shows them all the same way. tqdm is imported only when a bar is
made (a `run` of the cheap models loads none of it)."""
from __future__ import annotations

import sys
from typing import Any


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
    return bar_class()(iterable, disable=not show, **options)
