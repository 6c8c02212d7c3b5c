"""Strain-gauge channels (SPEC section 10, `planar_robot.gauges`): the mid-span deflection w of every
flexible link relative to its chord and the bending strain eps of its +normal surface fibre.

- KED against closed forms: a simply supported Timoshenko link under a uniform load (the gauge rows
  of the element shape functions), the robot's gauges against its sampled deformed shapes (the
  paper's robot, the mixed robot, the 3-PRR), the strain of the 3-PRR's 10 x 1 mm strips read at
  half their height in the plane of motion;
- the models against each other on the paper case: ked against exudyn-ancf, exudyn-ancf against
  exudyn-ge (active links at the default meshes; passive links, whose mid-span strain is a small
  quantity the default meshes resolve to 3-4 %, at refined meshes), ked2 with the full FE model
  against the refined exudyn-ancf;
- the Exudyn sensors against the element interpolation of the node coordinates (even and odd
  numbers of elements: a mid-span node, or the middle of an element);
- the sign: eps / w against beam theory for each link's loading (a sign flip of either fails);
- the table: rigid models have no gauge columns, a file with gauges reads back, a wrong header is
  refused.
"""
from __future__ import annotations

import numpy as np
import pytest

from planar_robot import paper_case
from planar_robot.gauges import column_names, gauge_links
from planar_robot.response import COLUMNS, Response, read_response
from planar_robot.scenario import load_scenario
from studies.study import ROBOTS

LINKS = [(i, k) for i in (1, 2, 3) for k in (1, 2)]
NAMES = column_names(LINKS)


def peak_and_l2(model: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """The studies' discrepancies: | max|c_K| - max|c_R| | / max|c_R| and ||c_K - c_R|| / ||c_R||."""
    peak = abs(np.abs(model).max() - np.abs(reference).max()) / np.abs(reference).max()
    return peak, np.linalg.norm(model - reference) / np.linalg.norm(reference)


@pytest.fixture(scope="module")
def paper_runs():
    """The paper case on the three flexible models at their defaults (about 1 s in all)."""
    import ked_method
    import reference_exudyn

    sc = paper_case()
    return {"ked": ked_method.simulate(sc), "exudyn-ancf": reference_exudyn.simulate(sc, links="ancf"),
            "exudyn-ge": reference_exudyn.simulate(sc, links="ge")}


# --- KED against closed forms --------------------------------------------------------------------

@pytest.mark.parametrize("n_elements", [4, 5])      # mid-span a node, or inside an element
@pytest.mark.parametrize("slenderness", [67.0, 5.0])
def test_ked_gauge_of_a_simply_supported_link_under_a_uniform_load(n_elements, slenderness):
    """A link pinned at both ends (u = v = 0 at the root, v = 0 at the tip) under a uniform
    transverse load q in +y (consistent nodal loads): Timoshenko's mid-span deflection
    5 q L^4 / (384 EI) + q L^2 / (8 kappa G A), and moment q L^2 / 8 bending it towards +y, so
    th' = -q L^2 / (8 EI) and the +normal fibre is stretched: eps = q L^2 h / (16 EI) > 0. The
    element holds the exact static solution (th cubic, shear strain linear), so this is exact."""
    from ked_method import element as el
    from ked_method import link as lk
    from ked_method.gauges import gauge_rows, readings_to_gauges, undeformed_readings
    from ked_method.layout import section_of
    from ked_method.terms import Terms

    L = 0.2
    scenario = paper_case().with_values({"links.height": L / slenderness})
    section, h, n = section_of(scenario.links), scenario.links.height, n_elements
    link = lk.assemble_link(section, L, n, Terms())
    Phi = lk.link_basis(link, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(n, "v")], [])
    q = 40.0  # N/m
    xi, weights = np.polynomial.legendre.leggauss(4)  # N_v is quartic: exact
    xi, weights = (xi + 1) / 2, weights / 2
    Le = L / n
    load = np.zeros(link.n_dof)
    for e in range(n):
        load[lk.element_dofs(e)] += q * Le * weights @ el.shape_v(xi, Le, link.shear_flexibility)
    dofs = Phi @ np.linalg.solve(Phi.T @ link.K @ Phi, Phi.T @ load)
    w, eps = readings_to_gauges(undeformed_readings(L) + gauge_rows(L, n, link.shear_flexibility) @ dofs, h)
    EI, kGA = section.bending_stiffness, section.shear_stiffness
    assert w == pytest.approx(5 * q * L**4 / (384 * EI) + q * L**2 / (8 * kGA), rel=1e-9)
    assert eps == pytest.approx(q * L**2 * h / (16 * EI), rel=1e-9)
    assert w > 0 and eps > 0


@pytest.mark.parametrize("robot,order,elements", [("paper", 1, 4), ("paper", 2, 4), ("paper", 1, 5),
                                                  ("mixed", 1, 4), ("mixed", 2, 4), ("3prr", 1, 5)])
def test_ked_deflections_are_those_of_its_deformed_shapes(robot, order, elements):
    """The gauges' deflection, from the reduced coordinates through the link blocks of T(t), equals
    the one measured on the deformed centre lines of `deformed_shapes` (global coordinates, through
    the full transformation T Q), for ked and ked2 (Q1 + Q2), a mid-span node or the middle of an
    element, on the paper's robot and on robots with PRR legs (a slider link: its root held at the
    slider, its tip at the platform joint). (ked2 without its platform kinematics: the shapes leave
    out its c(Q1), the gauges do not; `test_ked2_with_the_full_fe_model_agrees_with_refined_exudyn_ancf`
    checks that.) Both are the same numbers by two routes: they agree to round-off, measured at most
    1.3e-11 of the peak (the passive and slider links' 4-5 um deflections out of positions of
    0.2-0.4 m: 1e-16 relative in the positions is 1e-11 of w); 1e-9 allows for that."""
    import ked_method
    from ked_method.shapes import deformed_shapes
    from planar_robot.shapes import ACTIVE, PASSIVE

    base = paper_case() if robot == "paper" else load_scenario(ROBOTS / f"{robot}.toml")
    sc = base.with_values({"trajectory.duration": 0.6, "discretization.elements_per_link": elements,
                           "ked.platform_kinematics": False})
    response = ked_method.simulate(sc, order=order)
    points = deformed_shapes(sc, points_per_link=21, order=order).points  # point 10 is at L/2
    links = gauge_links(sc)
    assert len(links) == sum(len(leg.link_lengths) for leg in sc.robot.legs)  # every link is gauged
    for i, k, _, _ in links:
        # a leg's links from the base in the gauges; a slider link sits in the shapes' distal slot
        slot = PASSIVE if k == 2 or sc.robot.legs[i - 1].prismatic else ACTIVE
        root, mid, tip = (points[:, i - 1, slot, j] for j in (0, 10, -1))
        chord = tip - root
        normal = np.stack([-chord[:, 1], chord[:, 0]], -1) / np.linalg.norm(chord, axis=-1)[:, None]
        expected = np.einsum("na,na->n", mid - 0.5 * (root + tip), normal)
        assert np.abs(response.gauges[f"w_{i}_{k}"] - expected).max() < 1e-9 * np.abs(expected).max(), (i, k)


# --- the models against each other ---------------------------------------------------------------

@pytest.mark.slow
def test_ked_agrees_with_exudyn_ancf_on_the_paper_case(paper_runs):
    """Mid-span deflection and strain of all six links, peak and relative L2 (measured: w at most
    1.2 % / 1.6 %, eps 1.9 % / 2.0 %, largest on the passive links)."""
    ked, ancf = paper_runs["ked"], paper_runs["exudyn-ancf"]
    assert list(ked.gauges) == list(ancf.gauges) == NAMES
    for name in NAMES:
        peak, l2 = peak_and_l2(ked.gauges[name], ancf.gauges[name])
        assert peak < 0.03 and l2 < 0.03, (name, peak, l2)


@pytest.mark.slow
def test_exudyn_ancf_agrees_with_exudyn_ge_on_the_active_links(paper_runs):
    """The active links at the default meshes (4 cubic ANCF, 8 linear GE elements): measured at most
    0.17 % peak, 0.34 % L2."""
    ancf, ge = paper_runs["exudyn-ancf"], paper_runs["exudyn-ge"]
    for i in (1, 2, 3):
        for kind in ("w", "eps"):
            peak, l2 = peak_and_l2(ge.gauges[f"{kind}_{i}_1"], ancf.gauges[f"{kind}_{i}_1"])
            assert peak < 0.01 and l2 < 0.01, (kind, i, peak, l2)


@pytest.fixture(scope="module")
def refined_runs():
    """The first half of the paper case on refined meshes: exudyn-ancf with 16 elements per link,
    exudyn-ge with 32 (about 2 s in all)."""
    import reference_exudyn

    sc = paper_case().with_values({"trajectory.duration": 0.75})
    return {"exudyn-ancf": reference_exudyn.simulate(sc.with_values({"discretization.elements_per_link": 16}),
                                                     links="ancf"),
            "exudyn-ge": reference_exudyn.simulate(sc.with_values({"exudyn.ge_element_factor": 8}), links="ge"),
            "scenario": sc}


@pytest.mark.slow
def test_exudyn_ancf_agrees_with_exudyn_ge_on_the_passive_links_when_refined(refined_runs):
    """The passive links' mid-span deflection is about 5 um (their moment is the small inertia load
    of a link pinned at both ends); at the default meshes GE (8 linear elements) gives it 2.5 % low
    and its strain 3 % low, ANCF (4 cubic elements) its nodal strain 3.9 % high (Hermite
    interpolation of a quartic deflection: 2 / (3 n^2) = 4.2 % at n = 4), so the defaults differ by
    7 % in eps. Refined (ANCF 16, GE 32 elements) the two agree to 0.11 % (w) and 0.46 % (eps)."""
    ancf, ge = refined_runs["exudyn-ancf"], refined_runs["exudyn-ge"]
    for i in (1, 2, 3):
        for kind in ("w", "eps"):
            peak, l2 = peak_and_l2(ge.gauges[f"{kind}_{i}_2"], ancf.gauges[f"{kind}_{i}_2"])
            assert peak < 0.01 and l2 < 0.01, (kind, i, peak, l2)


@pytest.mark.slow
def test_ked2_with_the_full_fe_model_agrees_with_refined_exudyn_ancf(refined_runs):
    """ked2 with the full FE model (`modes_per_link = -1`) against the converged reference, all 12
    gauges: measured at most 0.17 % peak / 0.18 % L2 in w, 0.25 % / 0.28 % in eps (full paper
    case). Its passive links' gauges need the platform kinematics of its second pass in the tip,
    c = -1/2 eps1^2 (C_j - P) with the first pass's eps1: without c they were 21 % off (L2), with
    the total eps in place of eps1 4 %. (The default reduced ked2, two fixed-interface modes per
    link, is 1.9 % / 3.5 % L2 off on the passive links: the modes a mid-span curvature needs.)"""
    import ked_method

    sc = refined_runs["scenario"].with_values({"ked.modes_per_link": -1})
    ked2 = ked_method.simulate(sc, order=2)
    for name in NAMES:
        peak, l2 = peak_and_l2(ked2.gauges[name], refined_runs["exudyn-ancf"].gauges[name])
        assert peak < 0.01 and l2 < 0.01, (name, peak, l2)


@pytest.mark.parametrize("links,elements", [("ancf", 4), ("ancf", 5), ("ge", 8), ("ge", 9)])
def test_exudyn_gauge_sensors_read_the_element_interpolation(links, elements):
    """The sensors sit where the gauges say: root, mid-span and tip positions equal the element
    interpolation of the node coordinates (cubic Hermite for ANCF, linear for GE: local x in [0, Le]
    and [-Le/2, Le/2]), and the curvature equals the element's (ANCF: r' x r'' / |r'|^2 of the
    Hermite centre line; GE: (th2 - th1) / Le), the mean of both sides at a mid-span node."""
    from reference_exudyn.shapes import centre_line
    from reference_exudyn.solver import run

    sc = paper_case().with_values({"trajectory.duration": 0.3})
    result = run(sc, links=links, elements_per_link=elements, node_sensors=True)
    lengths = sc.robot.legs[0].link_lengths
    for j, (i, k) in enumerate(LINKS):
        nodes, L = result.nodes[i - 1][k - 1], lengths[k - 1]
        points = centre_line(links, nodes, L, 3)  # x = 0, L/2, L
        assert np.abs(points - result.gauge_points[:, j]).max() < 1e-12

        def curvature(e: int, xi: float) -> np.ndarray:
            Le = L / elements
            if links == "ge":
                return (nodes[:, e + 1, 2] - nodes[:, e, 2]) / Le
            q = [nodes[:, e, :2], nodes[:, e, 2:4], nodes[:, e + 1, :2], nodes[:, e + 1, 2:4]]
            # d/dx and d2/dx2 of the cable's S1..S4 (`_hermite`: 1 - 3 xi^2 + 2 xi^3, Le (xi - 2 xi^2 + xi^3), ...)
            S1 = np.array([-6 * xi + 6 * xi**2, Le * (1 - 4 * xi + 3 * xi**2), 6 * xi - 6 * xi**2,
                           Le * (-2 * xi + 3 * xi**2)]) / Le
            S2 = np.array([-6 + 12 * xi, Le * (-4 + 6 * xi), 6 - 12 * xi, Le * (-2 + 6 * xi)]) / Le**2
            r1, r2 = sum(a * b for a, b in zip(S1, q)), sum(a * b for a, b in zip(S2, q))
            return (r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]) / np.sum(r1**2, axis=1)

        m = elements // 2
        kappa = curvature(m, 0.5) if elements % 2 else 0.5 * (curvature(m - 1, 1.0) + curvature(m, 0.0))
        assert np.abs(kappa - result.gauge_curvature[:, j]).max() < 1e-8 * np.abs(kappa).max()


# --- the sign ------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("model", ["ked", "exudyn-ancf", "exudyn-ge"])
def test_strain_and_deflection_have_the_sign_and_ratio_of_beam_theory(paper_runs, model):
    """eps / w at mid-span, where |w| exceeds a fifth of its peak, against beam theory. A link bent
    towards its +normal side (w > 0) curves with kappa < 0 at mid-span, so its +normal fibre is
    stretched: eps = -kappa h / 2 > 0, the same sign as w. Magnitudes:
    - active link, clamped at the motor and loaded by the elbow's transverse force P: relative to
      its chord w(L/2) = -P L^3 / (16 EI), kappa(L/2) = P L / (2 EI): eps / w = 4 h / L^2;
    - passive link, pinned at both ends under its transverse inertia load (linear along it; its
      antisymmetric part gives neither w nor kappa at mid-span): as for a uniform load q,
      w = 5 q L^4 / (384 EI), kappa = -q L^2 / (8 EI): eps / w = 4.8 h / L^2.
    Measured: 3.99-4.00 (active), 4.94 (ked), 5.00 (ANCF: its nodal curvature is 4 % high at 4
    elements), 4.77 (GE) for the passive links. A sign flip of w or eps gives a negative ratio."""
    response = paper_runs[model]
    for (i, k, L, h) in gauge_links(paper_case()):
        w, eps = response.gauges[f"w_{i}_{k}"], response.gauges[f"eps_{i}_{k}"]
        large = np.abs(w) > 0.2 * np.abs(w).max()
        ratio = eps[large] / w[large] * L**2 / h
        expected, tolerance = (4.0, 0.03) if k == 1 else (4.8, 0.06)
        assert np.all(ratio > 0), (i, k)
        assert np.abs(ratio / expected - 1).max() < tolerance, (i, k, ratio.min(), ratio.max())


def test_the_strain_of_a_strip_is_read_at_its_height_in_the_plane_of_motion():
    """The 3-PRR's links are 10 mm x 1 mm strips, 1 mm (`links.height`) in the plane of motion:
    the surface fibre is at h/2 = 0.5 mm from the centre line, not at half the width. Each link is
    pinned at both ends; ked's default reduced link (two fixed-interface modes) reads its mid-span
    w and curvature from the first mode alone (the second, antisymmetric, has neither there), a
    half sine w = a sin(pi x / L): kappa(L/2) = -a pi^2 / L^2, so eps / w = pi^2 h / (2 L^2)
    exactly (measured 4.9454 / 4.9348: the first mode at 4 elements, +0.2 %). A fibre distance
    taken from the width would be 10 times that."""
    import ked_method

    sc = load_scenario(ROBOTS / "3prr.toml").with_values({"trajectory.duration": 0.6})
    response = ked_method.simulate(sc)
    for i, leg in enumerate(sc.robot.legs, 1):
        (L,), (section,) = leg.link_lengths, leg.links
        assert (section.width, section.height) == (0.01, 0.001)
        w, eps = response.gauges[f"w_{i}_1"], response.gauges[f"eps_{i}_1"]
        large = np.abs(w) > 0.2 * np.abs(w).max()
        ratio = eps[large] / w[large] * L**2 / section.height
        assert np.abs(ratio / (np.pi**2 / 2) - 1).max() < 0.01, (i, ratio.min(), ratio.max())


# --- the table -----------------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["rigid", "exudyn-rigid"])
def test_rigid_models_write_exactly_the_seven_columns(tmp_path, model):
    from studies.models import run_model

    sc = paper_case().with_values({"trajectory.duration": 0.1})
    response = run_model(model, sc)
    assert response.gauges == {} and response.names == COLUMNS and response.columns.shape[1] == 7
    response.write_csv(tmp_path / "response.csv")
    assert (tmp_path / "response.csv").read_text().splitlines()[0] == ",".join(COLUMNS)


def test_a_response_with_gauges_reads_back_and_a_wrong_header_is_refused(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    values = {name: np.sin(t + j) * 1e-4 for j, name in enumerate(NAMES)}
    response = Response(t, 0 * t, 2 * t, 3 * t, np.column_stack([t, t, t]), values)
    path = tmp_path / "response.csv"
    response.write_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == ",".join(COLUMNS + NAMES)
    back = read_response(path)
    assert list(back.gauges) == NAMES and back.names == COLUMNS + NAMES
    np.testing.assert_allclose(back.columns, response.columns, rtol=1e-10, atol=1e-20)
    assert list(back.to_frame().columns) == COLUMNS + NAMES
    for wrong in (COLUMNS + NAMES[6:] + NAMES[:6],             # eps before w
                  COLUMNS + NAMES[:6] + NAMES[7:] + NAMES[6:7],  # eps in another order
                  COLUMNS + ["w_1_1"],                            # a w without its eps
                  COLUMNS + ["w_1_1", "w_1_1", "eps_1_1", "eps_1_1"],
                  COLUMNS + ["strain", "w_1_1"],
                  ["t", "dx", "dy", "dphi", "tau1", "tau2"] + NAMES[:1] + NAMES[6:7]):
        bad = tmp_path / "bad.csv"
        bad.write_text(",".join(wrong) + "\n" + ",".join(["0"] * len(wrong)) + "\n")
        with pytest.raises(ValueError, match="header"):
            read_response(bad)
    short = tmp_path / "short.csv"
    short.write_text(header + "\n" + ",".join(["0"] * 7) + "\n")
    with pytest.raises(ValueError, match="columns"):
        read_response(short)


def test_a_study_caches_and_tabulates_the_seven_channels_only(tmp_path):
    """The studies read the platform errors and moments: a sweep's cache entry of a flexible
    model holds the seven channels (no gauges), and its case table no gauge column."""
    import flex3rrr as fx

    table = fx.run_study({"name": "gauges", "models": ["ked"], "base": {"trajectory": {"duration": 0.1}},
                          "sweep": {"grid": {"links.height": [0.003]}}},
                         out=tmp_path / "results", jobs=1, cache=tmp_path / "cache")
    entries = list((tmp_path / "cache").glob("*/response.csv"))
    assert len(entries) == 1 and entries[0].read_text().splitlines()[0] == ",".join(COLUMNS)
    assert not [c for c in table.columns if c.startswith(("w_", "eps_"))]
