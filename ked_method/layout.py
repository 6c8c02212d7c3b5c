"""The layout of the robot's independent coordinates Q in the KED model (docs/models.md and docs/howto/robot.md).

Owns the built robot: its links (`LinkModel`: reduced matrices, kind, and the columns of Q each
link's transformation T_k touches), the layout of Q and the robot's constant data (`RobotModel`),
their construction from a scenario (`build_robot`, cached), the robots it can build
(`check_supported`), the link section (`section_of`), the modes kept per link (`modes_of`) and
the basis of a rigid link (`rigid_basis`).

Independent coordinates Q (the paper's decoupling), per leg i:
  RRR: [eta_a (active link interior), d_B (elbow translation, global), eta_p (passive link interior)];
  RRR with a rigid passive link: [eta_a, nu], nu = n_p . d_B the elbow's translation across the
       rigid link (n_p = R_p J e_1): its rigid length ties the elbow's translation along it to the
       platform joint's, e_p . d_B = e_p . d_C to first order (`constraints`);
  PRR, and RRR with a rigid active link: [eta (the distal link's interior)]: the slider (or the rigid
       active link's elbow) follows its prescribed motion exactly, so the link's root translations
       are zero in its frame (pinned: its rotation free);
  PRR with a rigid link, and RRR with two rigid links: nothing: the rigid link joins the platform
       joint C to a point B of prescribed motion (the slider, the rigid elbow), so |L e + d_C| = L is
       a constraint on z itself, G z = e^T [I | J (C_j - P)] z = 0 to first order (`constraints`:
       the robot is integrated on the null space of these rows, z = N(t) zeta + z_p);
then z = (dx, dy, eps) of the platform. With servo drives (`ked_method.servo`) each leg has its
joint deviation e besides: an RRR leg's the first coordinate of eta_a (the active link's root
rotation), a PRR leg's after its link's eta (in that link's columns after z). The legs couple only through z. Link kinds: `active` (root
clamped to the motor, tip at the elbow), `passive` (root at the elbow, tip at the platform joint),
`pinned` (root pinned at a point that follows a prescribed motion: a PRR leg's slider, the elbow of
a rigid active link; tip at the platform joint; the passive link's basis, its root translations
held at zero, so that its root rows give that point's reaction); on an RRR leg with a rigid
passive link, `active_on_rigid` (an active link whose tip, the elbow d_B, follows nu and z) and
`rigid` (the passive link as a rigid body: its FE model on the basis of its rigid-body motions,
the translations of its two ends [u_r, v_r, u_t, v_t] interpolated linearly, no strain energy,
`rigid_basis`; its coordinates from nu and z, no interior ones); `rigid_pinned` (a rigid link from
a point of prescribed motion to the platform joint: the rigid basis with its root translations
held at zero, its tip R^T d_C on z alone; its rigid inertia follows d_C, its root rows give the
pin's reaction, and its leg's constraint force is the multiplier of its length, `driving`).

Every leg of docs/howto/robot.md is built, each link flexible or rigid; `check_supported` is where a
leg this layout does not build would be refused by name.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.errors import ScenarioError

from . import link as lk
from . import matrices as mx
from . import moving_frame as mf
from .servo import ServoGains, ServoModel, check_servo_legs, scenario_gains, servo_link, servo_model, slider_link
from .terms import Terms

if TYPE_CHECKING:
    from planar_robot.description import Links, Scenario

DEFAULT_MODES = 2  # fixed-interface modes per link when the scenario does not say
ACTIVE_KINDS = ("active", "active_on_rigid")  # clamped to a motor
FLEXIBLE_KINDS = ("active", "active_on_rigid", "passive", "pinned")  # the links with strain (not rigid)
KIND_ORDER = {"active": 0, "active_on_rigid": 1, "passive": 2, "rigid": 3, "pinned": 4, "rigid_pinned": 5}


@dataclass(frozen=True)
class LinkModel:
    """One link of the robot: its reduced matrices and where it sits in Q."""

    chain: int
    kind: str             # "active", "passive", "pinned", "active_on_rigid", "rigid" or "rigid_pinned"
                          # (module docstring)
    reduced: mf.ReducedLink
    columns: np.ndarray   # columns of Q this link's T_k touches: [eta, d_B] (active), [d_B, eta, z]
                          # (passive), [eta, z] (pinned), [eta, nu, z] (active_on_rigid), [nu, z] (rigid),
                          # [z] (rigid_pinned)
    n_boundary: int

    runs: tuple[tuple[slice, slice], ...] = ()  # columns as contiguous runs (see `column_runs`)

    @property
    def active(self) -> bool:
        """Clamped to a motor (its leg's driving moment): an active link, on an elastic elbow or on a
        rigid passive link."""
        return self.kind in ACTIVE_KINDS

    @property
    def boundary_columns(self) -> np.ndarray:
        """The columns of Q its boundary translations follow through T_b: d_B (active link), d_B
        then z (passive link), z (pinned and rigid_pinned links), nu then z (active_on_rigid and rigid
        links)."""
        n_eta = self.reduced.size - self.n_boundary
        if self.kind == "passive":
            return np.r_[self.columns[:2], self.columns[2 + n_eta:]]
        return self.columns[n_eta:]

    @property
    def interior_columns(self) -> np.ndarray:
        """The columns of Q of its interior coordinates eta (identity rows of T)."""
        n_eta = self.reduced.size - self.n_boundary
        return self.columns[2:2 + n_eta] if self.kind == "passive" else self.columns[:n_eta]


def column_runs(columns: np.ndarray) -> tuple[tuple[slice, slice], ...]:
    """Columns as contiguous runs: (slice in the link's column list, slice in Q)."""
    breaks = np.flatnonzero(np.diff(columns) != 1) + 1
    starts, ends = np.r_[0, breaks], np.r_[breaks, len(columns)]
    return tuple((slice(int(a), int(b)), slice(int(columns[a]), int(columns[b - 1]) + 1)) for a, b in zip(starts, ends))


def link_model(chain: int, kind: str, reduced: mf.ReducedLink, columns: np.ndarray) -> LinkModel:
    """The link of `chain` on the given columns of Q (its boundary: the 2 tip translations of an
    active link, the 4 root and tip translations of a passive, pinned or rigid link)."""
    return LinkModel(chain, kind, reduced, columns, 2 if kind in ACTIVE_KINDS else 4, column_runs(columns))


@dataclass(frozen=True, eq=False)  # compared and hashed by identity: kernel inputs are cached per model
class RobotModel:
    """The assembled robot: its links and the layout of Q ([chain 1, chain 2, chain 3, z])."""

    links: list[LinkModel]
    size: int
    z_columns: np.ndarray
    platform_mass: np.ndarray  # diag(m, m, I)
    terms: Terms
    alpha: float
    beta: float
    gravity: np.ndarray
    root_curvature: list[np.ndarray | None]  # per leg: row giving k at the active root from y_a (None: PRR)
    bending_stiffness: np.ndarray     # per leg: EI of its active link (its root moment; 0 on a PRR leg)
    chains: list[slice]               # the columns of each chain (coupled only through z)
    rigid: Scenario                   # the rigid robot of the links' masses (its joint forces give N0)
    servo: ServoModel | None = None   # servo drives: e_i per leg (`ked_method.servo`); None: prescribed


def link_groups(model: RobotModel) -> list[list[LinkModel]]:
    """The links by kind and reduced model (active, active_on_rigid, passive, rigid, pinned links,
    each of one length and section): each group shares its matrices and is batched."""
    groups: dict[tuple[str, int], list[LinkModel]] = {}
    for lm in model.links:
        groups.setdefault((lm.kind, id(lm.reduced)), []).append(lm)
    return sorted(groups.values(), key=lambda g: KIND_ORDER[g[0].kind])


def stack_chains(x: np.ndarray, chains: list[int]) -> np.ndarray:
    """(n, 3, ...) -> (len(chains) n, ...), chain after chain: the batch order of a link group."""
    x = np.moveaxis(x[:, chains], 1, 0)
    return x.reshape((-1,) + x.shape[2:])


def check_supported(scenario: Scenario) -> None:
    """Every robot of RRR and PRR legs, each link of its own length and section, flexible or rigid,
    is built (module docstring): nothing is refused any more. Kept as the one place that would
    refuse, by name, a leg this layout does not build."""
    for i, leg in enumerate(scenario.robot.legs, 1):
        if leg.kind not in ("RRR", "PRR"):  # (the scenario's own validation refuses these first)
            raise ScenarioError(f"'robot.legs' leg {i}: 'kind' = {leg.kind!r}: the KED models build RRR and PRR legs")


def rigid_basis(link: lk.Link) -> np.ndarray:
    """Phi (n_dof, 4) of a link's rigid-body motions in its frame, y = [u_r, v_r, u_t, v_t] (the
    translations of its root and tip): u and v linear in x, th = (v_t - v_r) / L and k = 0 at every
    node. The elements reproduce these fields exactly (no bending or shear strain); the axial strain
    (u_t - u_r) / L is the link's rigid length, which the leg's coordinates hold (`constraints`),
    so the reduced link has no stiffness. The field is the exact rigid motion for any rotation psi
    of the link, L sin psi = v_t - v_r, when u_t - u_r = -L (1 - cos psi) (second order in KED)."""
    Phi = np.zeros((link.n_dof, 4))
    L = link.length
    for node in range(link.n_elements + 1):
        x = node * link.element_length
        Phi[lk.dof(node, "u"), [0, 2]] = (1.0 - x / L, x / L)
        Phi[lk.dof(node, "v"), [1, 3]] = (1.0 - x / L, x / L)
        Phi[lk.dof(node, "th"), [1, 3]] = (-1.0 / L, 1.0 / L)
    return Phi


def section_of(links: Links) -> mx.Section:
    """A link's section from its material and cross-section (`planar_robot.description.Links`)."""
    return mx.Section(links.mass_per_length, links.rotary_inertia_per_length, links.axial_stiffness,
                      links.bending_stiffness, links.shear_stiffness)


def modes_of(scenario: Scenario) -> int:
    """Fixed-interface modes kept per link (negative: the full FE model), from the `[ked]` section."""
    return int(getattr(scenario.ked, "modes_per_link", DEFAULT_MODES))


_BUILT: dict[str, RobotModel] = {}  # the last few robots built: design loops and iterations rerun them
# the last few FE links assembled: a robot's links alike (an active and a passive link of one
# section and length) and its full FE model beside its reduced one (the estimate's truncation)
_ASSEMBLED: dict[str, lk.Link] = {}


def remembered(store: dict, key: Hashable, make):
    """store[key], made by make() if absent; the store keeps the last 8 (its values immutable)."""
    if key not in store:
        if len(store) >= 8:
            store.pop(next(iter(store)))
        store[key] = make()
    return store[key]


def build_robot(scenario: Scenario, terms: Terms, modes: int | None = None,
                servo: ServoGains | None = None) -> RobotModel:
    """Links with their bases and the layout of the independent coordinates Q (cached by the
    scenario values it reads, the terms, the modes and the servo: a model is immutable). servo:
    the servo drives' gains (`ked_method.servo`: each RRR leg's root rotation a coordinate); None:
    the scenario's drive (`servo.scenario_gains`: None for the prescribed drive, the paper's model)."""
    servo = scenario_gains(scenario) if servo is None else servo
    d = scenario.sections(("robot", "links", "discretization", "damping", "gravity"))
    key = repr((d["robot"], d["links"], d["discretization"]["elements_per_link"], d["damping"], d["gravity"],
                terms, modes) + ((servo,) if servo is not None else ()))
    return remembered(_BUILT, key, lambda: _build_robot(scenario, terms, modes, servo))


def assembled_link(section: mx.Section, length: float, n_elements: int, terms: Terms,
                   end_masses: tuple[float, float]) -> lk.Link:
    """`link.assemble_link`, cached by its arguments (a link is immutable: every basis and
    reduction reads it)."""
    return remembered(_ASSEMBLED, repr((section, length, n_elements, terms, end_masses)),
                      lambda: lk.assemble_link(section, length, n_elements, terms, end_masses))


def _build_robot(scenario: Scenario, terms: Terms, modes: int | None, servo: ServoGains | None = None
                 ) -> RobotModel:
    r, n_e = scenario.robot, scenario.discretization.elements_per_link
    masses = (r.lumped_mass, r.lumped_mass)
    check_supported(scenario)
    if servo is not None:
        check_servo_legs(scenario)
    tip = n_e
    reduced: dict[tuple[bool | None, float, Links], mf.ReducedLink] = {}

    def reduced_link(clamped: bool | None, length: float, links: Links, rotor: float | None = None,
                     slider: float | None = None) -> mf.ReducedLink:
        """One reduced model per root condition (None: a rigid link; a clamped link with a rotor
        inertia: on a servo, its root rotation free; a pinned link with a slider mass: on a servo
        slider), length and section (links alike share it)."""
        if slider is not None:
            key = (("slider", slider), length, links)
            if key not in reduced:
                reduced[key] = slider_link(reduced_link(False, length, links), slider)
            return reduced[key]
        if rotor is not None:
            key = (("servo", rotor), length, links)
            if key not in reduced:
                reduced[key] = servo_link(assembled_link(section_of(links), length, n_e, terms, masses), modes, rotor)
            return reduced[key]
        if (clamped, length, links) not in reduced:
            link = assembled_link(section_of(links), length, n_e, terms, masses)
            if clamped is None:  # a rigid body: its end translations, no strain energy (`rigid_basis`)
                rl = mf.reduce_link(link, rigid_basis(link))
                reduced[(clamped, length, links)] = replace(rl, K=np.zeros_like(rl.K))
                return reduced[(clamped, length, links)]
            if clamped:  # an active link, clamped to the motor; the tip translations are its boundary
                basis = lk.link_basis(link, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")],
                                      [lk.dof(tip, "u"), lk.dof(tip, "v")], modes)
            else:  # pinned at both ends: root and tip translations (a pinned link's root held at zero)
                basis = lk.link_basis(link, [], [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(tip, "u"), lk.dof(tip, "v")],
                                      modes)
            reduced[(clamped, length, links)] = mf.reduce_link(link, basis)
        return reduced[(clamped, length, links)]

    legs, col, chains, roots = [], 0, [], []
    after_z: dict[int, np.ndarray] = {}  # per leg the columns of its link after z (a servo slider's e)
    for i, leg in enumerate(r.legs):
        start = col
        rotor = None if servo is None else float(servo.rotor_inertia[i])
        if leg.kind == "RRR" and leg.flexible[0] and not leg.flexible[1]:
            ra = reduced_link(True, leg.link_lengths[0], leg.links[0], rotor)
            rr = reduced_link(None, leg.link_lengths[1], leg.links[1])
            na = ra.size - 2
            # leg layout [eta_a, nu]: the active link's columns one run (+ z), the rigid link's [nu] (+ z)
            eta_a, nu = np.arange(col, col + na), np.array([col + na])
            col += na + 1
            legs.append([("active_on_rigid", ra, np.concatenate([eta_a, nu])), ("rigid", rr, nu)])
            roots.append(ra.Phi[lk.dof(0, "k")])
        elif leg.kind == "RRR" and leg.flexible[0]:
            ra = reduced_link(True, leg.link_lengths[0], leg.links[0], rotor)
            rp = reduced_link(False, leg.link_lengths[1], leg.links[1])
            na, np_ = ra.size - 2, rp.size - 4
            # leg layout [eta_a, d_B, eta_p]: each link's columns are then one run (+ z)
            eta_a = np.arange(col, col + na)
            d_b = np.arange(col + na, col + na + 2)
            eta_p = np.arange(col + na + 2, col + na + 2 + np_)
            col += na + np_ + 2
            legs.append([("active", ra, np.concatenate([eta_a, d_b])), ("passive", rp, np.concatenate([d_b, eta_p]))])
            roots.append(ra.Phi[lk.dof(0, "k")])
        elif not leg.flexible[-1]:  # a rigid link from a point of prescribed motion: a constraint on z
            rr = reduced_link(None, leg.link_lengths[-1], leg.links[-1])
            legs.append([("rigid_pinned", rr, np.arange(col, col))])
            roots.append(None)
        elif servo is not None:  # a PRR leg's link on a servo slider: its e after z (`servo.slider_link`)
            rs = reduced_link(False, leg.link_lengths[-1], leg.links[-1], slider=leg.slider_mass + rotor)
            ns = rs.size - 4
            legs.append([("pinned", rs, np.arange(col, col + ns))])
            after_z[i] = np.array([col + ns])
            col += ns + 1
            roots.append(None)
        else:  # a PRR leg's link, or the passive link of a rigid active link: pinned at a moving point
            rs = reduced_link(False, leg.link_lengths[-1], leg.links[-1])
            ns = rs.size - 4
            legs.append([("pinned", rs, np.arange(col, col + ns))])
            col += ns
            roots.append(None)
        chains.append(slice(start, col))
    z = np.arange(col, col + 3)
    links = [link_model(i, kind, rl, columns if kind == "active" else np.concatenate([columns, z, after_z.get(i, np.zeros(0, np.int64))]))
             for i, leg_links in enumerate(legs) for kind, rl, columns in leg_links]
    # the rigid robot the links' masses make: no end masses when the model leaves them out
    rigid = scenario if terms.lumped_mass else scenario.with_values({"robot.lumped_mass": 0.0})
    return RobotModel(links, col + 3, z, np.array([r.platform_mass, r.platform_mass, r.platform_inertia]),
                      terms, scenario.damping.mass_proportional, scenario.damping.stiffness_proportional,
                      np.asarray(scenario.gravity.vector, float), roots,
                      np.array([leg.links[0].bending_stiffness if leg.kind == "RRR" and leg.flexible[0] else 0.0
                                for leg in r.legs]),
                      chains, rigid, None if servo is None else servo_model(servo, chains, after_z, scenario))
