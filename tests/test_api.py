"""The Python API covers the command line (issue 31): the one-scenario commands as functions giving
the command's very files and numbers, a scenario saved and loaded back equal, a response's table,
plot and repr, the animation's size, `scheduler=` on the batch functions, the progress bars."""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import flex3rrr as fx
from planar_robot.errors import InputError
from planar_robot.scenario import LEG_KEYS, SCHEMA, ScenarioError, load_scenario
from planar_robot.units import KEY_UNITS, LEG_KEY_UNITS, channel_label, key_label
from studies.cli import main
from studies.study import ROBOTS as EXAMPLE_ROBOTS  # the example robots (package data)

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = sorted(EXAMPLE_ROBOTS.glob("*.toml")) + sorted((ROOT / "tests" / "robots").glob("*.toml"))


def short(scenario=None, duration: float = 0.2):
    return (scenario or fx.paper_case()).with_values({"trajectory.duration": duration})


# --- a scenario saved loads back equal -----------------------------------------------------------

def reloaded(scenario, folder: Path):
    path = folder / "saved.toml"
    scenario.save(path)
    assert path.read_text() == scenario.to_toml()
    return load_scenario(path)


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.stem)
def test_every_example_robot_loads_back_equal(path, tmp_path):
    scenario = load_scenario(path)
    again = reloaded(scenario, tmp_path)
    assert again == scenario and again.to_dict() == scenario.to_dict()


def test_a_changed_scenario_differs_and_its_save_keeps_the_change(tmp_path):
    """The reload is not equal by accident: a changed key survives the save and tells it apart."""
    base = fx.paper_case()
    changed = base.with_values({"links.height": np.float64(0.004), "ked.shear": False,
                                "discretization.elements_per_link": np.int64(3), "trajectory.frequency": 2})
    again = reloaded(changed, tmp_path)
    assert again == changed and again != base
    assert again.links.height == 0.004 and again.ked.shear is False and again.discretization.elements_per_link == 3


def test_point_to_point_and_pose_table_trajectories_load_back_equal(tmp_path):
    p2p = fx.paper_case().with_values({"trajectory.kind": "point_to_point",
                                       "trajectory.waypoints": [[0.0, 0.15, 0.0], [0.03, 0.13, 0.01]],
                                       "trajectory.segment_times": [0.4], "trajectory.dwell": 0.1})
    assert reloaded(p2p, tmp_path) == p2p
    table = fx.paper_case().with_values({"trajectory.kind": "table",
                                         "trajectory.file": str(ROOT / "studies/definitions/12_spline_path.csv")})
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    assert reloaded(table, folder) == table  # the file by its absolute path: found from any folder


# keys of the paper case and values around it, some out of their valid range (refused: skipped)
CHANGES = {
    "links.width": st.floats(5e-4, 8e-3), "links.height": st.floats(5e-4, 8e-3),
    "links.density": st.floats(1e3, 2e4), "links.youngs_modulus": st.floats(1e10, 4e11),
    "links.poisson_ratio": st.floats(-0.5, 0.49),
    "trajectory.frequency": st.floats(0.0, 4.0), "trajectory.radius": st.floats(0.0, 0.04),
    "trajectory.orientation_amplitude": st.floats(-0.05, 0.05), "trajectory.ramp_time": st.floats(0.05, 1.0),
    "trajectory.start": st.lists(st.floats(-0.05, 0.2), min_size=2, max_size=2),
    "damping.stiffness_proportional": st.floats(0.0, 2e-3), "damping.mass_proportional": st.floats(0.0, 1.0),
    "gravity.vector": st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2),
    "robot.lumped_mass": st.floats(0.0, 0.1), "robot.platform_mass": st.floats(0.01, 1.0),
    "discretization.elements_per_link": st.integers(1, 8), "ked.coriolis": st.booleans(),
    "ked.modes_per_link": st.integers(-1, 4), "exudyn.spectral_radius": st.floats(0.0, 1.0),
    "exudyn.ge_element_factor": st.integers(1, 4),
}


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_valid_scenarios_load_back_equal(data, tmp_path):
    robot = data.draw(st.sampled_from([None, *ROBOTS]))
    base = fx.paper_case() if robot is None else load_scenario(robot)
    keys = data.draw(st.lists(st.sampled_from(sorted(CHANGES)), min_size=1, max_size=6, unique=True))
    changes = {k: data.draw(CHANGES[k]) for k in keys}
    changes["trajectory.duration"] = 0.2
    if data.draw(st.booleans()):  # what a script computes: numpy scalars
        changes = {k: np.float64(v) if isinstance(v, float) else v for k, v in changes.items()}
    try:
        scenario = base.with_values(changes)
    except ScenarioError:
        assume(False)
    assert reloaded(scenario, tmp_path) == scenario


# --- readable reprs ------------------------------------------------------------------------------

def test_a_scenarios_repr_says_the_robot_and_the_given_keys_in_one_short_line():
    text = repr(fx.paper_case().with_values({"links.height": np.float64(0.004)}))
    assert text.startswith("Scenario(3-RRR robot") and "links 3 x 4 mm" in text and "circle r = 0.03 m at 2.5 Hz" in text
    assert "links.height = 0.004" in text and "np.float64" not in text and len(text) < 400
    mixed = repr(load_scenario(ROOT / "tests/robots/mixed_rigid_prr.toml"))
    assert "RRR-RRR-PRR robot (1 rigid link(s))" in mixed and "[[robot.legs]]" in mixed
    assert "every key default: the paper case" in repr(fx.paper_case())


def test_a_responses_repr_gives_its_samples_and_peaks_not_its_arrays():
    response = fx.run(short(), "rigid")
    text = repr(response)
    assert "201 samples, t = 0 .. 0.2 s" in text and "array" not in text and "\n" not in text
    peak = np.max(np.abs(response.tau[:, 0]))
    assert f"tau1 {peak:.3g} N m" in text and len(text) < 300


# --- Response.to_frame and Response.plot ----------------------------------------------------------

def test_to_frame_holds_every_channel():
    response = fx.run(short(), "ked")
    frame = response.to_frame()
    assert list(frame.columns) == response.names and len(frame) == 201 and "w_1_1" in frame
    np.testing.assert_array_equal(frame["tau2"], response.tau[:, 1])


def test_plot_draws_the_chosen_channels_with_their_units(tmp_path):
    mixed = short(load_scenario(EXAMPLE_ROBOTS / "mixed.toml"))
    response = fx.run(mixed, "rigid")
    fig = response.plot(["dx", "tau1", "tau3"], mixed, label="rigid")
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == ["platform error dx (mm)", "actuator 1 moment tau1 (N m)",
                                                 "actuator 3 force tau3 (N)"]  # leg 3 is a slider: a force
    assert axes[-1].get_xlabel() == "time t (s)"
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), 1e3 * response.dx)  # drawn in mm
    again = fx.run(mixed.with_values({"robot.platform_mass": 0.2}), "rigid")
    assert again.plot(["dx", "tau1", "tau3"], mixed, label="heavier", fig=fig) is fig
    assert len(axes[0].lines) == 2 and [t.get_text() for t in axes[0].get_legend().get_texts()] == ["rigid", "heavier"]
    with pytest.raises(KeyError, match="w_1_1"):
        response.plot(["w_1_1"])  # the rigid model has no gauges


def test_every_scenario_key_has_a_unit_and_a_readable_label():
    assert set(KEY_UNITS) == {f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys}
    assert set(LEG_KEY_UNITS) == set(LEG_KEYS)
    assert key_label("trajectory.frequency") == "trajectory frequency (Hz)"
    assert key_label("links.youngs_modulus") == "links Young's modulus (Pa)"
    assert key_label("robot.legs.2.link_lengths.1") == "leg 2 link 1 length (m)"
    assert key_label("robot.legs.*.heights.2") == "every leg's link 2 height (m)"
    assert key_label("ked.coriolis") == "ked coriolis"
    assert channel_label("dphi") == "platform error dphi (rad)"


# --- the commands as functions: the command's files and numbers ------------------------------------

@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[trajectory]\nduration = 0.2\n")
    return path


def test_frequencies_are_the_commands(scenario_file, capsys):
    found = fx.frequencies(scenario_file, model="ked", time=0.1, count=3)
    assert main(["frequencies", str(scenario_file), "--model", "ked", "--time", "0.1", "--count", "3"]) == 0
    assert capsys.readouterr().out.splitlines()[1:] == [f"{k:3d}  {f:12.4f}" for k, f in enumerate(found, 1)]
    assert len(found) == 3 and np.all(np.diff(found) > 0)
    with pytest.raises(InputError, match="--count 0"):
        fx.frequencies(scenario_file, model="ked", count=0)
    with pytest.raises(InputError, match="--time 5"):
        fx.frequencies(scenario_file, model="ked", time=5.0)


@pytest.mark.slow
def test_modes_write_the_commands_files(scenario_file, tmp_path):
    written = fx.modes(scenario_file, tmp_path / "api", model="ked", count=2)
    assert main(["modes", str(scenario_file), "--model", "ked", "--count", "2", "--out", str(tmp_path / "cli")]) == 0
    assert [p.name for p in written.figures] == ["mode_1.png", "mode_2.png"]
    for name in ("modes.csv", "mode_1.png", "mode_2.png"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name


@pytest.mark.slow
def test_picture_writes_the_commands_file(scenario_file, tmp_path):
    assert fx.picture(scenario_file, tmp_path / "api.png", time=0.1) == tmp_path / "api.png"
    assert main(["picture", str(scenario_file), "--out", str(tmp_path / "cli.png"), "--time", "0.1"]) == 0
    assert (tmp_path / "api.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    with pytest.raises(InputError, match="as .png"):
        fx.picture(scenario_file, tmp_path / "robot.jpg")


@pytest.mark.slow
def test_inverse_writes_the_commands_files(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[trajectory]\nduration = 0.5\n")
    result = fx.inverse(path, tmp_path / "api", model="ked")
    assert result.converged
    assert main(["inverse", str(path), "--model", "ked", "--out", str(tmp_path / "cli")]) == 0
    for name in ("joint_motion.csv", "moments.csv"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    with pytest.raises(InputError, match="--spacing"):
        fx.inverse(path, tmp_path / "bad", method="filtered", spacing=0.01)


def gif_size(path: Path) -> tuple[int, int]:
    from PIL import Image

    with Image.open(path) as image:
        return image.size


@pytest.mark.slow
def test_animate_writes_the_commands_file_at_the_size_asked(scenario_file, tmp_path):
    common = ["--frame-step", "0.1", "--fps", "10"]
    fx.animate(scenario_file, "rigid", tmp_path / "api.gif", frame_step=0.1, fps=10.0)
    assert main(["animate", str(scenario_file), "--model", "rigid", "--out", str(tmp_path / "cli.gif"), *common]) == 0
    assert (tmp_path / "api.gif").read_bytes() == (tmp_path / "cli.gif").read_bytes()
    assert gif_size(tmp_path / "api.gif") == (384, 396)  # the default, as before --size
    fx.animate(scenario_file, ["rigid"], tmp_path / "big.gif", frame_step=0.1, size=(577, 640))
    assert gif_size(tmp_path / "big.gif") == (577, 640)
    assert main(["animate", str(scenario_file), "--model", "rigid", "--out", str(tmp_path / "small.gif"),
                 *common, "--size", "200x190"]) == 0
    assert gif_size(tmp_path / "small.gif") == (200, 190)
    for size, part in (("20x20", "--size (20, 20)"), ("640", "--size '640'"), ("640x100", "height / width")):
        assert main(["animate", str(scenario_file), "--model", "rigid", "--out", str(tmp_path / "x.gif"),
                     *common, "--size", size]) == 2
    with pytest.raises(InputError, match="--size"):
        fx.animate(scenario_file, "rigid", tmp_path / "x.gif", size=(10, 10))
    assert not (tmp_path / "x.gif").exists()


# --- scheduler= on the batch functions -------------------------------------------------------------

@pytest.mark.slow
def test_the_batch_functions_run_on_a_dask_scheduler(tmp_path):
    from distributed import LocalCluster

    scenarios = [short().with_values({"robot.platform_mass": m}) for m in (0.1, 0.3)]
    local = fx.simulate_many(scenarios, "rigid")
    study = {"name": "masses", "models": ["rigid"], "base": {"trajectory": {"duration": 0.2}},
             "sweep": {"grid": {"robot.platform_mass": [0.1, 0.3]}}}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        remote = fx.simulate_many(scenarios, "rigid", scheduler=cluster.scheduler_address)
        table = fx.run_study(study, out=tmp_path / "dask", cache=tmp_path / "cache", scheduler=cluster.scheduler_address)
    for a, b in zip(local, remote):
        np.testing.assert_array_equal(a.tau, b.tau)
    assert not np.allclose(remote[0].tau, remote[1].tau)  # each case its own scenario
    here = fx.run_study(study, out=tmp_path / "local", cache=tmp_path / "cache2", jobs=1)
    assert (tmp_path / "dask/masses/cases.csv").read_bytes() == (tmp_path / "local/masses/cases.csv").read_bytes()
    assert list(table.status) == list(here.status) == ["ok", "ok"]
    with pytest.raises(InputError, match="--scheduler tcp://127.0.0.1:9"):
        fx.simulate_many(scenarios, "rigid", scheduler="tcp://127.0.0.1:9")


# --- progress bars ---------------------------------------------------------------------------------

def test_progress_bars_use_the_notebook_display_in_a_notebook(monkeypatch):
    from tqdm import notebook, std

    from planar_robot import progress

    assert progress.bar_class() is std.tqdm  # pytest: no kernel
    assert progress.progress_bar(range(3)).disable  # nobody watches a pipe
    monkeypatch.setattr(progress, "in_notebook", lambda: True)
    expected = notebook.tqdm if notebook.IProgress is not None else std.tqdm  # the widget needs ipywidgets
    assert progress.bar_class() is expected
    assert progress.interactive()


@pytest.mark.parametrize("command", ["frequencies", "modes", "inverse", "picture", "animate"])
def test_the_functions_take_the_commands_options_with_their_defaults(command):
    """Every option of the command is a keyword of fx.<command> of the same name and default."""
    import inspect

    from studies.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    parameters = inspect.signature(getattr(fx, command)).parameters
    for action in sub._actions:
        if action.dest in ("help", "scenario"):
            continue
        assert action.dest in parameters, action.dest
        default = parameters[action.dest].default
        if action.required or action.dest == "out":
            assert default is inspect.Parameter.empty, action.dest
        elif action.dest == "size":
            assert action.default is None and default is None
        else:
            assert default == action.default, action.dest
