"""KED on any leg mix of flexible links (SPEC section 10): PRR legs (a link pinned at a slider that
follows its prescribed motion, and at the platform) beside RRR legs, each leg of its own length.

Checked: the compiled loop against the numpy reference path (separate code for the constraint
conditions of a pinned link: `constraints.transformation` and `time_loop.boundary_transformation`);
a pinned link (a PRR leg's) against the pinned-pinned beam's closed forms (quasi-static deflection under a
uniform transverse load, natural frequency); the 3-PRR example and the mixed robot against the
Exudyn reference (the CI gates of issue 19); the slider's driving force against the rigid one (with
and without gravity along the rails) and the reference; the Newton inverse played in the reference."""
import math

import numpy as np
import pytest

from planar_robot.kinematics import commanded_motion
from planar_robot.dynamics import driving_moments as rigid_driving
from planar_robot.scenario import load_scenario
from studies.study import ROBOTS



def example(name: str, **values):
    return load_scenario(ROBOTS / f"{name}.toml").with_values(values)


def peak_and_l2(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The project's discrepancies of a against the reference b."""
    return abs(np.abs(a).max() - np.abs(b).max()) / np.abs(b).max(), np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture(scope="module")
def runs():
    """ked, ked2 and exudyn-ancf on the 3-PRR and the mixed robot (full 1.5 s: the gates' runs)."""
    from studies.models import run_model

    out = {}
    for name in ("3prr", "mixed"):
        s = example(name)
        out[name] = (s, {m: run_model(m, s) for m in ("ked", "ked2", "exudyn-ancf")})
    return out


@pytest.mark.parametrize("name", ["3prr", "mixed"])
@pytest.mark.parametrize("order", [1, 2])
def test_the_compiled_loop_is_the_numpy_reference_on_prr_legs(name, order):
    from ked_method.layout import build_robot, modes_of
    from ked_method.simulation import simulate_motion
    from ked_method.terms import terms_from_section
    from ked_numpy_path import numpy_path  # tests/ helper

    s = example(name, **{"trajectory.duration": 0.3})
    motion = commanded_motion(s, s.integration_times())
    sol = simulate_motion(s, motion, order=order)
    model = build_robot(s, terms_from_section(s.ked), modes_of(s))
    Q, tau = numpy_path(model, motion, order, s.ked.integrator)
    z = Q[:, model.z_columns]
    assert np.abs(sol.z - z).max() <= 1e-10 * np.abs(z).max()
    assert np.abs(sol.tau - tau).max() <= 1e-10 * np.abs(tau).max()


def test_a_pinned_link_deflects_like_a_pinned_pinned_timoshenko_beam_under_a_uniform_load():
    """The pinned link of the 3-PRR, its root held by the slider and its tip by the platform (z = 0),
    frozen frame under a uniform transverse acceleration a of its frame: q = rho A a, mid-span
    deflection 5 q L^4 / (384 EI) + q L^2 / (8 kappa G A) (Euler-Bernoulli plus shear), full FE."""
    from ked_method.constraints import transformation
    from ked_method.layout import build_robot
    from ked_method.moving_frame import inertia_load
    from ked_method.shapes import sampling_matrices
    from ked_method.terms import terms_from_section

    s = example("3prr")
    model = build_robot(s, terms_from_section(s.ked), modes=-1)
    link = next(lm for lm in model.links if lm.kind == "pinned")
    rl, ln, L = link.reduced, s.links, link.reduced.link.length
    a = 40.0
    zero = np.zeros(1)
    f = inertia_load(rl, zero, zero, zero, np.array([a]))[0]     # f = -rho A a Nv: towards -y
    motion = commanded_motion(s, np.array([0.0]))
    T = transformation([link], motion, np.array([0]), motion.beta[:, 0], zero, zero)[0][0]
    inner = np.arange(link.n_boundary, rl.size)                  # z = 0: only the interior moves
    assert np.allclose(T[:2], 0.0)  # the root rows: the slider holds them at zero
    y = np.zeros(rl.size)
    y[inner] = np.linalg.solve(rl.K[np.ix_(inner, inner)], f[inner])
    _, Sv = sampling_matrices(L, rl.link.n_elements, rl.link.shear_flexibility, 3)
    v_mid = (Sv @ (rl.Phi @ y))[1]
    q = ln.mass_per_length * a
    expected = -(5 * q * L**4 / (384 * ln.bending_stiffness) + q * L**2 / (8 * ln.shear_stiffness))
    assert abs(v_mid - expected) < 1e-6 * abs(expected)


def test_3prr_frequencies_are_the_links_pinned_pinned_bending_and_the_reference():
    """Sliders locked: the first three modes are the links' first bending, f1 = (pi / L)^2
    sqrt(EI / (rho A)) / (2 pi) (the end masses sit at the pins: they do not move across the link
    to first order), within 0.5 %, and within 0.5 % of exudyn-ancf's six first."""
    from ked_method.modes import natural_frequencies
    from reference_exudyn import natural_frequencies as reference_frequencies

    s = example("3prr")
    ln, L = s.links, s.robot.legs[0].link_lengths[0]
    f1 = (math.pi / L) ** 2 * math.sqrt(ln.bending_stiffness / ln.mass_per_length) / (2 * math.pi)
    ked = natural_frequencies(s, count=6)
    assert np.all(np.abs(ked[:3] / f1 - 1.0) < 0.005)
    ref = reference_frequencies(s, links="ancf", count=6)
    assert np.all(np.abs(ked / ref - 1.0) < 0.005), (ked, ref)


@pytest.mark.slow
def test_3prr_gates_midspan_deflections_in_ked_and_platform_errors_in_ked2(runs):
    """The 3-PRR example against exudyn-ancf: ked's mid-span deflections within 2 % peak and 3 %
    L2; ked2's platform errors within 5 % peak (its errors are 0.1 um: axial strain and chord
    shortening, which the linear ked misses largely, reported in the README)."""
    _, r = runs["3prr"]
    ref = r["exudyn-ancf"]
    for name in ("w_1_1", "w_2_1", "w_3_1"):
        peak, l2 = peak_and_l2(r["ked"].gauges[name], ref.gauges[name])
        assert peak < 0.02 and l2 < 0.03, (name, peak, l2)
    for k in range(3):
        peak, _ = peak_and_l2(r["ked2"].errors[:, k], ref.errors[:, k])
        assert peak < 0.05, (k, peak)


@pytest.mark.slow
def test_mixed_robot_gates_ked_within_ten_per_cent_and_ked2_within_two_in_every_channel(runs):
    s, r = runs["mixed"]
    ref = r["exudyn-ancf"]
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    for k in range(2):
        assert peak_and_l2(r["ked"].errors[:, k], ref.errors[:, k])[0] < 0.10
    for k in range(3):
        assert max(peak_and_l2(r["ked2"].errors[:, k], ref.errors[:, k])) < 0.02, k
    for i in range(3):  # the oscillating part of the driving forces: leg 3 is the slider's (N)
        assert max(peak_and_l2(r["ked2"].tau[:, i] - rigid[:, i], ref.tau[:, i] - rigid[:, i])) < 0.02, i


@pytest.mark.slow
def test_the_slider_force_is_the_rigid_one_plus_a_small_elastic_part(runs):
    """On the 3-PRR the links are axially stiff: the KED force along each rail is the rigid
    inverse dynamics' to 1e-3 of its peak (the reaction of the link's root pin with the right sign
    and the slider's own inertia; a sign flip of either is off by the whole force)."""
    s, r = runs["3prr"]
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    for model in ("ked", "ked2"):
        assert np.abs(r[model].tau - rigid).max() < 1e-3 * np.abs(rigid).max()


@pytest.mark.parametrize("order", [1, 2])
def test_the_slider_force_under_gravity_along_the_rails_is_the_rigid_one(order):
    """The 3-PRR under gravity along leg 1's rail (-x; the other rails at 120 and 240 deg take half
    of it): the slider force carries the slider's own weight, m_s g . d, beside its inertia and
    the link's root reaction. Against the rigid inverse dynamics (planar_robot.dynamics, by virtual
    power; gravity changes its forces by up to 3.8 N of 6.8), once the transient of gravity applied
    at t = 0 to undeformed links has died out (4.5e-3 of the peak after 10 ms, 2.9e-5 after
    0.1 s, measured), within 1e-3 of the peak from t = 0.2 s. The slider's weight with the wrong
    sign is off by 2 m_s g . d = 3.9 N on leg 1."""
    from ked_method.simulation import simulate_motion

    s = example("3prr", **{"trajectory.duration": 0.6, "gravity.vector": [-9.81, 0.0]})
    motion = commanded_motion(s, s.integration_times())
    tau, rigid = simulate_motion(s, motion, order=order).tau, rigid_driving(s, motion)
    still = rigid_driving(s.with_values({"gravity.vector": [0.0, 0.0]}), motion)
    assert np.abs(rigid - still).max() > 0.3 * np.abs(rigid).max()  # gravity is a large part of the force
    late = motion.t >= 0.2
    assert np.abs(tau[late] - rigid[late]).max() < 1e-3 * np.abs(rigid).max()


@pytest.mark.slow
@pytest.mark.parametrize("name, spacing, factors", [("mixed", None, (100, 100, 30)), ("3prr", 0.004, (10, 10, 10))])
def test_the_newton_inverse_with_ked2_cuts_the_reference_errors(name, spacing, factors, tmp_path):
    """The joint motion of the Newton inverse (ked2), played in exudyn-ancf, against the rigid
    inverse kinematics' command: the mixed robot's peak errors cut 100x in dx, dy and 30x in dphi,
    the 3-PRR's 10x (the 3-PRR's first mode, 58.8 Hz, needs splines every 4 ms: --spacing 0.004)."""
    from ked_method.newton_krylov import newton_krylov_method
    from studies.models import run_model

    s = example(name)
    options = {} if spacing is None else {"spacing": spacing}
    result = newton_krylov_method(s, model="ked2", **options)
    assert result.converged
    assert result.joint_motion().names == tuple(["t"] + [f"{'s' if p else 'theta'}_{i + 1}"
                                                         for i, p in enumerate(s.robot.prismatic)])
    before = run_model("exudyn-ancf", s)
    after = run_model("exudyn-ancf", s, result.joint_motion())
    for k, factor in enumerate(factors):
        assert np.abs(before.errors[:, k]).max() > factor * np.abs(after.errors[:, k]).max(), k


@pytest.mark.slow
def test_the_architectures_study_tabulates_every_robot_and_model(tmp_path):
    """Every robot in every model: measures, discrepancies against the reference (a PRR leg's
    rigid link included), the plot written."""
    import pandas as pd

    from studies.architectures import architectures_study
    from studies.study import study_from_dict

    rigid_prr = (ROBOTS / "mixed.toml").read_text().replace("slider_mass = 0.2", "slider_mass = 0.2\nflexible = [false]")
    assert rigid_prr.count("flexible = [false]") == 1
    (tmp_path / "mixed_rigid_prr.toml").write_text(rigid_prr)
    study = study_from_dict({
        "name": "arch", "kind": "architectures", "models": ["ked2", "exudyn-ancf", "rigid"],
        "reference": "exudyn-ancf", "base": {"trajectory": {"duration": 0.3}},
        "options": {"robots": ["3prr.toml", "mixed.toml", "3rrr_rigid_passive.toml",
                               str(tmp_path / "mixed_rigid_prr.toml")], "count": 3}}, folder=ROBOTS)
    architectures_study(study, tmp_path, jobs=1, cache=tmp_path / "cache", progress=False)
    table = pd.read_csv(tmp_path / "arch" / "cases.csv").set_index(["robot", "model"])
    assert table.loc[("3prr", "ked2"), "status"] == "ok" and table.loc[("3prr", "ked2"), "peak_dx"] < 5.0
    assert table.loc[("mixed", "ked2"), "l2_dy"] < 2.0 and abs(table.loc[("mixed", "ked2"), "f1_diff"]) < 0.5
    assert table.loc[("3prr", "ked2"), "max_w"] > 1e-5  # the gauges reached the table
    built = table.loc[("3rrr_rigid_passive", "ked2")]
    assert built.status == "ok" and built.l2_dphi < 2.0 and abs(built.f1_diff) < 0.5
    rigid_prr = table.loc[("mixed_rigid_prr", "ked2")]   # a PRR leg's rigid link: built (a constraint on z)
    assert rigid_prr.status == "ok" and rigid_prr.l2_dy < 2.0
    assert np.isnan(table.loc[("mixed", "rigid"), "peak_dx"])  # no discrepancy for a rigid model
    assert (tmp_path / "arch" / "discrepancies.png").stat().st_size > 0


def test_every_link_has_its_own_section_in_ked():
    """Per-link sections ([[robot.legs]] widths, heights) reach the KED links: the paper's robot
    with thicker active links and thinner passive ones agrees with exudyn-ancf (which builds each
    link from its own section) within 1 % in ked2's platform errors and 2 % in its moments'
    oscillating part, and differs from the same robot with the [links] section everywhere."""
    from studies.models import run_model

    legs = load_scenario(ROBOTS / "3rrr_paper.toml").values["robot"]["legs"]
    sections = [{**leg, "widths": [0.004, 0.003], "heights": [0.004, 0.0025]} for leg in legs]
    s = load_scenario(ROBOTS / "3rrr_paper.toml").with_values({"robot.legs": sections, "trajectory.duration": 0.8})
    assert s.robot.legs[0].links[1].height == 0.0025
    ked2, ref = run_model("ked2", s), run_model("exudyn-ancf", s)
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    for k in range(3):
        assert max(peak_and_l2(ked2.errors[:, k], ref.errors[:, k])) < 0.01, k
    for i in range(3):
        assert max(peak_and_l2(ked2.tau[:, i] - rigid[:, i], ref.tau[:, i] - rigid[:, i])) < 0.02, i
    plain = run_model("ked2", s.with_values({"robot.legs": legs}))
    assert np.abs(plain.errors - ked2.errors).max() > 0.3 * np.abs(ked2.errors).max()


def test_a_rigid_active_link_pins_its_passive_link_at_a_moving_elbow():
    """The paper's robot with rigid active links (flexible = [false, true]): each passive link is a
    pinned link whose root follows the rigid elbow, the motor's moment the rigid link's inertia
    and gravity plus the moment of the elbow pin's reaction. Against exudyn-ancf at converged
    settings (its moments' elastic part, 5e-6 N m, is below the default Newton tolerance and step:
    1e-8 relative, h = 2.5e-4 s): ked2's platform errors within 2 %, the moments within 1e-5 of
    their peak and their elastic part's peak within 10 %."""
    from studies.models import run_model

    legs = [{**leg, "flexible": [False, True]} for leg in load_scenario(ROBOTS / "3rrr_paper.toml").values["robot"]["legs"]]
    s = load_scenario(ROBOTS / "3rrr_paper.toml").with_values({
        "robot.legs": legs, "trajectory.duration": 0.8, "exudyn.newton_relative_tolerance": 1e-8,
        "exudyn.time_step": 2.5e-4})
    ked2, ref = run_model("ked2", s), run_model("exudyn-ancf", s)
    assert list(ked2.gauges)[:3] == ["w_1_2", "w_2_2", "w_3_2"]  # the passive links' gauges only
    for k in range(3):
        assert max(peak_and_l2(ked2.errors[:, k], ref.errors[:, k])) < 0.02, k
    rigid = rigid_driving(s, commanded_motion(s, s.output_times()))
    assert np.abs(ked2.tau - ref.tau).max() < 1e-5 * np.abs(ref.tau).max()
    for i in range(3):
        assert peak_and_l2(ked2.tau[:, i] - rigid[:, i], ref.tau[:, i] - rigid[:, i])[0] < 0.10, i
