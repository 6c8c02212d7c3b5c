"""The inputs of the compiled KED time loop (`ked_method.time_loop`) and its call.

Owns what `simulate_motion` hands the compiled loop: the constant per-link arrays of a built
robot (`link_constants`; the second pass's, `quadratic.quadratic_constants`, come from the
caller) and, per step, the rigid motion only (`rigid_motion_inputs`: each link's angle and rates,
its origin's acceleration, the force on it at its tip joint from the rigid inverse dynamics the
caller gives, the platform arms and load). Everything else per
step (the link frames, the rigid axial force N0, the transformation T_b, the moving-frame
matrices, the factorization, both passes) happens inside the compiled loop, whose docstring gives
the equations. The loop is built ahead of time by the package's install (`setup.py`); a build that
does not match its source is refused with a clear message (`check_build`).

It imports no model module: the caller (`simulation.integrate`) hands it the built model's
constant data and arrays, so the dependencies go one way, model -> kernel -> compiled loop.
"""

from __future__ import annotations

import hashlib
import importlib.util
import struct
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

CHECK_EVERY = 50  # steps between the checks of the solution's range
LINK_KINDS = {"active": 0, "passive": 1, "pinned": 2, "active_on_rigid": 3, "rigid": 4,
              "rigid_pinned": 5}  # the compiled loop's codes
SOURCE = Path(__file__).with_name("time_loop.pyx")


REBUILD = ("rebuild it with `touch ked_method/time_loop.pyx && make .venv/.installed` (or `pip install -e .`) in "
           "the project folder, or reinstall the package")


def load_time_loop():
    """The compiled loop, or an ImportError saying how to build it (or that the built library is
    damaged: `check_library`, before it is loaded)."""
    if f"{__package__}.time_loop" not in sys.modules:  # checked once, before the first load
        spec = importlib.util.find_spec(f"{__package__}.time_loop")
        if spec is not None and spec.origin and Path(spec.origin).is_file():
            check_library(Path(spec.origin))
    try:
        from . import time_loop
    except ImportError as exc:
        raise ImportError("the compiled KED time loop (ked_method/time_loop.pyx) is not built: run `make "
                          "test` or `pip install -e .` in the project folder (it compiles at install)") from exc
    return time_loop


# --- inputs of the kernel from the robot model and the rigid motion (plain numpy) -----------

@lru_cache(maxsize=16)
def link_constants(model) -> dict[str, np.ndarray]:
    """The constant per-link arrays of `integrate`, padded to the largest reduced link (cached per
    model: a built model is immutable and itself cached)."""
    links = model.links
    r_max = max(lm.reduced.size for lm in links)
    n_g = links[0].reduced.geometric.shape[0]
    n_links = len(links)
    out = {
        "sizes": np.zeros((n_links, 3), np.int64),
        "q_boundary": np.zeros((n_links, 5), np.int64),
        "q_interior": np.zeros((n_links, r_max), np.int64),
        "M": np.zeros((n_links, r_max, r_max)), "K": np.zeros((n_links, r_max, r_max)),
        "Mt": np.zeros((n_links, r_max, r_max)), "S": np.zeros((n_links, r_max, r_max)),
        "F": np.zeros((n_links, 5, r_max)), "n_elements": n_g - 2,
        "root_row": np.zeros((n_links, r_max)),  # k at the root of an active link from its y
        "length": np.array([lm.reduced.link.length for lm in links], float),
        "element_length": np.array([lm.reduced.link.element_length for lm in links], float),
        "rho_a": np.array([lm.reduced.mass_per_length for lm in links], float),
        "G3": np.zeros((n_links, 3, r_max, r_max)),
        "kinds": np.array([LINK_KINDS[lm.kind] for lm in links], np.int8),
        "legs": np.full((3, 2), -1, np.int64),   # per leg: its active link (-1: none), its link to the platform
        "moment_legs": np.full((3, 2), -1, np.int64),  # the same for the loop's moments (not on a rigid link)
        "z_columns": np.asarray(model.z_columns, np.int64),
        # the rigid_pinned links (constraints on z), leg by leg, padded with -1
        "constraints": np.array([k for k, lm in enumerate(links) if lm.kind == "rigid_pinned"] + [-1] * 3,
                                np.int64)[:3],
    }
    m_tip = model.rigid.robot.lumped_mass
    for k, lm in enumerate(links):
        rl, r = lm.reduced, lm.reduced.size
        qb, qe = lm.boundary_columns, lm.interior_columns
        out["sizes"][k] = (r, lm.n_boundary, len(qb))
        out["q_boundary"][k, :len(qb)] = qb
        out["q_interior"][k, :len(qe)] = qe
        out["legs"][lm.chain, 0 if lm.active else 1] = k
        if lm.kind != "active_on_rigid":  # its moment reads ked2's elbow offset: `driving.driving_moments`
            out["moment_legs"][lm.chain, 0 if lm.active else 1] = k
        if lm.active:
            out["root_row"][k, :r] = model.root_curvature[lm.chain]
        for name in ("M", "K", "Mt", "S"):
            out[name][k, :r, :r] = getattr(rl, name)
        out["G3"][k, :, :r, :r] = combined_geometric_stiffness(rl, m_tip)
        for j, name in enumerate(("u", "v", "ux", "vx", "th")):
            out["F"][k, j, :r] = rl.loads[name]
    return out


def combined_geometric_stiffness(rl, m_tip: float) -> np.ndarray:
    """(3, R, R): G_F, G_ax, G_w2 with sum_e N_left_e G_e + rho A ax G_a + rho A w^2 G_w
    = (F_tip . e1) G_F + ax G_ax + w^2 G_w2, for N_left_e = N_tip - rho A [ax (L - x_e) -
    w^2 (L^2 - x_e^2) / 2] and N_tip = F_tip . e1 - m_tip (ax - w^2 L) (the exact rigid N0 of
    `axial_force.axial_forces`), (3, r, r) for the link's reduced size r."""
    G = rl.geometric                    # (n_e + 2, r, r): the elements, then G_a and G_w
    n_e, L, rho_a = G.shape[0] - 2, rl.link.length, rl.mass_per_length
    x = np.arange(n_e) * rl.link.element_length
    total = G[:n_e].sum(axis=0)
    return np.stack([total,
                     -m_tip * total - rho_a * np.einsum("e,eij->ij", L - x, G[:n_e]) + rho_a * G[n_e],
                     m_tip * L * total + rho_a * np.einsum("e,eij->ij", (L**2 - x**2) / 2, G[:n_e])
                     + rho_a * G[n_e + 1]])


def rigid_motion_inputs(model, motion, joint_forces: tuple[np.ndarray, np.ndarray] | None
                        ) -> dict[str, np.ndarray]:
    """The rigid motion per step and link k (the model's links, leg by leg, base to platform):
    angles (n, L, 3) = (a, a', a''), origin_acc (n, L, 2) (global: zero for an active link, the
    elbow's or slider's for the link to the platform), tip_force (n, L, 2) (the force on the link at
    its tip joint from the rigid inverse dynamics, from its joint forces (F, G) (n, 3, 2)
    (`axial_force.rigid_joint_forces`); zero when they are None, without the geometric stiffness),
    arms (n, L, 6) (C_j - P and its rates, links to the platform); the platform load
    -m (P'' - g, phi'') (n, 3)."""
    n, L = len(motion.t), len(model.links)
    angles, origin_acc = link_angles(model, motion), np.zeros((n, L, 2))
    tip_force, arms = np.zeros((n, L, 2)), np.zeros((n, L, 6))
    # link by link with plain slices (a boolean mask on the middle axis costs several times as much)
    for k, lm in enumerate(model.links):
        i = lm.chain
        if joint_forces is not None:  # F on the platform at C, G on the link to the platform at B
            tip_force[:, k] = -joint_forces[1][:, i] if lm.active else -joint_forces[0][:, i]
        if lm.active:
            continue
        origin_acc[:, k] = motion.elbow_dd[:, i]
        for j, (v, p) in enumerate(((motion.vertex, motion.pose), (motion.vertex_d, motion.pose_d),
                                    (motion.vertex_dd, motion.pose_dd))):
            arms[:, k, 2 * j:2 * j + 2] = v[:, i] - p[:, :2]
    pose_dd = motion.pose_dd - np.array([*model.gravity, 0.0])
    return {"angles": angles, "origin_acc": origin_acc, "tip_force": tip_force, "arms": arms,
            "platform_load": -model.platform_mass * pose_dd}


def link_angles(model, motion) -> np.ndarray:
    """`rigid_motion_inputs`' angles (n, L, 3): each link's (a, a', a'') (theta of an active link,
    beta of the link to the platform); all the loop's moments read (`first_pass_moments`)."""
    leg = np.array([lm.chain for lm in model.links])
    active = np.array([lm.active for lm in model.links])
    angles = np.zeros((len(motion.t), len(model.links), 3))
    for k, (a, a_d, a_dd) in enumerate(((motion.theta, motion.theta_d, motion.theta_dd),
                                        (motion.beta, motion.beta_d, motion.beta_dd))):
        mask = active if k == 0 else ~active
        for j, x in enumerate((a, a_d, a_dd)):
            angles[:, mask, j] = x[:, leg[mask]]
    return angles


def run(model, motion, h: float, x0: np.ndarray, bound: np.ndarray,
        joint_forces: tuple[np.ndarray, np.ndarray] | None, quadratic: tuple,
        second_order: np.ndarray | None = None, dependent: np.ndarray | None = None,
        servo: tuple[np.ndarray, np.ndarray] | None = None, inputs: dict[str, np.ndarray] | None = None
        ) -> tuple[np.ndarray, np.ndarray | None, int, np.ndarray]:
    """X = (Q, Q', Q'') along the rigid motion (uniform step h) from x0 (3, N): the first pass, plus
    the second when `second_order` gives the switches of its terms (`terms.SECOND_ORDER_TERMS`);
    the driving moments (n, 3) of X (None with servo drives); the last step checked good (len(t) - 1
    when every step stayed finite and within `bound`); and the first pass X1 alone (X itself with one pass).
    joint_forces: the rigid joint forces (F, G) for N0 (None without the geometric stiffness);
    quadratic: the second pass's constant arrays (`quadratic.quadratic_constants` of the model);
    dependent: the components of z the constraints of the rigid_pinned links give, one per such
    link (`constraints.dependent_columns`; None or empty without them); servo: the servo drives'
    arrays (`servo.loop_arrays`: per link the damping, stiffness and rail direction of e, per step and link the
    load), None with the prescribed drive; inputs: this motion's `rigid_motion_inputs` with these
    joint forces when already at hand (None: computed here)."""
    loop = load_time_loop()
    check_build(loop)
    c = link_constants(model)
    s = rigid_motion_inputs(model, motion, joint_forces) if inputs is None else inputs
    terms = model.terms
    switches = np.array([terms.coriolis, terms.centripetal, terms.tangential, terms.geometric_stiffness], np.int8)
    two = second_order is not None
    Du, Dv, weight, elem, s1, s2, EA, _ = quadratic
    on = np.asarray(second_order if two else np.zeros(4), np.int8)
    ncon = 0 if dependent is None else len(dependent)
    deps = np.array(list(() if dependent is None else dependent) + [-1] * 3, np.int64)[:3]
    X1, X2, good = loop.integrate(
        h, len(motion.t) - 1, c["sizes"], c["q_boundary"], c["q_interior"], c["M"], c["K"], c["Mt"], c["S"],
        c["G3"], c["F"], c["n_elements"], c["length"], c["element_length"], c["rho_a"], model.rigid.robot.lumped_mass,
        model.alpha, model.beta, switches, s["angles"], s["origin_acc"], np.asarray(model.gravity, float),
        s["tip_force"], s["arms"], model.platform_mass, s["platform_load"], np.ascontiguousarray(x0, float),
        CHECK_EVERY, np.asarray(bound, float), two, Du, Dv, weight, elem, s1, s2, EA, on,
        c["kinds"], c["legs"], c["z_columns"], ncon, c["constraints"], deps,
        *(() if servo is None else (True, *servo)))
    X = np.add(X2, X1, out=X2) if two else X1  # the sum in the second pass's array (its own not returned)
    # on servos the drive's effort is the servo's torque of its deviation (`simulation.servo_torque`), not these
    tau = moments(model, c, s, X) if servo is None else None
    return X, tau, good, X1


def moments(model, c: dict[str, np.ndarray], s: dict[str, np.ndarray], X: np.ndarray) -> np.ndarray:
    """The driving moments (n, 3) of the states X (3, n, N) by the compiled loop (`link_constants`
    c, `rigid_motion_inputs` s)."""
    return load_time_loop().driving_moments(c["sizes"], c["q_boundary"], c["q_interior"], s["angles"], c["root_row"],
                                            np.asarray(model.bending_stiffness, float), model.beta, X,
                                            c["moment_legs"])


def first_pass_moments(model, motion, X1: np.ndarray) -> np.ndarray:
    """The driving moments (n, 3) of the first pass X1 alone (the `ked` part of a two-pass run),
    from the links' angles only (`link_angles`: the rest of `rigid_motion_inputs` is not read)."""
    return moments(model, link_constants(model), {"angles": link_angles(model, motion)}, X1)


def elf_extent(head: bytes) -> int | None:
    """The bytes an ELF shared library must have, read from its first bytes `head`: the end of its
    last loaded segment (PT_LOAD) and of its header tables; None for another format."""
    if head[:4] != b"\x7fELF" or head[4] not in (1, 2) or head[5] not in (1, 2):
        return None
    wide, order = head[4] == 2, "<" if head[5] == 1 else ">"
    # the ELF header after e_ident, e_type, e_machine, e_version, e_entry: e_phoff, e_shoff,
    # e_flags, e_ehsize, e_phentsize, e_phnum, e_shentsize, e_shnum
    header = order + ("QQIHHHHH" if wide else "IIIHHHHH")
    at = 32 if wide else 28
    if len(head) < at + struct.calcsize(header):
        return at + struct.calcsize(header)
    phoff, shoff, _, _, phentsize, phnum, shentsize, shnum = struct.unpack_from(header, head, at)
    needed = max(phoff + phentsize * phnum, shoff + shentsize * shnum)
    # a program header: p_type, then p_offset and p_filesz at these places
    segment = order + ("I4xQ16xQ" if wide else "II8xI")
    for k in range(phnum):
        start = phoff + k * phentsize
        if start + struct.calcsize(segment) > len(head):
            break  # beyond what was read (a damaged header): `needed` already exceeds it or the file
        kind, offset, filesz = struct.unpack_from(segment, head, start)
        if kind == 1:  # PT_LOAD: mapped from the file
            needed = max(needed, offset + filesz)
    return needed


def check_library(path: Path) -> None:
    """Refuse (ImportError) a compiled loop shorter than its own ELF headers say (a truncated copy
    or install): loading it maps pages past the end of the file, and the first access to one kills
    the process with SIGBUS, before any message. Cheap: the headers only, no digest of the file."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(64 * 1024)  # the ELF and program headers lie at the start
    needed = elf_extent(head)
    if needed is not None and needed > size:
        raise ImportError(f"the compiled KED time loop {path} is damaged: {size} bytes where its ELF headers need "
                          f"{needed} (a truncated build or copy); {REBUILD}")


@lru_cache(maxsize=1)
def source_digest() -> str:
    return hashlib.sha256(SOURCE.read_bytes()).hexdigest()


def check_build(loop) -> None:
    """Refuse a compiled loop built from another version of its source (a checkout updated
    without reinstalling): it would give another model's answers."""
    built = getattr(loop, "SOURCE_DIGEST", None)
    if SOURCE.exists() and built != source_digest():
        raise ImportError("the compiled KED time loop is out of date with ked_method/time_loop.pyx: rebuild it "
                          "with `make test` (or `pip install -e .`) in the project folder")
