"""Scenario files: defaults, and every bad input refused before any run, naming key or instant,
by the command line with a non-zero exit and no output file."""
import numpy as np
import pytest

from planar_robot import ScenarioError, load_scenario, paper_case
from planar_robot.kinematics import unit
from studies.cli import main


def test_empty_file_is_the_paper_case(tmp_path):
    f = tmp_path / "empty.toml"
    f.write_text("")
    s = load_scenario(f)
    assert s.to_dict() == paper_case().to_dict()
    assert s.robot.platform_inertia == pytest.approx(0.1 * 0.042**2 / 12)
    assert s.links.shear_coefficient == pytest.approx(10 * 1.3 / (12 + 3.3))
    assert len(s.output_times()) == 1501 and s.output_times()[-1] == pytest.approx(1.5)


def serial_singular_start():
    """A start where chain 1 is stretched to 0.3999 of its 0.4 m reach (links nearly aligned)."""
    r = paper_case().robot
    vertex = r.base_joints[0] + 0.3999 * unit(np.radians(30.0))
    return (vertex - r.platform_vertices_local[0]).tolist()


BAD = [
    ("[robot]\nfoo = 1\n", "robot.foo"),
    ("[robots]\n", "robots"),
    ("[links]\nwidth = 'thin'\n", "links.width"),
    ("[links]\nwidth = 0.0\n", "links.width"),
    ("[robot]\nactive_length = -0.2\n", "robot.active_length"),
    ("[robot]\nplatform_mass = 0\n", "robot.platform_mass"),
    ("[links]\nyoungs_modulus = -1.0\n", "links.youngs_modulus"),
    ("[discretization]\ntime_step = 0\n", "discretization.time_step"),
    ("[discretization]\nelements_per_link = 2.5\n", "discretization.elements_per_link"),
    ("[links]\npoisson_ratio = 0.5\n", "links.poisson_ratio"),
    ("[robot]\nelbow_branches = [1, 0, 1]\n", "robot.elbow_branches"),
    ("[robot]\nbase_joints = [[0, 0], [1, 1]]\n", "robot.base_joints"),
    ("[discretization]\noutput_step = 1.5e-4\n", "discretization.output_step"),
    ("[trajectory]\nduration = 1.0005\n", "trajectory.duration"),
    ("[trajectory]\nkind = 'square'\n", "trajectory.kind"),
    ("[trajectory]\nstart = [0.0, 0.5]\n", "unreachable at t = 0 s"),
    # found by the waypoint fuzz test: a segment below the output step is a jump, not a motion;
    # a cycle too long for any run overflowed the memory estimate (OverflowError: exit 1)
    ("[trajectory]\nkind = 'point_to_point'\nwaypoints = [[0, 0.15, 0], [0, 0.14, 0]]\nsegment_times = [1e-9]\n",
     "trajectory.segment_times"),
    ("[trajectory]\nkind = 'point_to_point'\nwaypoints = [[0, 0.15625, 0], [0, 0.15625, 0]]\nsegment_times = [0.05]\n"
     "dwell = 3.3045829684969043e+302\n", "trajectory.duration"),
    ("[trajectory]\nkind = 'point_to_point'\nwaypoints = [[0, 0.15, 0], [0, 0.14, 0]]\nsegment_times = [1e308]\n"
     "dwell = 1e308\n", "trajectory.duration"),
    ("[trajectory]\nstart = {start}\nradius = 0.0\n", "serial singularity at t = 0 s"),
    ("[trajectory]\nstart = [0.007, 0.045]\nradius = 0.0\norientation_amplitude = 1.45\nduration = 0.6\n",
     "parallel singularity at t = "),
    ("not toml = = \n", "not valid TOML"),
    # a 400-digit integer for a float key overflowed a float (OverflowError: exit 1)
    ("[links]\nyoungs_modulus = " + "9" * 400 + "\n", "links.youngs_modulus': expected a finite number"),
    ("[trajectory]\nstart = [0.0, " + "9" * 400 + "]\n", "trajectory.start': expected a list of numbers"),
    # and for integer keys: the size estimates overflowed (exit 1 with ked, exudyn-ancf)
    ("[discretization]\nelements_per_link = " + "9" * 400 + "\n", "discretization.elements_per_link': expected an integer"),
    ("[ked]\nmodes_per_link = " + "9" * 30 + "\n", "ked.modes_per_link': expected an integer"),
    # nesting beyond the TOML reader's recursion (RecursionError: exit 1), and just within it
    ("[trajectory]\nstart = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    ("[trajectory]\nstart = " + "[" * 100 + "]" * 100 + "\n", "trajectory.start': expected a list of numbers"),
]


@pytest.mark.parametrize("text, named", BAD)
def test_bad_input_is_refused_by_name_and_leaves_no_file(tmp_path, capsys, text, named):
    f = tmp_path / "bad.toml"
    f.write_text(text.replace("{start}", str(serial_singular_start())))
    with pytest.raises(ScenarioError, match=named.replace("[", r"\[").replace(".", r"\.")):
        load_scenario(f)
    out = tmp_path / "out"
    assert main(["run", str(f), "--model", "rigid", "--out", str(out)]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists()


def test_joint_motion_not_covering_the_run_is_refused(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("")
    jm = tmp_path / "jm.csv"
    jm.write_text("t,theta1,theta2,theta3\n" + "".join(f"{0.1 * k},1,1,1\n" for k in range(5)))
    out = tmp_path / "out"
    assert main(["run", str(f), "--model", "rigid", "--out", str(out), "--joint-motion", str(jm)]) == 2
    assert "not t = " in capsys.readouterr().err and not out.exists()
    jm.write_text("t,theta1,theta2\n0,1,1\n")
    assert main(["run", str(f), "--model", "rigid", "--out", str(out), "--joint-motion", str(jm)]) == 2
    assert "theta3" in capsys.readouterr().err and not out.exists()


def test_with_values_changes_and_revalidates():
    s = paper_case().with_values({"links.width": 0.004})
    assert s.links.width == 0.004 and s.links.area == pytest.approx(1.2e-5)
    with pytest.raises(ScenarioError, match="links.width"):
        s.with_values({"links.width": -1.0})
    with pytest.raises(ScenarioError, match="links.colour"):
        s.with_values({"links.colour": 1})


def test_run_rigid_writes_the_response_table(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[trajectory]\nduration = 0.2\n")
    assert main(["run", str(f), "--model", "rigid", "--out", str(tmp_path / "o")]) == 0
    lines = (tmp_path / "o" / "response.csv").read_text().splitlines()
    assert lines[0] == "t,dx,dy,dphi,tau1,tau2,tau3" and len(lines) == 202


@pytest.mark.parametrize("model", ["ked", "exudyn-ancf", "exudyn-ge", "exudyn-rigid"])
def test_run_every_model_from_the_command_line(tmp_path, model):
    """Each model writes the table of SPEC section 4, the flexible ones with the strain gauges of
    their six links (section 10); the rigid-link models have no errors and no gauges."""
    import pandas as pd

    f = tmp_path / "s.toml"
    f.write_text("[trajectory]\nduration = 0.2\n")
    assert main(["run", str(f), "--model", model, "--out", str(tmp_path / "o")]) == 0
    table = pd.read_csv(tmp_path / "o" / "response.csv")
    links = [f"{i}_{k}" for i in (1, 2, 3) for k in (1, 2)]
    gauges = [] if model == "exudyn-rigid" else [f"w_{x}" for x in links] + [f"eps_{x}" for x in links]
    assert list(table.columns) == ["t", "dx", "dy", "dphi", "tau1", "tau2", "tau3", *gauges] and len(table) == 201
    errors = table[["dx", "dy", "dphi"]].abs().max().max()
    assert (errors < 1e-9) if model == "exudyn-rigid" else (errors > 1e-6)


def test_a_model_failure_is_an_error_and_leaves_no_file(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[trajectory]\nduration = 0.2\n[robot]\nplatform_mass = 1000.0\n")
    out = tmp_path / "o"
    assert main(["run", str(f), "--model", "ked", "--out", str(out)]) == 1
    assert "at t = " in capsys.readouterr().err and not out.exists()


def test_a_value_a_model_does_not_support_is_an_input_error(tmp_path, capsys):
    """Issue 12, defect 8: mass-proportional damping with the Exudyn models exits 2, naming the key."""
    f = tmp_path / "s.toml"
    f.write_text("[trajectory]\nduration = 0.2\n[damping]\nmass_proportional = 1.0\n")
    out = tmp_path / "o"
    assert main(["run", str(f), "--model", "exudyn-ancf", "--out", str(out)]) == 2
    assert "damping.mass_proportional" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("key, value", [("links.youngs_modulus", "1e20"), ("links.youngs_modulus", "2.1e12"),
                                        ("damping.stiffness_proportional", "1e4"),
                                        ("damping.stiffness_proportional", "0.2")])
@pytest.mark.parametrize("model", ["exudyn-ancf", "exudyn-ge"])
def test_inputs_beyond_where_the_exudyn_links_are_valid_exit_2_naming_key_and_value(tmp_path, capsys, model, key,
                                                                                   value):
    """Issue 20, item 5: E = 1e20 Pa gave moments of 1.8e6 N m, beta = 1e4 s 15 N m (0.4 elsewhere),
    with exit 0; now refused before the run. The rigid Exudyn links read neither."""
    section, name = key.split(".")
    f = tmp_path / "s.toml"
    f.write_text(f"[trajectory]\nduration = 0.1\n[{section}]\n{name} = {value}\n")
    out = tmp_path / "o"
    assert main(["run", str(f), "--model", model, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"'{key}' = {float(value)!r}" in err and "where the flexible Exudyn models are valid" in err
    assert not out.exists()
    assert main(["run", str(f), "--model", "exudyn-rigid", "--out", str(out)]) == 0


@pytest.mark.slow
def test_at_the_exudyn_bounds_the_flexible_models_still_agree():
    """At the largest E and beta the Exudyn models accept, chain 1's oscillating moment tau - tau_rigid
    of exudyn-ancf and exudyn-ge agrees with KED's within 3 % (measured 0.8 %, 0.8 %; just beyond,
    beta = 1 s, 45x)."""
    from planar_robot.dynamics import simulate_rigid
    from reference_exudyn.model import MAX_STIFFNESS_DAMPING, MAX_YOUNGS_MODULUS
    from studies.models import run_model

    s = paper_case().with_values({"trajectory.duration": 0.6, "links.youngs_modulus": MAX_YOUNGS_MODULUS,
                                  "damping.stiffness_proportional": MAX_STIFFNESS_DAMPING})
    rigid = simulate_rigid(s).tau[:, 0]
    ked = np.max(np.abs(run_model("ked", s).tau[:, 0] - rigid))
    for model in ("exudyn-ancf", "exudyn-ge"):
        assert np.max(np.abs(run_model(model, s).tau[:, 0] - rigid)) == pytest.approx(ked, rel=0.03), model


@pytest.mark.parametrize("model, section, key", [("ked2", "ked", "modes_per_link"),
                                                 ("exudyn-ge", "exudyn", "ge_element_factor"),
                                                 ("ked", "discretization", "elements_per_link")])
def test_a_huge_integer_size_is_refused_naming_its_key(tmp_path, capsys, model, section, key):
    """Issue 20, item 12: a 400-digit integer for a size exited 1 (OverflowError in the memory
    estimate); 2^53 and below reach the estimate, which names the key that set it."""
    f = tmp_path / "s.toml"
    out = tmp_path / "o"
    for value, named in ((10**400, f"'{section}.{key}': expected an integer"), (2**53, f"{section}.{key} = {2**53}")):
        f.write_text(f"[{section}]\n{key} = {value}\n")
        assert main(["run", str(f), "--model", model, "--out", str(out)]) == 2
        assert named in capsys.readouterr().err
        assert not out.exists()
