"""Design optimisation (`flex3rrr optimize`, SPEC section 12): a problem with a closed-form optimum,
the committed studies, and bad study files refused by name before anything runs."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from planar_robot.result_files import DIGITS, files_agree, significant
from planar_robot.scenario import load_scenario, read_toml, scenario_from_dict
from studies.cli import main
from studies.design import value_of, with_design
from studies.models import natural_frequencies
from studies.optimize import KKT_DIGITS, optimize
from studies.study import DEFINITIONS, ROBOTS, load_study, study_from_dict

ROOT = Path(__file__).resolve().parent.parent
PAPER_LEGS = ROBOTS / "3rrr_paper.toml"

# Every mass of the robot in its links (no lumped masses, a platform of negligible mass): the
# locked robot's modes scale with the section as a beam's, f1 = c h (Euler-Bernoulli; Timoshenko's
# correction is O((h/L)^2), 3e-4 of f1 from 2 to 6 mm), independent of the width w, while the
# moving mass is rho w h times the links' length.
LINK_MASS_ONLY = {"robot": {"lumped_mass": 0.0, "platform_mass": 1e-7, "platform_inertia": 1e-12}}


def frequency_study(f_min: float, margin: float = 0.0) -> dict:
    return {"name": "stiff_enough", "kind": "optimize", "model": "ked", "verify": "ked2", "base": LINK_MASS_ONLY,
            "optimize": {"objective": "moving_mass", "margin": margin,
                         "variables": {"links.width": [0.002, 0.004], "links.height": [0.002, 0.006]},
                         "start": {"links.height": 0.005},
                         "constraints": {"f1": {"min": f_min}}}}


@pytest.mark.slow
@pytest.mark.parametrize("margin", [0.0, 0.05])
def test_the_optimum_of_a_frequency_limit_is_the_closed_form_one(tmp_path, margin):
    """min rho w h L s.t. f1 >= f_min: w at its lower bound, h = f_min / c (c from one model run
    at another section); the frequency constraint and the width bound active, KKT met. With a
    margin the model holds f1 >= f_min (1 + margin)."""
    f_min = 30.0
    h0 = 0.004
    c = natural_frequencies("ked", scenario_from_dict({**LINK_MASS_ONLY, "links": {"height": h0}}), 0.0, 1)[0] / h0
    study = study_from_dict(frequency_study(f_min, margin))
    f_min *= 1 + margin  # what the model holds
    outcome, _ = optimize(study, cache=tmp_path, jobs=1, progress=False)
    s = outcome.optimum
    # without a margin the optimum lies on the limit, which ked2 (the same linear modes) then meets or
    # misses by round-off: f1 = 30.000000001 under the default OpenBLAS kernels here, 29.999999996
    # under OPENBLAS_CORETYPE=Prescott; the margin's check below (0 within 1e-6 %) holds either way
    assert s.converged and (outcome.verified or margin == 0.0)
    assert s.values["links.width"] == pytest.approx(0.002, rel=1e-9)
    assert s.values["links.height"] == pytest.approx(f_min / c, rel=2e-4)
    assert s.measures["f1"] == pytest.approx(f_min, rel=1e-5)
    assert "f1 >= 30" in s.kkt["active"] and "links.width = 0.002 (lower bound)" in s.kkt["active"]
    assert min(s.kkt["multipliers"]) > 0 and s.kkt["residual"] < 1e-6
    # relaxing the frequency limit (a lower one) lets the mass fall: d mass / d f_min > 0, and it is
    # the mass's own slope along h* = f_min / c
    rho_length = 7800.0 * 6 * 0.2
    assert s.kkt["sensitivities"]["f1 >= 30"] == pytest.approx(rho_length * 0.002 / c * (1 + margin), rel=1e-3)
    assert outcome.verification.set_index("measure").loc["f1", "margin_ked2_percent"] == pytest.approx(
        100 * margin, rel=1e-3, abs=1e-6)


def test_an_optimisation_from_an_infeasible_start_finds_the_closed_form_optimum(tmp_path):
    """The usual case: the start (the lightest section) violates the frequency limit; SLSQP starts
    there and ends at the optimum of a feasible start (min rho w h L s.t. f1 >= f_min)."""
    h0 = 0.004
    c = natural_frequencies("ked", scenario_from_dict({**LINK_MASS_ONLY, "links": {"height": h0}}), 0.0, 1)[0] / h0
    raw = frequency_study(30.0)
    raw["optimize"]["start"] = {"links.height": 0.002, "links.width": 0.003}
    assert c * 0.002 < 30.0  # the start violates f1 >= 30
    outcome, _ = optimize(study_from_dict(raw), cache=tmp_path, jobs=1, progress=False)
    s = outcome.optimum
    assert s.converged and outcome.verified
    assert s.values["links.width"] == pytest.approx(0.002, rel=1e-9)
    assert s.values["links.height"] == pytest.approx(30.0 / c, rel=2e-4)


def test_a_design_sets_one_leg_or_every_leg_and_fills_the_defaults():
    raw = read_toml(PAPER_LEGS)
    one = with_design(raw, {"robot.legs.2.heights.1": 0.005})
    assert [leg.get("heights") for leg in one["robot"]["legs"]] == [None, [0.005, 0.003], None]
    every = with_design({**raw, "links": {"width": 0.004}}, {"robot.legs.*.widths.2": 0.0025, "links.height": 0.0041})
    assert [leg["widths"] for leg in every["robot"]["legs"]] == [[0.004, 0.0025]] * 3
    assert value_of(every, "robot.legs.*.widths.2") == 0.0025 and value_of(every, "links.height") == 0.0041
    assert "widths" not in raw["robot"]["legs"][0]  # the base is not changed
    scenario = scenario_from_dict(every)
    assert [leg.links[1].width for leg in scenario.robot.legs] == [0.0025] * 3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["18_lightest_links.toml"])
def test_the_committed_optimum_is_reproduced_and_holds_in_the_reference(tmp_path, name):
    """The committed study rerun from an empty cache writes files that agree with the committed ones
    (within the results' tolerance, planar_robot.result_files: the optimiser's path moves with the
    CPU's last bits, the files' numbers by at most one unit); its optimum and every Pareto point
    satisfy each constraint in exudyn-ancf."""
    study = load_study(DEFINITIONS / name)
    assert main(["optimize", str(DEFINITIONS / name), "--out", str(tmp_path / "out"), "--cache",
                 str(tmp_path / "cache"), "--quiet"]) == 0
    committed = ROOT / "results" / study.name
    # not history.csv: the optimiser's path is machine-dependent and not committed (.gitignore)
    assert (tmp_path / "out" / "history.csv").exists()
    for f in ("optimum.toml", "verification.csv", "pareto.csv", "summary.md"):
        assert files_agree(committed / f, tmp_path / "out" / f, KKT_DIGITS if f == "summary.md" else DIGITS), f
    checked = pd.read_csv(committed / "verification.csv", keep_default_na=False)
    limits = checked[checked.limit != ""]
    assert len(limits) >= 3 and (limits.holds == "yes").all()
    pareto = pd.read_csv(committed / "pareto.csv")
    assert (pareto.status == "converged").all()
    assert np.all(np.diff(pareto["moving_mass_ked2"]) > 0)  # a tighter error limit costs mass
    optimum = load_scenario(committed / "optimum.toml")  # runs as it is: the base with the optimum
    assert optimum.links.width == pytest.approx(pareto.loc[0, "links.width"], rel=1e-5)  # both at 6 digits


def test_the_apart_study_frees_active_and_passive_links_separately():
    study = load_study(DEFINITIONS / "19_lightest_links_apart.toml")
    committed = pd.read_csv(ROOT / "results" / study.name / "verification.csv", keep_default_na=False)
    assert (committed[committed.limit != ""].holds == "yes").all()
    optimum = load_scenario(ROOT / "results" / study.name / "optimum.toml")
    active, passive = optimum.robot.legs[0].links
    assert all(leg.links[0] == active and leg.links[1] == passive for leg in optimum.robot.legs)
    single = pd.read_csv(ROOT / "results" / "lightest_links" / "verification.csv")
    apart = committed[committed.point == "optimum"].set_index("measure")["ked2"].astype(float)
    # two sections can do no worse than one: the one-section optimum is a design of the apart problem
    assert apart["moving_mass"] <= single.set_index(["point", "measure"]).loc[("optimum", "moving_mass"), "ked2"]


def _study_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


GOOD = """name = "s"
kind = "optimize"
[optimize]
objective = "moving_mass"
[optimize.variables]
"links.width" = [0.002, 0.006]
"links.height" = [0.002, 0.006]
[optimize.start]
"links.height" = 0.005
[optimize.constraints]
peak_dx = 0.002
"""


@pytest.mark.parametrize("change, named", [
    (('"links.width" = [0.002, 0.006]', '"trajectory.kind" = [0.002, 0.006]'), "trajectory.kind"),
    (('"links.width" = [0.002, 0.006]', '"discretization.elements_per_link" = [2, 8]'),
     "discretization.elements_per_link"),
    (('"links.width" = [0.002, 0.006]', '"links.widht" = [0.002, 0.006]'), "links.widht"),
    (('"links.width" = [0.002, 0.006]', '"robot.legs.*.branch" = [-1, 1]'), "robot.legs.*.branch"),
    (('"links.width" = [0.002, 0.006]', '"links.width" = [0.006, 0.002]'), "links.width"),
    (('objective = "moving_mass"', 'objective = "lightness"'), "optimize.objective"),
    (("peak_dx = 0.002", "peak_dz = 0.002"), "peak_dz"),
    (("peak_dx = 0.002", "peak_dx = -0.002"), "optimize.constraints.peak_dx"),
    (('"links.height" = 0.005', '"links.height" = 0.007'), "links.height"),
    (('"links.width" = [0.002, 0.006]', '"discretization.time_step" = [1e-4, 5e-4]'),
     "'discretization.time_step' cannot vary continuously"),  # a whole fraction of the output step
    (('"links.width" = [0.002, 0.006]', '"links.youngs_modulus" = [2e11, 3e12]'),
     "exudyn-ancf (the verify model) cannot run the design at 'links.youngs_modulus' = 3000000000000.0"),
    (("[optimize]", "[optimize]\nmax_iterations = 9223372036854775808"), "optimize.max_iterations"),
    (("[optimize]", "[optimize]\nmax_iterations = 10001"), "optimize.max_iterations"),
    (('kind = "optimize"', 'kind = "optimize"\nmodels = ["ked"]'), "'models'"),
    (('kind = "optimize"', 'kind = "optimize"\nmodel = "kedd"'), "model = 'kedd'"),
    (('kind = "optimize"', 'kind = "optimize"\n[base.discretization]\nelements_per_link = 100000'), "elements_per_link = 100000"),
])
def test_a_bad_optimize_study_exits_2_naming_the_key(tmp_path, capsys, change, named):
    old, new = change
    assert old in GOOD
    path = _study_file(tmp_path, GOOD.replace(old, new))
    out = tmp_path / "out"
    assert main(["optimize", str(path), "--out", str(out), "--cache", str(tmp_path / "cache"), "--quiet"]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())  # nothing written
    assert not (tmp_path / "cache").exists()  # nothing ran


def test_optimize_keys_in_another_kind_of_study_are_refused(tmp_path, capsys):
    path = _study_file(tmp_path, 'name = "s"\nmodels = ["ked"]\nverify = "exudyn-ancf"\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "'verify' is a key of an optimize study" in capsys.readouterr().err


STOPPED_SHORT = """name = "stiff_enough"
kind = "optimize"
model = "ked"
verify = "ked2"
[base.robot]
lumped_mass = 0.0
platform_mass = 1e-7
platform_inertia = 1e-12
[optimize]
objective = "moving_mass"
margin = 0.0
max_iterations = 1
[optimize.variables]
"links.width" = [0.002, 0.004]
"links.height" = [0.002, 0.006]
[optimize.start]
"links.height" = 0.005
[optimize.constraints]
f1 = { min = 30.0 }
"""


@pytest.mark.slow
def test_an_optimum_the_verification_refutes_exits_3_naming_the_limit(tmp_path, capsys):
    """No margin: the optimum sits on the limit in the model in the loop (here the Exudyn reference),
    and the verify model (ked, whose f1 is 0.02 % lower here) puts it just outside."""
    text = STOPPED_SHORT.replace("max_iterations = 1\n", "").replace('model = "ked"\nverify = "ked2"',
                                                                     'model = "exudyn-ancf"\nverify = "ked"')
    out = tmp_path / "out"
    assert main(["optimize", str(_study_file(tmp_path, text)), "--out", str(out), "--cache", str(tmp_path / "cache"),
                 "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "optimum: f1 = " in err and "in ked violates >= 30" in err
    table = pd.read_csv(out / "verification.csv", keep_default_na=False)
    assert list(table[table.measure == "f1"].holds) == ["no"]


def test_an_optimisation_stopped_short_exits_3_with_its_best_point_written(tmp_path, capsys):
    path = _study_file(tmp_path, STOPPED_SHORT)
    out = tmp_path / "out"
    assert main(["optimize", str(path), "--out", str(out), "--cache", str(tmp_path / "cache"), "--quiet"]) == 3
    assert "Iteration limit reached" in capsys.readouterr().err
    assert (out / "optimum.toml").exists() and (out / "history.csv").exists()
    assert "did not converge" in (out / "summary.md").read_text()
    best = load_scenario(out / "optimum.toml")
    assert natural_frequencies("ked", best, 0.0, 1)[0] >= 30.0 * (1 - 1e-6)  # a feasible point
    # what made it: the study's resolved base scenario and the models (studies.provenance)
    study = load_study(path)
    assert tomllib.loads((out / "provenance.toml").read_text())["study"] == {
        "name": study.name, "kind": "optimize", "models": ["ked", "ked2"], "model": "ked", "verify": "ked2",
        "scenario": "scenario.toml"}
    assert load_scenario(out / "scenario.toml") == study.scenario(study.cases[0])


def test_the_python_api_runs_an_optimize_study_and_refuses_another_kind(tmp_path):
    import flex3rrr as fx

    outcome = fx.optimize(frequency_study(25.0, margin=0.01), out=tmp_path / "out", jobs=1, cache=tmp_path / "cache")
    assert outcome.ok and outcome.optimum.measures["f1"] == pytest.approx(25.25, rel=1e-5)
    # optimum.toml holds the optimum at the committed results' precision (planar_robot.result_files)
    assert load_scenario(tmp_path / "out" / "optimum.toml").links.height == significant(
        outcome.optimum.values["links.height"])
    with pytest.raises(fx.StudyError, match="kind = 'response'"):
        fx.optimize({"name": "s", "models": ["ked"]}, out=tmp_path / "other")


def test_the_measures_of_a_design_are_those_of_its_run(tmp_path):
    """Each response measure of the evaluator against the model's own response of the same design
    (the strain gauges kept in the cache when a gauge measure is asked)."""
    from studies.models import run_model
    from studies.optimize import Evaluator

    raw = {"name": "s", "kind": "optimize", "base": {"links": {"height": 0.005}},
           "optimize": {"objective": "peak_position", "variables": {"links.width": [0.002, 0.006]},
                        "constraints": {"peak_strain": 1.0, "peak_deflection": 1.0, "peak_tau": 100.0,
                                        "rms_position": 1.0, "peak_dphi": 1.0}}}
    study = study_from_dict(raw)
    x = np.array([0.0035])
    found = Evaluator(study, study.problem, tmp_path, jobs=1).evaluate([x], "start")[0]
    r = run_model("ked2", scenario_from_dict({"links": {"height": 0.005, "width": 0.0035}}))
    position = np.hypot(r.dx, r.dy)  # rel 1e-9: the cache's response.csv keeps 11 digits
    assert found["peak_position"] == pytest.approx(position.max(), rel=1e-9)
    assert found["rms_position"] == pytest.approx(np.sqrt(np.mean(position ** 2)), rel=1e-9)
    assert found["peak_dphi"] == pytest.approx(np.abs(r.dphi).max(), rel=1e-9)
    assert found["peak_tau"] == pytest.approx(np.abs(r.tau).max(), rel=1e-9)
    assert found["peak_strain"] == pytest.approx(max(np.abs(v).max() for k, v in r.gauges.items()
                                                     if k.startswith("eps_")), rel=1e-9)
    assert found["peak_deflection"] == pytest.approx(max(np.abs(v).max() for k, v in r.gauges.items()
                                                         if k.startswith("w_")), rel=1e-9)


@pytest.mark.slow
def test_an_interrupted_optimisation_exits_130_writing_nothing_and_resumes_from_the_cache(tmp_path):
    """Ctrl-C after the first iteration (waiting for its progress line, not for a time): exit 130,
    no output folder; the designs run before it are cached, so a rerun starts from them."""
    import signal
    import subprocess
    import sys

    out, cache = tmp_path / "out", tmp_path / "cache"
    command = [sys.executable, "-m", "studies", "optimize", str(DEFINITIONS / "18_lightest_links.toml"),
               "--out", str(out), "--cache", str(cache)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    for line in process.stderr:
        if "iteration 1:" in line:
            process.send_signal(signal.SIGINT)
            break
    rest = process.stderr.read()
    assert process.wait() == 130 and "a rerun resumes from the cache" in rest
    assert not out.exists()
    assert len([e for e in cache.iterdir() if (e / "meta.json").exists()]) >= 3  # the start and its gradient


@pytest.mark.slow
@pytest.mark.parametrize("name", ["summary.md", "history.csv", "history.png", "optimum.toml"])
def test_optimize_never_replaces_a_users_own_files(tmp_path, capsys, name):
    """An --out folder holding a user's file of one of the names optimize writes is refused before
    anything runs (exit 2), the file untouched; an earlier optimisation's folder is rewritten."""
    path, cache = _study_file(tmp_path, STOPPED_SHORT), tmp_path / "cache"
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("[links]\nwidth = 0.003\n")  # a user's own (a scenario of theirs, notes, ...)
    assert main(["optimize", str(path), "--out", str(out), "--cache", str(cache), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: it holds {name}, which flex3rrr optimize did not write" in err
    assert (out / name).read_text() == "[links]\nwidth = 0.003\n" and list(out.iterdir()) == [out / name]
    assert not cache.exists()  # nothing ran
    (out / name).unlink()
    for _ in range(2):  # the second run replaces the first's files: they are its own
        assert main(["optimize", str(path), "--out", str(out), "--cache", str(cache), "--quiet"]) == 3
    assert "did not converge" in (out / "summary.md").read_text()
