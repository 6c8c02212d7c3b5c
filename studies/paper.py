"""The paper reproduction (the README's main job): the paper case on every model available,
written to results/paper/."""
from __future__ import annotations

from pathlib import Path

from planar3rrr import paper_case
from studies.models import run_model

MODELS = ["rigid"]


def reproduce(results: Path) -> None:
    scenario = paper_case()
    out = results / "paper"
    for model in MODELS:
        run_model(model, scenario).write_csv(out / f"response_{model}.csv")
        print(f"wrote {out / f'response_{model}.csv'}")
