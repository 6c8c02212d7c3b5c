"""Regression tests of issue 20, items 6, 7, 10, 11 and 13 (part): one code path for run and
animate, no user file replaced, no checkout path in a result, bounded reads, clear messages."""
import textwrap
from pathlib import Path

import numpy as np
import pytest

import studies.models as models
from planar3rrr.shapes import rigid_shapes
from studies.cli import main

ROOT = Path(__file__).resolve().parent.parent


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


# --- 6: animate applies the response range check of run -----------------------------------------

THIN = "[links]\nwidth = 0.1\nheight = 0.0003\n"  # the reference leaves the range at t = 0.48 s


def test_animate_refuses_what_run_refuses_on_the_reference(tmp_path, capsys):
    scenario = write(tmp_path / "thin.toml", THIN)
    assert main(["run", str(scenario), "--model", "exudyn-ancf", "--out", str(tmp_path / "run")]) == 1
    run_error = capsys.readouterr().err
    assert "physically meaningful range" in run_error
    out = tmp_path / "robot.gif"
    assert main(["animate", str(scenario), "--model", "exudyn-ancf", "--out", str(out), "--frame-step", "0.1"]) == 1
    assert capsys.readouterr().err == run_error  # the same check, the same message
    assert not out.exists() and not list(tmp_path.glob(".robot*"))


def test_deformed_shapes_of_any_model_are_range_checked(tmp_path, monkeypatch, capsys):
    """A model whose shapes leave the range (here: a rigid one displaced by 0.1 m) is refused by
    the one check, whatever the model."""
    def exploded(scenario, joint_motion, points_per_link, progress=False):
        sh = rigid_shapes(scenario, joint_motion, points_per_link)
        errors = sh.errors.copy()
        errors[len(errors) // 2:, 0] = 0.1
        return type(sh)(sh.t, sh.points, sh.pose, errors)

    monkeypatch.setitem(models.MODELS, "exploded", models.MODELS["rigid"])
    monkeypatch.setitem(models.SHAPES, "exploded", exploded)
    scenario = write(tmp_path / "short.toml", "[trajectory]\nduration = 0.2\n")
    out = tmp_path / "robot.gif"
    assert main(["animate", str(scenario), "--model", "exploded", "--out", str(out), "--frame-step", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "exploded: left the physically meaningful range at t = 0.1 s" in err
    assert not out.exists()
