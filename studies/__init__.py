"""Studies: the command line, the model registry, the sweep runner, metrics, tables, plots, reports.

`import studies` also gives the Python API (`studies.api`): load or build a scenario, run any model
by name, compare two responses, run a study."""
from studies.api import *  # noqa: F401,F403 (the API is the package's namespace)
from studies.api import __all__  # noqa: F401
