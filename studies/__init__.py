"""Studies: the command line, the model registry, the sweep runner, metrics, tables, plots, reports."""
