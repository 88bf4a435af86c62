r"""A MuJoCo model of a set-up: the plan's own hand and object, the object free to move.

`build_model()` writes MJCF from the Pinocchio model the planners used, not from the
URDF a second time, so that the simulated hand is the planned one joint for joint:

* one body per joint, at Pinocchio's joint placement, with a hinge about the joint's axis
  and the URDF's position limits;
* the collision geometry of Pinocchio's ``GeometryModel`` (spheres, capsules, cylinders,
  boxes, convex meshes), at its placement on its joint;
* the link inertias of the hand's description (MuJoCo's ``balanceinertia`` mends one that breaks
  the triangle inequality, as MJCF parsed by Pinocchio may); a link with none (the thesis hand models no link weight)
  gets the inertia of its collision shapes at `SimOptions.link_density`. The hand's own
  weight is compensated (MuJoCo's ``gravcomp``): the plan's torque bounds hold the
  object's load, and the controller is assumed to cancel the links' weight;
* per joint, a servo ($\tau = k_p (q^* - q) + k_v (\dot q^* - \dot q)$) and a
  feed-forward motor, their sum clamped at the URDF's effort limit (``actuatorfrcrange``);
* the object as a free body: its tessellation (a mesh object: its mesh) as a convex mesh,
  the plan's mass, the inertia of a uniform solid of that shape, the plan's friction
  coefficient at every contact (point contacts with Coulomb friction, ``condim`` 3, elliptic
  cones), gravity as in the plan's [`StabilitySpec`][fingerplan.model.stability.StabilitySpec].

Hand geometry collides only with the object (the planners keep the fingers apart; the
verifier checks it). The palm is the world frame.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError, ModelError
from fingerplan.manipulation.setup import ManipulationSetup

__all__ = ["SimModel", "SimOptions", "build_model"]

#: contype/conaffinity bits: hand geometry meets the object only.
_HAND, _OBJECT = 2, 1


@dataclass(frozen=True)
class SimOptions:
    """How the MuJoCo model is made.

    Attributes:
        timestep: Integration step [s].
        link_density: Density [kg/m^3] of a link the URDF gives no inertia.
        impratio: Ratio of frictional to normal constraint impedance (MuJoCo's
            ``impratio``; above 1 the contacts slip less, as MuJoCo advises for grasping).
        solref: MuJoCo's contact ``solref`` (time constant [s], damping ratio).
        noslip_iterations: MuJoCo's no-slip solver iterations (0: off).
        friction: Friction coefficient (default: the plan's ``mu``).
    """

    timestep: float = 1e-3
    link_density: float = 1000.0
    impratio: float = 10.0
    solref: tuple[float, float] = (0.004, 1.0)
    noslip_iterations: int = 10
    friction: float | None = None

    def __post_init__(self) -> None:
        as_positive("timestep", self.timestep)
        as_positive("link_density", self.link_density)
        as_positive("impratio", self.impratio)
        if self.friction is not None and not (np.isfinite(self.friction) and self.friction >= 0):
            raise InvalidInputError(f"friction must be a finite number >= 0, got {self.friction!r}", self.friction)
        if not 2 * self.timestep <= self.solref[0]:
            raise InvalidInputError(
                f"solref's time constant {self.solref[0]!r} s must be at least twice the timestep {self.timestep!r} s "
                "(MuJoCo's stability rule)",
                self.solref,
            )


@dataclass
class SimModel:
    """A compiled MuJoCo model of a set-up and where the hand and object sit in it.

    Attributes:
        xml: The MJCF text (save it to open the scene in MuJoCo's own viewer).
        model: The ``mujoco.MjModel``.
        qpos_of: For each entry of Pinocchio's configuration, its address in MuJoCo's ``qpos``.
        dof_of: For each entry of Pinocchio's velocity, its address in MuJoCo's ``qvel``.
        servo: Actuator ids of the servos, in Pinocchio's order.
        motor: Actuator ids of the feed-forward motors, in Pinocchio's order.
        tip_geoms: Geom ids of each finger's fingertip sphere(s), by finger (1-based).
        object_geom: Geom id of the object.
        object_qpos: Address of the object's free joint in ``qpos`` (position, then w-x-y-z quaternion).
        object_dof: Address of the object's free joint in ``qvel``.
        friction: The friction coefficient of every contact.
        mass: The object's mass [kg].
    """

    xml: str
    model: Any
    qpos_of: np.ndarray
    dof_of: np.ndarray
    servo: np.ndarray
    motor: np.ndarray
    tip_geoms: dict[int, tuple[int, ...]]
    object_geom: int
    object_qpos: int
    object_dof: int
    friction: float
    mass: float


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ModelError('physics replay needs MuJoCo: pip install "fingerplan[sim]"') from exc
    return mujoco


def _fmt(values: Any) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.ravel(values))


def _quat(rotation: FloatArray) -> str:
    q = pin.Quaternion(np.asarray(rotation, dtype=float))
    return _fmt([q.w, q.x, q.y, q.z])


def _joint_axis(joint: Any) -> FloatArray:
    """A revolute joint's axis in its own frame (RX, RY, RZ or unaligned)."""
    name = joint.shortname()
    for suffix, axis in (("RX", (1.0, 0.0, 0.0)), ("RY", (0.0, 1.0, 0.0)), ("RZ", (0.0, 0.0, 1.0))):
        if name == f"JointModel{suffix}":
            return np.array(axis)
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    raise ModelError(f"MuJoCo replay supports revolute joints; got {name}")


def _geom(parent: ET.Element, assets: ET.Element, name: str, geometry: Any, placement: pin.SE3) -> ET.Element:
    """An MJCF geom for a coal shape at ``placement`` on ``parent`` (a mesh asset for a convex/mesh shape)."""
    attrs = {"name": name, "pos": _fmt(placement.translation), "quat": _quat(placement.rotation)}
    if isinstance(geometry, coal.Sphere):
        attrs.update(type="sphere", size=_fmt([geometry.radius]))
    elif isinstance(geometry, coal.Capsule):
        attrs.update(type="capsule", size=_fmt([geometry.radius, geometry.halfLength]))
    elif isinstance(geometry, coal.Cylinder):
        attrs.update(type="cylinder", size=_fmt([geometry.radius, geometry.halfLength]))
    elif isinstance(geometry, coal.Box):
        attrs.update(type="box", size=_fmt(geometry.halfSide))
    else:
        if hasattr(geometry, "points"):  # coal.Convex
            verts = np.array([np.asarray(p) for p in geometry.points()])
        elif hasattr(geometry, "vertices"):  # a BVH mesh
            verts = np.array([np.asarray(p) for p in geometry.vertices()])
        else:
            raise ModelError(f"MuJoCo replay cannot convert the collision shape {name!r} ({type(geometry).__name__})")
        ET.SubElement(assets, "mesh", name=f"{name}_mesh", vertex=_fmt(verts))
        attrs.update(type="mesh", mesh=f"{name}_mesh")
    return ET.SubElement(parent, "geom", attrs)


def build_model(setup: ManipulationSetup, options: SimOptions | None = None) -> SimModel:
    """The MuJoCo model of ``setup`` (module documentation); the object starts at the origin.

    Raises:
        ModelError: MuJoCo is not installed, a joint is not revolute, a collision shape
            cannot be converted, or MuJoCo refuses the model (its message).
    """
    mujoco = _mujoco()
    opt = options or SimOptions()
    hand, spec = setup.hand, setup.stability
    mu = float(spec.mu if opt.friction is None else opt.friction)
    root = _mjcf_root(opt, spec.gravity, mu)
    assets = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    actuator = ET.SubElement(root, "actuator")
    _add_hand(hand, world, assets, actuator)
    mass = float(spec.mass)
    _add_object(setup, world, assets, mass)
    xml = ET.tostring(root, encoding="unicode")
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ModelError(f"MuJoCo refused the model of this set-up: {exc}") from exc
    qpos_of, dof_of, servo, motor = _joint_addresses(mujoco, model, hand.model)
    tip_names = {g.name: f.index for f in hand.fingers for g in _tip_geometries(hand, f.index)}
    tips: dict[int, list[int]] = {f.index: [] for f in hand.fingers}
    for name, finger in tip_names.items():
        tips[finger].append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name))
    free = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")
    return SimModel(
        xml,
        model,
        qpos_of,
        dof_of,
        servo,
        motor,
        {k: tuple(v) for k, v in tips.items()},
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object"),
        int(model.jnt_qposadr[free]),
        int(model.jnt_dofadr[free]),
        mu,
        mass,
    )


def _mjcf_root(opt: SimOptions, gravity: Any, mu: float) -> ET.Element:
    """The MJCF's ``mujoco`` element with its compiler, physics options and geom defaults."""
    root = ET.Element("mujoco", model="fingerplan")
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        inertiafromgeom="auto",
        boundmass="1e-6",
        boundinertia="1e-10",
        balanceinertia="true",
    )
    option = ET.SubElement(
        root,
        "option",
        timestep=_fmt([opt.timestep]),
        gravity=_fmt(gravity),
        integrator="implicitfast",
        cone="elliptic",
        impratio=_fmt([opt.impratio]),
        noslip_iterations=str(int(opt.noslip_iterations)),
    )
    ET.SubElement(option, "flag", energy="enable")
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "geom",
        condim="3",
        friction=_fmt([mu, 0.0, 0.0]),
        solref=_fmt(opt.solref),
        contype=str(_HAND),
        conaffinity=str(_OBJECT),
        density=_fmt([opt.link_density]),
        rgba="0.6 0.6 0.65 1",
    )
    return root


def _add_hand(hand: Any, world: ET.Element, assets: ET.Element, actuator: ET.Element) -> None:
    """The hand's bodies (one per joint, with its hinge, servo and motor), then its collision geoms on them."""
    m = hand.model
    bodies: dict[int, ET.Element] = {0: world}
    for j in range(1, m.njoints):
        bodies[j] = _joint_body(m, j, bodies[int(m.parents[j])], actuator)
    geoms_of: dict[int, list[Any]] = {}
    for g in hand.collision_model.geometryObjects:
        geoms_of.setdefault(int(g.parentJoint), []).append(g)
    for j, objs in geoms_of.items():
        for g in objs:
            _geom(bodies[j], assets, g.name, g.geometry, g.placement)


def _joint_body(m: pin.Model, j: int, parent: ET.Element, actuator: ET.Element) -> ET.Element:
    """Joint ``j``'s body on ``parent``: its URDF inertia (if any) and hinge; its servo and motor on ``actuator``."""
    placement = m.jointPlacements[j]
    body = ET.SubElement(
        parent,
        "body",
        name=f"body_{m.names[j]}",
        pos=_fmt(placement.translation),
        quat=_quat(placement.rotation),
        gravcomp="1",
    )
    inertia = m.inertias[j]
    if inertia.mass > 0:
        ET.SubElement(
            body,
            "inertial",
            pos=_fmt(inertia.lever),
            mass=_fmt([inertia.mass]),
            fullinertia=_fmt(inertia.inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]),
        )
    idx = m.joints[j].idx_q
    effort = float(m.effortLimit[idx])
    jattrs = {
        "name": m.names[j],
        "type": "hinge",
        "axis": _fmt(_joint_axis(m.joints[j])),
        "range": _fmt([m.lowerPositionLimit[idx], m.upperPositionLimit[idx]]),
        "limited": "true",
    }
    if effort > 0:
        jattrs.update(actuatorfrclimited="true", actuatorfrcrange=_fmt([-effort, effort]))
    ET.SubElement(body, "joint", jattrs)
    ET.SubElement(
        actuator,
        "general",
        name=f"servo_{m.names[j]}",
        joint=m.names[j],
        gainprm="0",
        biastype="affine",
        biasprm="0 0 0",
    )
    ET.SubElement(actuator, "motor", name=f"motor_{m.names[j]}", joint=m.names[j], gear="1")
    return body


def _add_object(setup: ManipulationSetup, world: ET.Element, assets: ET.Element, mass: float) -> None:
    """The object as a free body of ``mass`` [kg]: its tessellation as a convex mesh, a uniform solid's inertia.

    Its centre of mass is the plan's (`GraspedObject.center_of_mass`: the solid's, or a stated
    one); the inertia about it is the uniform solid's about its own centre.
    """
    tess = setup.obj.tessellation
    m0, _, inertia0 = setup.obj.mass_properties(1.0)
    com = setup.obj.center_of_mass
    ET.SubElement(assets, "mesh", name="object_mesh", vertex=_fmt(tess.vertices), face=_fmt(tess.triangles))
    obj = ET.SubElement(world, "body", name="object", pos="0 0 0")
    ET.SubElement(obj, "freejoint", name="object_free")
    ET.SubElement(
        obj,
        "inertial",
        pos=_fmt(com),
        mass=_fmt([mass]),
        fullinertia=_fmt((mass / m0) * inertia0[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]),
    )
    ET.SubElement(
        obj,
        "geom",
        name="object",
        type="mesh",
        mesh="object_mesh",
        contype=str(_OBJECT),
        conaffinity=str(_HAND),
        rgba="0.91 0.85 0.69 1",
        density="0",
    )


def _joint_addresses(mujoco: Any, model: Any, m: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each of Pinocchio's joints: its ``qpos`` and ``qvel`` addresses, its servo's and its motor's ids."""
    pin_joint = [m.joints[j] for j in range(1, m.njoints)]
    qpos_of = np.zeros(m.nq, dtype=int)
    dof_of = np.zeros(m.nv, dtype=int)
    for jm, name in zip(pin_joint, m.names[1:]):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        qpos_of[jm.idx_q] = model.jnt_qposadr[jid]
        dof_of[jm.idx_v] = model.jnt_dofadr[jid]
    servo = np.zeros(m.nv, dtype=int)
    motor = np.zeros(m.nv, dtype=int)
    for jm, name in zip(pin_joint, m.names[1:]):
        servo[jm.idx_v] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"servo_{name}")
        motor[jm.idx_v] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{name}")
    return qpos_of, dof_of, servo, motor


def _tip_geometries(hand: Any, finger: int) -> list[Any]:
    """The collision objects of finger ``finger``'s fingertip sphere(s)."""
    return [hand.collision_model.geometryObjects[k] for k in hand.tip_geometry_ids(finger)]
