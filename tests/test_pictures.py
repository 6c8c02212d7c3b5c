"""Pictures of the robot: the deformed shapes of the models agree with the platform errors they
report and with each other, the mode shapes of KED and Exudyn agree, the animation has one frame
per requested instant, and bad options are refused before anything is written."""
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from planar_robot.kinematics import J, commanded_motion, platform_vertices
from planar_robot.shapes import PASSIVE, straight_links, tip_deflection
from studies.cli import main
from studies.models import deformed_shapes, mode_shapes, run_model


@pytest.fixture(scope="module")
def shapes(paper):
    return {m: deformed_shapes(m, paper) for m in ("ked", "exudyn-ancf")}


@pytest.mark.slow
@pytest.mark.parametrize("model", ["ked", "exudyn-ancf"])
def test_platform_joints_sit_at_the_passive_link_tips(paper, shapes, model):
    """The tips of the deformed passive links are the platform joints of the pose the model reports."""
    sh = shapes[model]
    response = run_model(model, paper)
    assert np.allclose(sh.errors, response.errors, rtol=0, atol=1e-12)
    vertices, arm = platform_vertices(paper.robot, sh.pose)
    gap = np.linalg.norm(sh.platform_joints - vertices, axis=-1).max()
    if model == "ked":
        # KED's kinematic constraint condition is linear in eps: the tips sit at C + d + eps J (C - P)
        nominal = commanded_motion(paper, sh.t)
        eps = sh.pose[:, 2] - nominal.pose[:, 2]
        linear = nominal.vertex + (sh.pose - nominal.pose)[:, None, :2] + eps[:, None, None] * (nominal.vertex - nominal.pose[:, None, :2]) @ J.T
        assert np.abs(sh.platform_joints - linear).max() < 1e-12
        # ... so they miss the exact vertices by the second-order term eps^2 |c| / 2 at most
        assert gap < 0.5 * np.max(eps**2) * paper.robot.circumradius * 1.01
    else:
        assert gap < 1e-9  # the revolute joints of the reference
    # and the links really bend: millimetres away from the rigid robot
    rigid = straight_links(commanded_motion(paper, sh.t), paper.robot)
    assert np.abs(sh.points - rigid).max() > 3e-3


@pytest.mark.slow
def test_ked_centre_lines_follow_the_reference(paper, shapes):
    """KED's deformed links lie on the reference's to a few per cent of the deflection (a wrong
    sign or scale of the shape functions would put them millimetres apart)."""
    motion = commanded_motion(paper, shapes["ked"].t)
    w = {m: tip_deflection(sh.points, motion, paper.robot) for m, sh in shapes.items()}
    scale = np.abs(w["exudyn-ancf"]).max()
    assert scale > 3e-3
    assert np.abs(w["ked"] - w["exudyn-ancf"]).max() < 0.05 * scale
    gap = np.linalg.norm(shapes["ked"].points - shapes["exudyn-ancf"].points, axis=-1).max()
    assert gap < 0.05 * scale


@pytest.mark.slow
def test_mode_shapes_of_ked_and_exudyn_agree(paper):
    from studies.models import natural_frequencies

    ked, ref = mode_shapes("ked", paper, 0.0, 3), mode_shapes("exudyn-ancf", paper, 0.0, 3)
    assert np.allclose(ked.frequencies, natural_frequencies("ked", paper, 0.0, 3), rtol=1e-12)
    assert np.allclose(ref.frequencies, natural_frequencies("exudyn-ancf", paper, 0.0, 3), rtol=1e-12)
    for k in range(3):
        a, b = ked.displacement[k].ravel(), ref.displacement[k].ravel()
        mac = (a @ b) ** 2 / (a @ a) / (b @ b)
        assert mac > 0.999, k
        assert np.max(np.linalg.norm(ked.displacement[k], axis=-1)) == pytest.approx(1.0)
    # the platform moves with the passive tips
    assert np.allclose(ked.nominal[:, PASSIVE, -1], platform_vertices(paper.robot, ked.pose[None])[0][0])


@pytest.mark.slow
@pytest.mark.parametrize("frame_step, frames", [(0.02, 11), (0.05, 5)])
def test_the_animation_has_one_frame_per_requested_instant(tmp_path, frame_step, frames):
    scenario = tmp_path / "short.toml"
    scenario.write_text("[trajectory]\nduration = 0.2\n")
    out = tmp_path / "robot.gif"
    assert main(["animate", str(scenario), "--model", "ked", "--model", "exudyn-ancf", "--out", str(out),
                 "--frame-step", str(frame_step), "--fps", "10"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == frames
        assert gif.info["duration"] == 100


@pytest.mark.parametrize("options, message", [
    (["--frame-step", "0.0015"], "frame-step"),
    (["--out-suffix", ".avi"], "--out"),
    (["--scale", "0"], "--scale"),
    # exit 1 (overflow) or accepted before: every one now an input error naming the option
    (["--scale", "inf"], "--scale inf"),
    (["--scale", "1e308"], "--scale 1e+308"),
    (["--fps", "1e-300"], "--fps 1e-300"),
    (["--fps", "inf"], "--fps inf"),
    (["--fps", "nan"], "--fps nan"),
    (["--frame-step", "inf"], "--frame-step inf"),
    (["--frame-step", "3.0"], "--frame-step 3.0"),
    (["--model", "ked", "--model", "rigid"], "at most two"),
])
def test_animate_refuses_bad_options_and_writes_nothing(tmp_path, capsys, options, message):
    scenario = tmp_path / "empty.toml"
    scenario.write_text("")
    suffix = ".gif"
    if options[0] == "--out-suffix":
        suffix, options = options[1], []
    out = tmp_path / f"robot{suffix}"
    assert main(["animate", str(scenario), "--model", "exudyn-ancf", "--out", str(out), *options]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [scenario]


def test_modes_writes_the_table_and_a_figure_per_mode(tmp_path):
    scenario = tmp_path / "empty.toml"
    scenario.write_text("")
    out = tmp_path / "modes"
    assert main(["modes", str(scenario), "--model", "ked", "--count", "2", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["mode_1.png", "mode_2.png", "modes.csv", "provenance.toml",
                                                     "scenario.toml"]
    assert main(["modes", str(scenario), "--model", "ked", "--time", "7", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


# --- robots as legs: rails and sliders ---------------------------------------------------------

from studies.study import ROBOTS  # noqa: E402


def drawn_figure(monkeypatch, scenario, **kw):
    """The figure robot_figure builds (captured instead of saved)."""
    from studies import pictures

    figures = []
    monkeypatch.setattr(pictures, "save_figure", lambda fig, path: figures.append(fig))
    pictures.robot_figure(scenario, None, **kw)
    return figures[0]


def test_the_paper_robot_draws_exactly_as_committed(tmp_path):
    """The paper's figure is a committed result: the legs' drawing may not move it. Compared by its
    pixels within the picture tolerance of planar_robot.result_files (a line moved by a pixel fails),
    not by bytes: the drawn kinematics carry the CPU's last bits."""
    from planar_robot.result_files import pictures_agree
    from studies.paper import DEFINITIONS
    from studies.pictures import robot_figure
    from studies.study import load_study

    study = load_study(DEFINITIONS / "01_paper.toml")
    robot_figure(study.scenario(study.cases[0]), tmp_path / "robot.png")
    committed = Path(__file__).resolve().parent.parent / "results" / "paper" / "robot.png"
    assert pictures_agree(committed, tmp_path / "robot.png")


@pytest.mark.parametrize("name", ["3prr", "mixed"])
def test_a_prr_leg_is_drawn_with_its_rail_over_the_stroke_and_its_slider(monkeypatch, name):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from planar_robot.scenario import load_scenario

    sc = load_scenario(ROBOTS / f"{name}.toml")
    r = sc.robot
    fig = drawn_figure(monkeypatch, sc)
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts]
    run = commanded_motion(sc, sc.output_times())
    lines = [line.get_xydata() for line in ax.get_lines() if line.get_visible()]
    sliders = [p.get_xy()[:4] for p in ax.patches if isinstance(p, Polygon) and len(p.get_xy()) in (4, 5)
               and np.allclose(np.linalg.norm(p.get_xy()[1] - p.get_xy()[0]), 0.03)]
    for i, leg in enumerate(r.legs):
        if not leg.prismatic:
            assert f"A{i + 1}" in texts and f"B{i + 1}" in texts
            continue
        assert f"slider B{i + 1}" in texts and f"rail {i + 1} ({leg.rail_angle_deg:g} deg)" in texts
        assert f"A{i + 1}" not in texts
        d, base = r.rail_directions[i], np.array(leg.base)
        lo, hi = run.joint[:, i].min(), run.joint[:, i].max()
        assert hi - lo > 0.01  # the slider travels: a stroke to cover
        # a straight line on the rail covering the whole stroke and 20 mm beyond each end
        on_rail = [xy for xy in lines if len(xy) == 2
                   and np.abs((xy - base) @ np.array([-d[1], d[0]])).max() < 1e-12]
        assert len(on_rail) == 1
        s = (on_rail[0] - base) @ d
        assert s.min() <= lo - 0.02 and s.max() >= hi + 0.02
        # the slider's rectangle centred on B at t = 0, its long side along the rail
        B = run.elbow[0, i]
        mine = [c for c in sliders if np.allclose(c.mean(axis=0), B, atol=1e-12)]
        assert len(mine) == 1
        assert abs(abs((mine[0][1] - mine[0][0]) @ d) - 0.03) < 1e-12
    title = ax.get_title()
    assert ("3-PRR" if r.prismatic.all() else "-".join(leg.kind for leg in r.legs)) in title
    legend = next(t for t in texts if t.startswith("links "))
    if name == "mixed":  # the legs differ: one line each, with its lengths and branch
        for i, leg in enumerate(r.legs):
            lengths = ([f"l1 = {leg.link_lengths[0]:g} m", f"l2 = {leg.link_lengths[1]:g} m"] if not leg.prismatic
                       else [f"l = {leg.link_lengths[0]:g} m", f"slider {leg.slider_mass:g} kg"])
            line = next(x for x in legend.splitlines() if x.startswith(f"leg {i + 1} {leg.kind}:"))
            assert all(part in line for part in lengths) and f"branch {leg.branch:+d}" in line
    else:
        assert f"rails at {', '.join(f'{leg.rail_angle_deg:g}' for leg in r.legs)} deg" in legend
    plt.close(fig)


def test_picture_draws_the_3prr_example(tmp_path, capsys):
    out = tmp_path / "pictures" / "robot.png"
    assert main(["picture", str(ROBOTS / "3prr.toml"), "--out", str(out), "--time", "0.8"]) == 0
    with Image.open(out) as png:
        assert png.format == "PNG" and "Software" not in png.info
        assert min(png.size) > 300
    assert main(["picture", str(ROBOTS / "3prr.toml"), "--out", str(tmp_path / "robot.jpg")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["picture", str(ROBOTS / "3prr.toml"), "--out", str(tmp_path / "r.png"), "--time", "2"]) == 2
    assert "--time" in capsys.readouterr().err
    assert not (tmp_path / "robot.jpg").exists() and not (tmp_path / "r.png").exists()


@pytest.mark.slow
def test_the_3prr_example_animates_on_the_rigid_model(tmp_path):
    out = tmp_path / "robot.gif"
    assert main(["animate", str(ROBOTS / "3prr.toml"), "--model", "rigid", "--out", str(out),
                 "--frame-step", "0.1"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 16  # 0 .. 1.5 s every 0.1 s
