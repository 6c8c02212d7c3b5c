"""Plots and pictures read as a user expects (issue 31): axes with readable names and units, no
label over another label or over the robot's lines, no curve hidden under another without the
legend saying so."""
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from planar_robot.scenario import load_scenario, paper_case  # noqa: E402
from studies.label_layout import collisions, convex_overlap, obstacles, text_outline  # noqa: E402
from studies.study import ROBOTS as EXAMPLE_ROBOTS  # noqa: E402 (the example robots: package data)

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = sorted(EXAMPLE_ROBOTS.glob("*.toml")) + sorted((ROOT / "tests" / "robots").glob("*.toml"))


def test_the_overlap_test_tells_crossing_boxes_from_apart_ones():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert convex_overlap(square, square + 0.5) and not convex_overlap(square, square + [1.5, 0])
    diamond = np.array([[1.6, 0.5], [2.0, 0.1], [2.4, 0.5], [2.0, 0.9]])
    assert not convex_overlap(square, diamond) and convex_overlap(square, diamond - [0.7, 0])
    assert convex_overlap(square, np.array([[-1, 0.5], [2, 0.5]]))  # a segment through it
    assert not convex_overlap(square, np.array([[-1, 1.2], [2, 1.5]]))


def test_a_rotated_labels_outline_is_its_rotated_box_not_its_extent():
    fig, ax = plt.subplots()
    ax.set_xlim(0, 1), ax.set_ylim(0, 1)
    text = ax.annotate("l2 = 0.2 m", (0.5, 0.5), rotation=45, rotation_mode="anchor", ha="center")
    fig.canvas.draw()
    outline = text_outline(text)
    edges = np.diff(np.vstack([outline, outline[:1]]), axis=0)
    angles = np.degrees(np.arctan2(edges[:, 1], edges[:, 0])) % 180
    np.testing.assert_allclose(sorted(angles), [45, 45, 135, 135], atol=1e-6)
    box = text.get_window_extent()
    assert np.prod(np.ptp(outline, axis=0)) <= box.width * box.height + 1e-6
    plt.close(fig)


@pytest.mark.slow
@pytest.mark.parametrize("t", [0.0, 0.8])
@pytest.mark.parametrize("path", [None, *ROBOTS], ids=lambda p: "paper" if p is None else p.stem)
def test_no_label_of_a_robot_picture_overlaps_another_or_a_line(path, t):
    """`r = 30 mm` once lay over `l2 = 0.2 m`, the platform's `a = 42 mm` over a link: every
    label now keeps off the others; the dimensions also off every line, marker and shape."""
    from studies.pictures import robot_axes

    scenario = paper_case() if path is None else load_scenario(path)
    fig, labels = robot_axes(scenario, t)
    ax = fig.axes[0]
    assert collisions(ax, labels, []) == []
    dimensions = [x for x in labels if x.get_text().startswith(("r = ", "a = ", "l = ", "l1 = ", "l2 = ", "rail ",
                                                                 "slider ", "("))]
    assert len(dimensions) >= 3
    assert collisions(ax, dimensions, obstacles(ax)) == []
    frame = ax.get_window_extent()
    for label in labels[1:]:  # every label inside the axes (the first: the box of dimensions)
        outline = text_outline(label)
        assert frame.x0 <= outline[:, 0].min() and outline[:, 0].max() <= frame.x1, label.get_text()
        assert frame.y0 <= outline[:, 1].min() and outline[:, 1].max() <= frame.y1, label.get_text()
    plt.close(fig)


def test_a_curve_under_another_is_said_in_the_legend():
    from studies.report import hidden_under

    t = np.linspace(0, 1, 200)
    a = np.sin(6 * t)
    curves = {"exudyn-ancf": [a, a], "exudyn-ge": [a + 1e-4, a], "rigid": [0 * t, 0 * t], "exudyn-rigid": [0 * t, 0 * t]}
    assert hidden_under(curves) == {"exudyn-ancf": "exudyn-ge", "rigid": "exudyn-rigid"}
    apart = {"ked": [a, a], "exudyn-ancf": [a + 0.05, a]}  # 2.5 % of the span apart in one panel: both seen
    assert hidden_under(apart) == {}


def test_history_and_sweep_plots_name_keys_and_channels_with_units(monkeypatch, tmp_path):
    import flex3rrr as fx
    from studies import report

    figures = []
    monkeypatch.setattr(report, "save_figure", lambda fig, path: figures.append((Path(path).name, fig)))
    study = {"name": "speed", "models": ["rigid", "exudyn-rigid"], "x": "trajectory.frequency",
             "base": {"trajectory": {"duration": 0.2}}, "options": {"histories": True},
             "sweep": {"grid": {"trajectory.frequency": [1.0, 2.0]}}}
    fx.run_study(study, out=tmp_path / "out", cache=tmp_path / "cache", jobs=1)
    by_name = dict(figures)
    peaks = by_name["peak_errors.png"].axes
    assert [ax.get_xlabel() for ax in peaks] == ["trajectory frequency (Hz)"] * 3
    assert [ax.get_ylabel() for ax in peaks] == ["max |dx| (m)", "max |dy| (m)", "max |dphi| (rad)"]
    history = by_name["errors_frequency_1_0.png"].axes
    assert [ax.get_ylabel() for ax in history] == ["platform error dx (mm)", "platform error dy (mm)",
                                                    "platform error dphi (rad)"]
    assert history[-1].get_xlabel() == "time t (s)"
    # the rigid models' tiny errors differ at the scale the panel is drawn at: no curve hidden
    legend = [t.get_text() for t in history[0].get_legend().get_texts()]
    assert legend == ["exudyn-rigid", "rigid"]
    for _, fig in figures:
        plt.close(fig)


def test_a_history_plot_says_which_curve_lies_under_which(monkeypatch, tmp_path):
    """The mixed robot's exudyn-ancf lay under exudyn-ge unseen: now each model has its own dash
    pattern and width, and the legend names the curve a model's lies under."""
    from dataclasses import replace

    import flex3rrr as fx
    from studies import report
    from studies.runner import Record
    from studies.study import study_from_dict

    study = study_from_dict({"name": "h", "models": ["exudyn-ancf", "exudyn-ge", "ked"],
                             "base": {"trajectory": {"duration": 0.2}}, "options": {"histories": True}})
    ked = fx.run(study.scenario(study.cases[0]), "ked")
    paths = {}
    for model, response in (("exudyn-ancf", ked), ("exudyn-ge", replace(ked, dx=ked.dx * 1.001)),
                            ("ked", replace(ked, dx=ked.dx * 1.2))):
        paths[model] = tmp_path / f"{model}.csv"
        response.write_csv(paths[model])
    records = [Record(0, study.cases[0].label, m, m, "ok", "", 0.0, False, str(p)) for m, p in paths.items()]
    figures = []
    monkeypatch.setattr(report, "save_figure", lambda fig, path: figures.append(fig))
    report.history_plots(study, records, tmp_path)
    ax = figures[0].axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["exudyn-ancf (under exudyn-ge)", "exudyn-ge", "ked"]
    assert len({(line.get_linestyle(), line.get_linewidth()) for line in ax.get_lines()}) == 3
    plt.close(figures[0])
