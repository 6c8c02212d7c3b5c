"""Study files: a base scenario, a sweep of its values, the models to run, the reference.

A study is TOML data (the standard ones are in `studies/definitions/`):

    name = "speed"                       # results go to results/<name>/
    title = "Speed: where KED breaks down"
    models = ["ked", "exudyn-ancf"]
    reference = "exudyn-ancf"            # discrepancies of the other models against this one
    x = "trajectory.frequency"           # optional: the abscissa of the plots
    [base]                               # scenario values (sections as in a scenario file)
    trajectory = { duration = 1.5 }
    [sweep.grid]                         # every combination ...
    "trajectory.frequency" = [0.5, 1.0, 2.0]
    # [sweep.zip]                        # ... or values taken together (equal lengths) ...
    # [[sweep.case]]                     # ... or explicit cases: label = "...", values = { ... }

A study changes scenario values only; every case is validated before any simulation starts.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planar3rrr.scenario import (SCHEMA, Scenario, ScenarioError, merge_values, read_toml, resolve_files,
                                 scenario_from_dict)
from studies.models import MODELS

STUDY_KEYS = {"name", "title", "description", "models", "reference", "x", "base", "sweep", "kind", "options"}
# study kinds and the options each takes
KINDS = {
    "response": {"self_convergence", "histories"},
    "frequencies": {"times", "count"},
    "inverse": {"methods", "inverse_models", "tolerance", "max_iterations", "cutoff_ratio", "relaxation",
                "extension", "spacing", "max_correction", "time_step"},
}


class StudyError(ValueError):
    """The study file is malformed (unknown key, unknown model or parameter, ...)."""


@dataclass(frozen=True)
class Case:
    """One point of the sweep: its label and the dotted scenario values it changes."""

    label: str
    values: dict[str, Any]


@dataclass(frozen=True)
class Study:
    name: str
    title: str
    description: str
    kind: str
    models: list[str]
    reference: str | None
    x: str | None
    base: dict[str, dict[str, Any]]
    cases: list[Case]
    options: dict[str, Any] = field(default_factory=dict)

    def raw(self, case: Case) -> dict[str, dict[str, Any]]:
        """The scenario mapping of one case: the base with the case's dotted values set."""
        return merge_values(self.base, case.values)

    def scenario(self, case: Case) -> Scenario:
        """The validated scenario of one case (raises ScenarioError)."""
        return scenario_from_dict(self.raw(case))

    @property
    def parameters(self) -> list[str]:
        seen: dict[str, None] = {}
        for c in self.cases:
            seen.update(dict.fromkeys(c.values))
        return list(seen)


def _check_parameter(name: str) -> None:
    section, _, key = name.partition(".")
    if section not in SCHEMA or key not in SCHEMA[section]:
        raise StudyError(f"unknown scenario parameter '{name}' in the sweep")


def _label(values: dict[str, Any]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in values.items()) or "base"


def _cases(sweep: dict[str, Any]) -> list[Case]:
    unknown = set(sweep) - {"grid", "zip", "case"}
    if unknown:
        raise StudyError(f"unknown sweep form(s) {sorted(unknown)}; use grid, zip or case")
    if len([k for k in ("grid", "zip", "case") if k in sweep]) > 1:
        raise StudyError("a sweep is one of grid, zip or case")
    if "grid" in sweep:
        names = list(sweep["grid"])
        for n in names:
            _check_parameter(n)
        combos = itertools.product(*(sweep["grid"][n] for n in names))
        return [Case(_label(v), v) for v in (dict(zip(names, c)) for c in combos)]
    if "zip" in sweep:
        names = list(sweep["zip"])
        for n in names:
            _check_parameter(n)
        lengths = {len(sweep["zip"][n]) for n in names}
        if len(lengths) != 1:
            raise StudyError(f"sweep.zip lists have different lengths {sorted(lengths)}")
        return [Case(_label(v), v) for v in (dict(zip(names, c)) for c in zip(*sweep["zip"].values()))]
    if "case" in sweep:
        cases = []
        for entry in sweep["case"]:
            if set(entry) - {"label", "values"}:
                raise StudyError(f"sweep.case entries take label and values, not {sorted(set(entry) - {'label', 'values'})}")
            values = dict(entry.get("values", {}))
            for n in values:
                _check_parameter(n)
            cases.append(Case(entry.get("label", _label(values)), values))
        labels = [c.label for c in cases]
        if len(set(labels)) != len(labels):
            raise StudyError("sweep.case labels must be unique")
        return cases
    return [Case("base", {})]


def study_from_dict(raw: dict[str, Any], default_name: str = "study") -> Study:
    unknown = set(raw) - STUDY_KEYS
    if unknown:
        raise StudyError(f"unknown study key(s) {sorted(unknown)}; known: {sorted(STUDY_KEYS)}")
    kind = raw.get("kind", "response")
    if kind not in KINDS:
        raise StudyError(f"kind = {kind!r}: must be one of {sorted(KINDS)}")
    models = list(raw.get("models", ["ked", "exudyn-ancf"]))
    for m in models:
        if m not in MODELS:
            raise StudyError(f"unknown model '{m}'; known: {', '.join(MODELS)}")
    reference = raw.get("reference", "exudyn-ancf" if "exudyn-ancf" in models else None)
    if reference is not None and reference not in models:
        raise StudyError(f"reference '{reference}' is not among the models {models}")
    base = raw.get("base", {})
    try:
        scenario_from_dict(base, check_motion=False)
    except ScenarioError as err:
        raise StudyError(f"base scenario: {err}") from None
    options = dict(raw.get("options", {}))
    if set(options) - KINDS[kind]:
        raise StudyError(f"unknown option(s) {sorted(set(options) - KINDS[kind])} for a {kind} study; "
                         f"known: {sorted(KINDS[kind])}")
    x = raw.get("x")
    if x is not None:
        _check_parameter(x)
    study = Study(
        name=raw.get("name", default_name), title=raw.get("title", raw.get("name", default_name)),
        description=raw.get("description", ""), kind=kind, models=models, reference=reference,
        x=x, base=base, cases=_cases(raw.get("sweep", {})), options=options,
    )
    return study


def _resolve_study_files(raw: dict[str, Any], folder: Path) -> dict[str, Any]:
    """A study whose relative `trajectory.file` values (base or sweep) are relative to `folder`."""
    def absolute(v: Any) -> Any:
        if isinstance(v, list):
            return [absolute(x) for x in v]
        return str((folder / v).resolve()) if isinstance(v, str) else v

    out = dict(raw)
    if isinstance(raw.get("base"), dict):
        out["base"] = resolve_files(raw["base"], folder)
    sweep = raw.get("sweep")
    if isinstance(sweep, dict):
        out["sweep"] = dict(sweep)
        for form in ("grid", "zip"):
            if isinstance(sweep.get(form), dict) and "trajectory.file" in sweep[form]:
                out["sweep"][form] = {**sweep[form], "trajectory.file": absolute(sweep[form]["trajectory.file"])}
        if isinstance(sweep.get("case"), list):
            out["sweep"]["case"] = [
                {**c, "values": {**c["values"], "trajectory.file": absolute(c["values"]["trajectory.file"])}}
                if isinstance(c, dict) and isinstance(c.get("values"), dict) and "trajectory.file" in c["values"] else c
                for c in sweep["case"]]
    return out


def load_study(path: str | Path) -> Study:
    """Read a study file; a relative `trajectory.file` in it is relative to the study file."""
    raw = read_toml(path, "study", StudyError)
    return study_from_dict(_resolve_study_files(raw, Path(path).parent), default_name=Path(path).stem)


DEFINITIONS = Path(__file__).parent / "definitions"


def standard_studies() -> list[Path]:
    """The standard study files, in the order the report lists them."""
    return sorted(DEFINITIONS.glob("*.toml"))
