"""Building the Exudyn multibody model of the flexible 3-RRR (SPEC section 6).

Owns the assembly of one `exudyn.MainSystem`: per chain an active and a passive link (ANCF cable,
geometrically exact beam or rigid body), the motor joint at A_i, pin joints at the elbow B_i and at
the platform joint C_i, lumped masses at the link ends, the rigid platform, optional gravity, and
the sensors that the solver module reads (platform pose, motor torques, root angles, the strain
gauges of flexible links, and on request the coordinates of every link node, for the deformed
shapes).

Every model starts undeformed at rest in the rigid configuration of a given instant; the motor
joint is a `GenericJoint` (x, y and the z-rotation constrained) whose rotation offset is the drive
angle minus its initial value, so with no drive the motors are locked (natural frequencies).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import exudyn as exu
from exudyn.itemInterface import (
    GenericJoint, LoadForceVector, LoadMassProportional, MarkerBodyMass, MarkerBodyPosition,
    MarkerBodyRigid, MarkerNodePosition, MarkerNodeRigid, NodePoint2DSlope1, NodeRigidBody2D,
    ObjectANCFCable2D, ObjectBeamGeometricallyExact2D, ObjectGenericODE2, ObjectGround,
    RevoluteJoint2D, RigidBody2D, SensorBody, SensorNode, SensorObject,
)
from exudyn.rigidBodyUtilities import RotationMatrixZ

from planar_robot.kinematics import RigidMotion
from planar_robot.scenario import Scenario, ScenarioError

LINK_KINDS = ("ancf", "ge", "rigid")
OVT = exu.OutputVariableType


@dataclass
class Model:
    """An assembled system and the handles the solver needs. Keep it alive while solving: it owns
    the recorded symbolic functions and Python callbacks referenced by C++."""

    sc: Any
    mbs: Any
    links: str
    elements_per_link: int
    motor_joints: list = field(default_factory=list)
    platform_node: int = -1
    root_nodes: list = field(default_factory=list)  # first node (or body) of each active link
    link_nodes: list = field(default_factory=list)  # per chain [active, passive]: the link's nodes, root to tip
    sensors: dict = field(default_factory=dict)
    keep_alive: list = field(default_factory=list)
    theta0: np.ndarray | None = None
    phi0: float = 0.0

    def release(self) -> None:
        """Free the system (items, solver data, recorded sensor data) once its results are read.
        A symbolic user function is recorded against the MainSystem and the system holds it, a
        reference cycle through C++ that Python's collector cannot see: without this every run
        driven symbolically (the default step drive) stayed in memory, about 0.37 MB a short run.
        The model is unusable afterwards."""
        self.keep_alive.clear()
        self.sc.Reset()


# Where the flexible Exudyn models are valid (measured on the paper case, its section, 0.6 s: the
# oscillating part of chain 1's moment of exudyn-ancf and exudyn-ge against KED). Beyond these
# the stiff axial and bending rates (E, and beta E in the damping) drown the moment reactions in
# the Newton tolerances: at E = 2e12 Pa with beta = 1 s the reference's oscillating moment is 45x
# KED's, at beta = 1e4 s (paper E) 15 N m instead of 6e-5 N m, at E = 1e20 Pa 1.8e6 N m; within them
# the three agree to 1 %. The bounds are also physical ones: no solid is stiffer than diamond
# (about 1.1e12 Pa), and beta = 0.1 s already overdamps the robot's first mode (zeta = beta w / 2
# = 2 at 7 Hz); the paper's beta is 9e-4 s, the damping study's largest 5e-3 s.
MAX_YOUNGS_MODULUS = 2e12      # Pa
MAX_STIFFNESS_DAMPING = 0.1    # s


def check_supported(scenario: Scenario, links: str = "ancf") -> None:
    """Refuse (ScenarioError) the scenario values the Exudyn models do not support (`links`: the
    link kind; rigid links read neither the stiffness nor its damping)."""
    if scenario.damping.mass_proportional != 0.0:
        # Rayleigh alpha on absolute ANCF velocities would also damp the rigid motion (a drag on
        # the motors), which is not what the KED model's alpha on elastic coordinates means.
        raise ScenarioError(f"'damping.mass_proportional' = {scenario.damping.mass_proportional!r}: "
                            "the Exudyn models support 0 only")
    if links == "rigid":
        return
    for key, value, bound, unit in (
            ("links.youngs_modulus", scenario.links.youngs_modulus, MAX_YOUNGS_MODULUS, "Pa"),
            ("damping.stiffness_proportional", scenario.damping.stiffness_proportional, MAX_STIFFNESS_DAMPING, "s")):
        if value > bound:
            raise ScenarioError(f"'{key}' = {value!r}: above {bound:g} {unit}, where the flexible Exudyn models "
                                "are valid (beyond it their driving moments are dominated by solver error)")


class _Builder:
    """Adds the items; one instance per model (keeps the ground and bookkeeping together)."""

    def __init__(self, scenario: Scenario, links: str, elements_per_link: int) -> None:
        if links not in LINK_KINDS:
            raise ValueError(f"links must be one of {LINK_KINDS}, got {links!r}")
        check_supported(scenario, links)
        self.s = scenario
        self.links = links
        self.n = int(elements_per_link)
        self.sc = exu.SystemContainer()
        self.mbs = self.sc.AddSystem()
        self.ground = self.mbs.AddObject(ObjectGround())
        self.g = np.asarray(scenario.gravity.vector, dtype=float)
        self.with_gravity = bool(np.any(self.g != 0.0))
        self.lumped_nodes: list[tuple[int, int]] = []  # (node, number of coordinates)

    # --- links -------------------------------------------------------------------------------

    def add_link(self, start: np.ndarray, angle: float, length: float) -> dict:
        """A straight link from `start` at `angle`; returns its root rigid marker, its root and tip
        position markers and its nodes/bodies."""
        if self.links == "rigid":
            return self._rigid_link(start, angle, length)
        return self._beam_link(start, angle, length)

    def _beam_link(self, start: np.ndarray, angle: float, length: float) -> dict:
        mbs, ln, beta = self.mbs, self.s.links, self.s.damping.stiffness_proportional
        e = np.array([math.cos(angle), math.sin(angle)])
        le = length / self.n
        nodes = []
        for k in range(self.n + 1):
            p = start + k * le * e
            if self.links == "ancf":
                # position and slope (unit tangent: unstretched reference)
                node = NodePoint2DSlope1(referenceCoordinates=[p[0], p[1], e[0], e[1]])
            else:
                node = NodeRigidBody2D(referenceCoordinates=[p[0], p[1], angle])
            nodes.append(mbs.AddNode(node))
        bodies = []
        for k in range(self.n):
            if self.links == "ancf":
                item = ObjectANCFCable2D(
                    nodeNumbers=[nodes[k], nodes[k + 1]], length=le,
                    massPerLength=ln.mass_per_length, bendingStiffness=ln.bending_stiffness,
                    axialStiffness=ln.axial_stiffness,
                    bendingDamping=beta * ln.bending_stiffness, axialDamping=beta * ln.axial_stiffness)
            else:
                item = ObjectBeamGeometricallyExact2D(
                    nodeNumbers=[nodes[k], nodes[k + 1]], length=le,
                    massPerLength=ln.mass_per_length, crossSectionInertia=ln.rotary_inertia_per_length,
                    bendingStiffness=ln.bending_stiffness, axialStiffness=ln.axial_stiffness,
                    shearStiffness=ln.shear_stiffness,
                    bendingDamping=beta * ln.bending_stiffness, axialDamping=beta * ln.axial_stiffness,
                    shearDamping=beta * ln.shear_stiffness)
            bodies.append(mbs.AddObject(item))
        self._add_body_gravity(bodies)
        ncoord = 4 if self.links == "ancf" else 3
        for node in (nodes[0], nodes[-1]):
            self._lumped_mass(node, ncoord)
        return {
            "root_rigid": mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[0])),
            "root_pos": mbs.AddMarker(MarkerNodePosition(nodeNumber=nodes[0])),
            "tip_pos": mbs.AddMarker(MarkerNodePosition(nodeNumber=nodes[-1])),
            "root": nodes[0], "nodes": nodes, "bodies": bodies,
        }

    def _rigid_link(self, start: np.ndarray, angle: float, length: float) -> dict:
        mbs, ln, m_l = self.mbs, self.s.links, self.s.robot.lumped_mass
        e = np.array([math.cos(angle), math.sin(angle)])
        centre = start + 0.5 * length * e
        m_rod = ln.mass_per_length * length
        # the two equal end masses keep the centre of mass at mid-length
        mass = m_rod + 2.0 * m_l
        inertia = m_rod * length**2 / 12.0 + 2.0 * m_l * (0.5 * length) ** 2
        node = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[centre[0], centre[1], angle]))
        body = mbs.AddObject(RigidBody2D(mass=mass, inertia=inertia, nodeNumber=node))
        self._add_body_gravity([body])
        half = 0.5 * length
        return {
            "root_rigid": mbs.AddMarker(MarkerBodyRigid(bodyNumber=body, localPosition=[-half, 0.0, 0.0])),
            "root_pos": mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[-half, 0.0, 0.0])),
            "tip_pos": mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[half, 0.0, 0.0])),
            "root": node, "nodes": [node], "bodies": [body],
        }

    def _lumped_mass(self, node: int, ncoord: int) -> None:
        m = self.s.robot.lumped_mass
        if m <= 0.0:
            return
        # a constant mass on the node's two position coordinates (a point mass at the link end)
        mass = np.zeros((ncoord, ncoord))
        mass[0, 0] = mass[1, 1] = m
        self.mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=mass))
        if self.with_gravity:
            marker = self.mbs.AddMarker(MarkerNodePosition(nodeNumber=node))
            self.mbs.AddLoad(LoadForceVector(markerNumber=marker, loadVector=[m * self.g[0], m * self.g[1], 0.0]))

    def _add_body_gravity(self, bodies: list[int]) -> None:
        if not self.with_gravity:
            return
        for b in bodies:
            marker = self.mbs.AddMarker(MarkerBodyMass(bodyNumber=b))
            self.mbs.AddLoad(LoadMassProportional(markerNumber=marker, loadVector=[self.g[0], self.g[1], 0.0]))

    # --- platform and joints -----------------------------------------------------------------

    def add_platform(self, pose: np.ndarray) -> tuple[int, int, list[int]]:
        rob = self.s.robot
        node = self.mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[pose[0], pose[1], pose[2]]))
        body = self.mbs.AddObject(RigidBody2D(mass=rob.platform_mass, inertia=rob.platform_inertia, nodeNumber=node))
        self._add_body_gravity([body])
        markers = [
            self.mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[c[0], c[1], 0.0]))
            for c in rob.platform_vertices_local
        ]
        return node, body, markers

    def add_motor(self, base: np.ndarray, theta0: float, root_marker: int, offset: Any = 0,
                  offset_t: Any = 0) -> int:
        # the ground frame is turned by theta0 so the joint is satisfied at the start with offset 0
        ground_marker = self.mbs.AddMarker(MarkerBodyRigid(
            bodyNumber=self.ground,
            localHT=exu.HT(rotation=RotationMatrixZ(theta0), translation=[base[0], base[1], 0.0])))
        return self.mbs.AddObject(GenericJoint(
            markerNumbers=[ground_marker, root_marker], constrainedAxes=[1, 1, 0, 0, 0, 1],
            offsetUserFunction=offset, offsetUserFunction_t=offset_t))

    def pin(self, marker0: int, marker1: int) -> int:
        return self.mbs.AddObject(RevoluteJoint2D(markerNumbers=[marker0, marker1]))


def gauge_sensors(mbs: Any, links: str, nodes: list, bodies: list, element_length: float, store: dict) -> dict:
    """The sensors of one flexible link's strain gauge (`planar_robot.gauges`): the positions of its
    root, mid-span and tip, and its curvature at mid-span (`CurvatureLocal`: d(theta)/dx of the
    ANCF centre line's tangent, of the GE cross-section). With an even number of elements mid-span
    is the node between the two middle elements, where the curvature jumps (cubic ANCF cable: C1
    only; GE: constant per element): it is read at the end of the one and the start of the other,
    and the solver takes their mean. With an odd number mid-span is the middle of the middle element
    (for GE a point of the element's straight chord: its w lacks the element's own sagitta,
    kappa Le^2 / 8, 1.1 % of the active links' w at 9 elements)."""
    n = len(bodies)
    start = 0.0 if links == "ancf" else -0.5 * element_length  # local x: ANCF [0, Le], GE [-Le/2, Le/2]

    def on_body(body: int, x: float, ovt: Any) -> int:
        return mbs.AddSensor(SensorBody(bodyNumber=body, localPosition=[x, 0.0, 0.0], outputVariableType=ovt, **store))

    def node_position(node: int) -> int:
        return mbs.AddSensor(SensorNode(nodeNumber=node, outputVariableType=OVT.Position, **store))

    if n % 2 == 0:
        mid = node_position(nodes[n // 2])
        curvature = [on_body(bodies[n // 2 - 1], start + element_length, OVT.CurvatureLocal),
                     on_body(bodies[n // 2], start, OVT.CurvatureLocal)]
    else:
        centre = start + 0.5 * element_length
        mid = on_body(bodies[n // 2], centre, OVT.Position)
        curvature = [on_body(bodies[n // 2], centre, OVT.CurvatureLocal)]
    return {"root": node_position(nodes[0]), "mid": mid, "tip": node_position(nodes[-1]), "curvature": curvature}


def default_elements(scenario: Scenario, links: str) -> int:
    """Elements per link: `[discretization] elements_per_link` for ANCF cables (cubic, converged at
    4); the linear geometrically exact elements need `[exudyn] ge_element_factor` times more for
    the same accuracy (their deflection error falls like 1/n^2). Rigid links have one body."""
    n = scenario.discretization.elements_per_link
    return n * scenario.exudyn.ge_element_factor if links == "ge" else n


def build_model(scenario: Scenario, configuration: RigidMotion, links: str = "ancf",
                elements_per_link: int | None = None, drive: Any = None,
                sensors: bool = True, node_sensors: bool = False) -> Model:
    """Assemble the robot undeformed at rest in the rigid configuration `configuration` (its first
    instant). `drive`: per chain an (offset, offset_t) pair of GenericJoint offset functions (Python
    or symbolic), or a callable mbs -> that list (symbolic functions are recorded against the
    system); None locks the motors. node_sensors: also record the coordinates of every link node
    (`Model.sensors["nodes"]`, per chain and link, displacements from the reference)."""
    n = default_elements(scenario, links) if elements_per_link is None else elements_per_link
    b = _Builder(scenario, links, n)
    if callable(drive):
        drive = drive(b.mbs)
    rob = scenario.robot
    theta = configuration.theta[0]
    beta = configuration.beta[0]
    elbow = configuration.elbow[0]
    pose = configuration.pose[0]
    model = Model(sc=b.sc, mbs=b.mbs, links=links, elements_per_link=n, theta0=np.array(theta), phi0=float(pose[2]))
    p_node, _, p_markers = b.add_platform(pose)
    model.platform_node = p_node
    root_elements, link_bodies = [], []
    for i in range(3):
        active = b.add_link(rob.base_joints[i], float(theta[i]), rob.active_length)
        passive = b.add_link(elbow[i], float(beta[i]), rob.passive_length)
        off, off_t = (0, 0) if drive is None else drive[i]
        model.keep_alive += [off, off_t]
        model.motor_joints.append(b.add_motor(rob.base_joints[i], float(theta[i]), active["root_rigid"], off, off_t))
        model.root_nodes.append(active["root"])
        model.link_nodes.append([active["nodes"], passive["nodes"]])
        link_bodies.append([active["bodies"], passive["bodies"]])
        root_elements.append(active["bodies"][0])
        b.pin(active["tip_pos"], passive["root_pos"])
        b.pin(passive["tip_pos"], p_markers[i])
    if sensors:
        mbs = b.mbs
        store = dict(storeInternal=True, writeToFile=False)
        model.sensors["position"] = mbs.AddSensor(SensorNode(nodeNumber=p_node, outputVariableType=OVT.Position, **store))
        model.sensors["rotation"] = mbs.AddSensor(SensorNode(nodeNumber=p_node, outputVariableType=OVT.Rotation, **store))
        model.sensors["torque"] = [
            mbs.AddSensor(SensorObject(objectNumber=j, outputVariableType=OVT.TorqueLocal, **store))
            for j in model.motor_joints
        ]
        # root angle of each active link (for checking the drive): slope of the ANCF root node,
        # or the rotation of the GE root node / rigid body
        ovt = OVT.Coordinates if links == "ancf" else OVT.Rotation
        model.sensors["root"] = [
            mbs.AddSensor(SensorNode(nodeNumber=nd, outputVariableType=ovt, **store)) for nd in model.root_nodes
        ]
        if links == "ancf":
            # bending moment at the root of each active link (the alternative measure of the
            # driving moment; the GE element's moment is constant per element, so not there)
            model.sensors["root_moment"] = [
                mbs.AddSensor(SensorBody(bodyNumber=e, localPosition=[0.0, 0.0, 0.0],
                                         outputVariableType=OVT.TorqueLocal, **store))
                for e in root_elements
            ]
        if links != "rigid":  # per link, leg by leg, link by link (`planar_robot.gauges` order)
            model.sensors["gauges"] = [gauge_sensors(mbs, links, nodes, bodies, length / n, store)
                                       for chain_nodes, chain_bodies in zip(model.link_nodes, link_bodies)
                                       for nodes, bodies, length in zip(chain_nodes, chain_bodies,
                                                                        (rob.active_length, rob.passive_length))]
    if node_sensors:
        store = dict(storeInternal=True, writeToFile=False)
        model.sensors["nodes"] = [[[b.mbs.AddSensor(SensorNode(nodeNumber=nd, outputVariableType=OVT.Coordinates, **store))
                                    for nd in nodes] for nodes in chain] for chain in model.link_nodes]
    b.mbs.Assemble()
    return model
