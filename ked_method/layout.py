"""The layout of the robot's independent coordinates Q in the KED model (SPEC sections 7, 10).

Owns the built robot: its links (`LinkModel`: reduced matrices, kind, and the columns of Q each
link's transformation T_k touches), the layout of Q and the robot's constant data (`RobotModel`),
their construction from a scenario (`build_robot`, cached), the robots it can build
(`check_supported`), the link section (`section_of`) and the modes kept per link (`modes_of`).

Independent coordinates Q (the paper's decoupling), per leg i:
  RRR: [eta_a (active link interior), d_B (elbow translation, global), eta_p (passive link interior)];
  PRR, and RRR with a rigid active link: [eta (the distal link's interior)]: the slider (or the rigid
       active link's elbow) follows its prescribed motion exactly, so the link's root translations
       are zero in its frame (pinned: its rotation free);
then z = (dx, dy, eps) of the platform. The legs couple only through z. Link kinds: `active` (root
clamped to the motor, tip at the elbow), `passive` (root at the elbow, tip at the platform joint),
`pinned` (root pinned at a point that follows a prescribed motion: a PRR leg's slider, the elbow of
a rigid active link; tip at the platform joint; the passive link's basis, its root translations
held at zero, so that its root rows give that point's reaction).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planar_robot.errors import ScenarioError

from . import link as lk
from . import matrices as mx
from . import moving_frame as mf
from .terms import Terms

if TYPE_CHECKING:
    from planar_robot.description import Links, Scenario

DEFAULT_MODES = 2  # fixed-interface modes per link when the scenario does not say


@dataclass(frozen=True)
class LinkModel:
    """One link of the robot: its reduced matrices and where it sits in Q."""

    chain: int
    kind: str             # "active", "passive" or "pinned" (module docstring)
    reduced: mf.ReducedLink
    columns: np.ndarray   # columns of Q this link's T_k touches: [eta, d_B], [d_B, eta, z] or [eta, z]
    n_boundary: int

    runs: tuple[tuple[slice, slice], ...] = ()  # columns as contiguous runs (see `column_runs`)

    @property
    def active(self) -> bool:
        return self.kind == "active"

    @property
    def boundary_columns(self) -> np.ndarray:
        """The columns of Q its boundary translations follow through T_b: d_B (active link), d_B
        then z (passive link), z (pinned link)."""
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
    active link, the 4 root and tip translations of a passive or pinned link)."""
    return LinkModel(chain, kind, reduced, columns, 2 if kind == "active" else 4, column_runs(columns))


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


def link_groups(model: RobotModel) -> list[list[LinkModel]]:
    """The links by kind and reduced model (active, passive, pinned links, each of one length):
    each group shares its matrices and is batched."""
    groups: dict[tuple[str, int], list[LinkModel]] = {}
    for lm in model.links:
        groups.setdefault((lm.kind, id(lm.reduced)), []).append(lm)
    order = {"active": 0, "passive": 1, "pinned": 2}
    return sorted(groups.values(), key=lambda g: order[g[0].kind])


def stack_chains(x: np.ndarray, chains: list[int]) -> np.ndarray:
    """(n, 3, ...) -> (len(chains) n, ...), chain after chain: the batch order of a link group."""
    x = np.moveaxis(x[:, chains], 1, 0)
    return x.reshape((-1,) + x.shape[2:])


def check_supported(scenario: Scenario) -> None:
    """Refuse (ScenarioError, naming the leg) a robot this KED model does not build yet: it builds
    RRR and PRR legs, each link of its own length and section, flexible, or rigid for an RRR leg's
    active link; a rigid link to the platform is the next step (SPEC section 10)."""
    legs = scenario.robot.legs
    for i, leg in enumerate(legs, 1):
        if not leg.flexible[-1]:  # the link to the platform: its rigid length ties the elbow to the platform
            raise ScenarioError(f"'robot.legs' leg {i}: 'flexible' = {list(leg.flexible)}: the KED models build a "
                                "rigid active link but not yet a rigid link to the platform; run it with exudyn-ancf, "
                                "exudyn-ge, exudyn-rigid or rigid")


def section_of(links: Links) -> mx.Section:
    """A link's section from its material and cross-section (`planar_robot.description.Links`)."""
    return mx.Section(links.mass_per_length, links.rotary_inertia_per_length, links.axial_stiffness,
                      links.bending_stiffness, links.shear_stiffness)


def modes_of(scenario: Scenario) -> int:
    """Fixed-interface modes kept per link (negative: the full FE model), from the `[ked]` section."""
    return int(getattr(scenario.ked, "modes_per_link", DEFAULT_MODES))


_BUILT: dict[str, RobotModel] = {}  # the last few robots built: design loops and iterations rerun them


def build_robot(scenario: Scenario, terms: Terms, modes: int | None = None) -> RobotModel:
    """Links with their bases and the layout of the independent coordinates Q (cached by the
    scenario values it reads, the terms and the modes: a model is immutable)."""
    d = scenario.to_dict()
    key = repr((d["robot"], d["links"], d["discretization"]["elements_per_link"], d["damping"], d["gravity"],
                terms, modes))
    if key not in _BUILT:
        if len(_BUILT) >= 8:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = _build_robot(scenario, terms, modes)
    return _BUILT[key]


def _build_robot(scenario: Scenario, terms: Terms, modes: int | None) -> RobotModel:
    r, n_e = scenario.robot, scenario.discretization.elements_per_link
    masses = (r.lumped_mass, r.lumped_mass)
    check_supported(scenario)
    tip = n_e
    reduced: dict[tuple[bool, float, Links], mf.ReducedLink] = {}

    def reduced_link(clamped: bool, length: float, links: Links) -> mf.ReducedLink:
        """One reduced model per root condition, length and section (links alike share it)."""
        if (clamped, length, links) not in reduced:
            link = lk.assemble_link(section_of(links), length, n_e, terms, masses)
            if clamped:  # an active link, clamped to the motor; the tip translations are its boundary
                basis = lk.link_basis(link, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")],
                                      [lk.dof(tip, "u"), lk.dof(tip, "v")], modes)
            else:  # pinned at both ends: root and tip translations (a pinned link's root held at zero)
                basis = lk.link_basis(link, [], [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(tip, "u"), lk.dof(tip, "v")],
                                      modes)
            reduced[(clamped, length, links)] = mf.reduce_link(link, basis)
        return reduced[(clamped, length, links)]

    legs, col, chains, roots = [], 0, [], []
    for i, leg in enumerate(r.legs):
        start = col
        if leg.kind == "RRR" and leg.flexible[0]:
            ra = reduced_link(True, leg.link_lengths[0], leg.links[0])
            rp = reduced_link(False, leg.link_lengths[1], leg.links[1])
            na, np_ = ra.size - 2, rp.size - 4
            # leg layout [eta_a, d_B, eta_p]: each link's columns are then one run (+ z)
            eta_a = np.arange(col, col + na)
            d_b = np.arange(col + na, col + na + 2)
            eta_p = np.arange(col + na + 2, col + na + 2 + np_)
            col += na + np_ + 2
            legs.append([("active", ra, np.concatenate([eta_a, d_b])), ("passive", rp, np.concatenate([d_b, eta_p]))])
            roots.append(ra.Phi[lk.dof(0, "k")])
        else:  # a PRR leg's link, or the passive link of a rigid active link: pinned at a moving point
            rs = reduced_link(False, leg.link_lengths[-1], leg.links[-1])
            ns = rs.size - 4
            legs.append([("pinned", rs, np.arange(col, col + ns))])
            col += ns
            roots.append(None)
        chains.append(slice(start, col))
    z = np.arange(col, col + 3)
    links = [link_model(i, kind, rl, columns if kind == "active" else np.concatenate([columns, z]))
             for i, leg_links in enumerate(legs) for kind, rl, columns in leg_links]
    # the rigid robot the links' masses make: no end masses when the model leaves them out
    rigid = scenario if terms.lumped_mass else scenario.with_values({"robot.lumped_mass": 0.0})
    return RobotModel(links, col + 3, z, np.array([r.platform_mass, r.platform_mass, r.platform_inertia]),
                      terms, scenario.damping.mass_proportional, scenario.damping.stiffness_proportional,
                      np.asarray(scenario.gravity.vector, float), roots,
                      np.array([leg.links[0].bending_stiffness if leg.kind == "RRR" and leg.flexible[0] else 0.0
                                for leg in r.legs]),
                      chains, rigid)
