"""The layout of the flexible 3-RRR's independent coordinates Q in the KED model (SPEC section 7).

Owns the built robot: its six links (`LinkModel`: reduced matrices and the columns of Q each
link's transformation T_k touches), the layout of Q and the robot's constant data (`RobotModel`),
their construction from a scenario (`build_robot`, cached), the robots it can build
(`check_supported`), the link section (`section_of`) and the modes kept per link (`modes_of`).

Independent coordinates Q (the paper's decoupling), per chain i:
  [eta_a (active link interior), d_B (elbow translation, global), eta_p (passive link interior)];
then z = (dx, dy, eps) of the platform. The chains couple only through z.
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
    from planar_robot.description import Scenario

DEFAULT_MODES = 2  # fixed-interface modes per link when the scenario does not say


@dataclass(frozen=True)
class LinkModel:
    """One link of the robot: its reduced matrices and where it sits in Q."""

    chain: int
    active: bool
    reduced: mf.ReducedLink
    columns: np.ndarray   # columns of Q this link's T_k touches: [eta, d_B] or [d_B, eta, z]
    n_boundary: int

    runs: tuple[tuple[slice, slice], ...] = ()  # columns as contiguous runs (see `column_runs`)

    @property
    def boundary_columns(self) -> np.ndarray:
        """The columns of Q its boundary translations follow through T_b: d_B (active link), or
        d_B then z (passive link)."""
        n_eta = self.reduced.size - self.n_boundary
        return self.columns[n_eta:] if self.active else np.r_[self.columns[:2], self.columns[2 + n_eta:]]

    @property
    def interior_columns(self) -> np.ndarray:
        """The columns of Q of its interior coordinates eta (identity rows of T)."""
        n_eta = self.reduced.size - self.n_boundary
        return self.columns[:n_eta] if self.active else self.columns[2:2 + n_eta]


def column_runs(columns: np.ndarray) -> tuple[tuple[slice, slice], ...]:
    """Columns as contiguous runs: (slice in the link's column list, slice in Q)."""
    breaks = np.flatnonzero(np.diff(columns) != 1) + 1
    starts, ends = np.r_[0, breaks], np.r_[breaks, len(columns)]
    return tuple((slice(int(a), int(b)), slice(int(columns[a]), int(columns[b - 1]) + 1)) for a, b in zip(starts, ends))


def link_model(chain: int, active: bool, reduced: mf.ReducedLink, columns: np.ndarray) -> LinkModel:
    """The link of `chain` on the given columns of Q (its boundary: 2 root translations active, 4
    root and tip translations passive)."""
    return LinkModel(chain, active, reduced, columns, 2 if active else 4, column_runs(columns))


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
    root_curvature: list[np.ndarray]  # per chain: row giving k at the active root from y_a
    bending_stiffness: float
    chains: list[slice]               # the columns of each chain (coupled only through z)
    rigid: Scenario                   # the rigid robot of the links' masses (its joint forces give N0)


def link_groups(model: RobotModel) -> list[list[LinkModel]]:
    """The active links and the passive links: each group shares its matrices and is batched."""
    return [[lm for lm in model.links if lm.active], [lm for lm in model.links if not lm.active]]


def stack_chains(x: np.ndarray, chains: list[int]) -> np.ndarray:
    """(n, 3, ...) -> (len(chains) n, ...), chain after chain: the batch order of a link group."""
    x = np.moveaxis(x[:, chains], 1, 0)
    return x.reshape((-1,) + x.shape[2:])


def check_supported(scenario: Scenario) -> None:
    """Refuse (ScenarioError, naming the leg) a robot this KED model does not build yet: it models
    three RRR legs with flexible links of one length pair and one section (the paper's robot);
    PRR legs and rigid links are the next step (SPEC section 10)."""
    legs = scenario.robot.legs
    for i, leg in enumerate(legs, 1):
        if leg.kind != "RRR":
            raise ScenarioError(f"'robot.legs' leg {i} is {leg.kind}: the KED models (ked, ked2) build RRR legs "
                                "only so far; run it with exudyn-ancf, exudyn-ge, exudyn-rigid or rigid")
        if not all(leg.flexible):
            raise ScenarioError(f"'robot.legs' leg {i}: 'flexible' = {list(leg.flexible)}: the KED models build "
                                "flexible links only so far")
        if leg.link_lengths != legs[0].link_lengths:
            raise ScenarioError(f"'robot.legs' leg {i}: 'link_lengths' = {list(leg.link_lengths)} differ from leg 1's "
                                f"{list(legs[0].link_lengths)}: the KED models build legs of one length pair only so far")
        if any(link != scenario.links for link in leg.links):
            raise ScenarioError(f"'robot.legs' leg {i}: 'widths' or 'heights' differ from the [links] section: the "
                                "KED models build every link with the [links] section only so far")


def section_of(scenario: Scenario) -> mx.Section:
    """The link section from the scenario's derived properties."""
    ln = scenario.links
    return mx.Section(ln.mass_per_length, ln.rotary_inertia_per_length, ln.axial_stiffness,
                      ln.bending_stiffness, ln.shear_stiffness)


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
    section = section_of(scenario)
    masses = (r.lumped_mass, r.lumped_mass)
    check_supported(scenario)
    active_length, passive_length = r.legs[0].link_lengths
    active = lk.assemble_link(section, active_length, n_e, terms, masses)
    passive = lk.assemble_link(section, passive_length, n_e, terms, masses)
    tip = n_e
    ra = mf.reduce_link(active, lk.link_basis(
        active, [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(0, "th")],
        [lk.dof(tip, "u"), lk.dof(tip, "v")], modes))
    rp = mf.reduce_link(passive, lk.link_basis(
        passive, [], [lk.dof(0, "u"), lk.dof(0, "v"), lk.dof(tip, "u"), lk.dof(tip, "v")], modes))
    links, col, chains = [], 0, []
    for i in range(3):
        na, np_ = ra.size - 2, rp.size - 4
        # chain layout [eta_a, d_B, eta_p]: each link's columns are then one run (+ z)
        eta_a = np.arange(col, col + na)
        d_b = np.arange(col + na, col + na + 2)
        eta_p = np.arange(col + na + 2, col + na + 2 + np_)
        col += na + np_ + 2
        links.append(link_model(i, True, ra, np.concatenate([eta_a, d_b])))
        links.append(link_model(i, False, rp, np.concatenate([d_b, eta_p])))
        chains.append(slice(int(col - na - np_ - 2), int(col)))
    z = np.arange(col, col + 3)
    links = [lm if lm.active else link_model(lm.chain, False, lm.reduced, np.concatenate([lm.columns, z]))
             for lm in links]
    k_root = ra.Phi[lk.dof(0, "k")]
    # the rigid robot the links' masses make: no end masses when the model leaves them out
    rigid = scenario if terms.lumped_mass else scenario.with_values({"robot.lumped_mass": 0.0})
    return RobotModel(links, col + 3, z, np.array([r.platform_mass, r.platform_mass, r.platform_inertia]),
                      terms, scenario.damping.mass_proportional, scenario.damping.stiffness_proportional,
                      np.asarray(scenario.gravity.vector, float), [k_root] * 3, section.bending_stiffness,
                      chains, rigid)
