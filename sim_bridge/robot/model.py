"""Build the MuJoCo model of Talos and the disturbance pendulum at run time.

The robot comes from the ``example-robot-data`` wheel's
``talos_reduced_box.urdf`` (90.3 kg, 32 revolute joints, box soles
0.21 × 0.13 m), loaded with :class:`mujoco.MjSpec` and completed here:

* a free joint on ``base_link`` and a floor plane;
* one position servo per revolute joint (``tau = kp (q_des - q) - kv dq``),
  gains per joint group from :class:`~sim_bridge.robot.config.SimConfig`, control
  range = joint range, rotor armature on every joint;
* collision filtering: robot geoms collide with the floor and the bob but not
  with each other; the bob collides with the robot only;
* soles: the URDF's box collision geom of ``leg_*_6_link`` is moved to the
  (URDF) ``*_sole_link`` body, **raised by 3 mm so its bottom face is the sole
  frame** (in the URDF the sole frame sits 3 mm inside the box). The sole frame
  (pinocchio's ``left_sole_link`` / ``right_sole_link``) is thus on the ground
  when the foot is flat, and the 6-axis force/torque sensor at the sole site
  measures the ground reaction (minus the 10 g of the sole body);
* sensors: IMU site at the ``base_link`` origin (axes of ``base_link``):
  orientation, gyro, accelerometer; force/torque at each sole site;
* the pendulum rig: a mocap pivot (placed at reset from the scenario), a hinge,
  a massless rod and a spherical bob of the scenario's mass.

Half-sitting is the standard Talos posture of ``talos.srdf`` (group state
``half_sitting``); the base height is computed so the soles touch the floor.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from reactive_stepping.errors import ModelError
from reactive_stepping.types import Side
from reactive_stepping.wholebody.robot_model import (
    ANKLE_FRAME,
    BASE_FRAME,
    HALF_SITTING,
    SOLE_FRAME,
    SOLE_LENGTH,
    SOLE_WIDTH,
    default_urdf_path,
)
from sim_bridge.robot.config import PendulumConfig, SimConfig

# Collision bitmasks: contact if (a.contype & b.conaffinity) or (b.contype & a.conaffinity).
FLOOR_BIT = 1
ROBOT_BIT = 2
BOB_BIT = 4

SOLE_THICKNESS = 0.02  # [m] box sole of talos_reduced_box.urdf
SOLE_SIZE = (SOLE_LENGTH, SOLE_WIDTH, SOLE_THICKNESS)  # [m] length, width, thickness
SOLE_FRAME_TO_BOX_CENTRE = (0.0, 0.0, SOLE_SIZE[2] / 2.0)  # [m] bottom face on the sole frame
# Keep visual meshes (video), the sole bodies (F/T sensors) and the mesh sub-directories.
URDF_COMPILER_OPTIONS = (
    '<mujoco><compiler discardvisual="false" fusestatic="false" strippath="false"/></mujoco>'
)
ROD_RADIUS = 0.012  # [m] drawn only, massless, no collision

BASE_BODY = BASE_FRAME
SOLE_BODIES = (SOLE_FRAME[Side.LEFT], SOLE_FRAME[Side.RIGHT])  # the controller's sole frames
ANKLE_BODIES = (ANKLE_FRAME[Side.LEFT], ANKLE_FRAME[Side.RIGHT])
IMU_SITE = "imu"
SOLE_SITES = ("left_sole_ft", "right_sole_ft")
FLOOR_GEOM = "floor"
BOB_GEOM = "pendulum_bob"
PIVOT_BODY = "pendulum_pivot"
PENDULUM_BODY = "pendulum"
PENDULUM_HINGE = "pendulum_hinge"


def urdf_path() -> Path:
    """``talos_reduced_box.urdf`` of the example-robot-data wheel (the controller's model too)."""
    return default_urdf_path()


def joint_group(name: str) -> str:
    """The gain group of a joint: legs, torso, arms, head or grippers."""
    for prefix, group in (
        ("leg_", "legs"),
        ("torso_", "torso"),
        ("arm_", "arms"),
        ("head_", "head"),
        ("gripper_", "grippers"),
    ):
        if name.startswith(prefix):
            return group
    raise ModelError(f"joint {name!r} belongs to no gain group")


def _urdf_effort_limits(text: str) -> dict[str, float]:
    root = ET.fromstring(text)
    out: dict[str, float] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") == "revolute" and limit is not None and limit.get("effort"):
            out[str(joint.get("name"))] = float(limit.get("effort", "0"))
    return out


@dataclass(frozen=True)
class TalosModel:
    """The compiled model and the indices the simulation needs."""

    model: mujoco.MjModel
    joint_names: tuple[str, ...]  # actuated joints, in MuJoCo (= URDF depth-first) order
    qpos_adr: np.ndarray  # (n,) qpos index of each actuated joint
    dof_adr: np.ndarray  # (n,) qvel index of each actuated joint
    lower: np.ndarray  # (n,) [rad] joint limits
    upper: np.ndarray  # (n,) [rad]
    effort_limit: np.ndarray  # (n,) [N*m] URDF effort limits
    q_half_sitting: np.ndarray  # (n,) [rad]
    init_qpos: np.ndarray  # (nq,) half-sitting, soles on the floor, pendulum hanging
    nominal_base_height: float  # [m] base_link height at init_qpos
    robot_mass: float  # [kg]
    base_body: int
    sole_bodies: tuple[int, int]
    sole_geoms: tuple[int, int]
    floor_geom: int
    bob_geom: int
    robot_geom_mask: np.ndarray  # (ngeom,) bool: geom belongs to the robot
    pivot_mocap: int
    hinge_qpos: int
    hinge_dof: int
    imu_quat_adr: int
    imu_gyro_adr: int
    imu_acc_adr: int
    sole_force_adr: tuple[int, int]
    sole_torque_adr: tuple[int, int]
    pendulum: PendulumConfig
    urdf: Path


def build_talos_model(cfg: SimConfig, pendulum: PendulumConfig | None = None) -> TalosModel:
    """Compile Talos, its sensors, the floor and the pendulum rig into an MjModel."""
    pendulum = pendulum if pendulum is not None else PendulumConfig(enabled=False)
    path = urdf_path()
    text = path.read_text()
    effort = _urdf_effort_limits(text)
    robots_dir = path.parent.parent.parent  # .../robots
    text = text.replace("package://example-robot-data/robots/", f"{robots_dir}/")
    text, n_sub = re.subn(
        r"(<robot[^>]*>)",
        r"\1" + URDF_COMPILER_OPTIONS,
        text,
        count=1,
    )
    if n_sub != 1:
        raise ModelError(f"{path}: no <robot> element")
    spec = mujoco.MjSpec.from_string(text)
    spec.modelname = "talos_pendulum"
    _set_options(spec, cfg)
    base = spec.body(BASE_BODY)
    if base is None:
        raise ModelError(f"{path}: no body {BASE_BODY!r}")
    base.add_freejoint(name="root")
    _add_floor(spec)
    _move_soles(spec, cfg)
    _filter_collisions(spec)
    _add_servos(spec, cfg, effort)
    _add_sensors(spec)
    _add_pendulum(spec, pendulum)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ModelError(f"MuJoCo could not compile the Talos model: {exc}") from exc
    return _index(model, pendulum, effort, path)


def _set_options(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    spec.option.timestep = cfg.timestep
    spec.option.integrator = {
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "RK4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[cfg.integrator]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.visual.global_.offwidth = max(cfg.video.width, 640)
    spec.visual.global_.offheight = max(cfg.video.height, 480)
    spec.visual.map.znear = 0.01
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]


def _add_floor(spec: mujoco.MjSpec) -> None:
    tex = spec.add_texture()
    tex.name = "floor_grid"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = [0.25, 0.3, 0.35]
    tex.rgb2 = [0.35, 0.4, 0.45]
    tex.width = 256
    tex.height = 256
    mat = spec.add_material()
    mat.name = "floor_grid"
    textures = list(mat.textures)
    textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "floor_grid"
    mat.textures = textures
    mat.texrepeat = [2.0, 2.0]
    mat.texuniform = True
    floor = spec.worldbody.add_geom()
    floor.name = FLOOR_GEOM
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [20.0, 20.0, 0.1]
    floor.material = "floor_grid"
    floor.contype = FLOOR_BIT
    floor.conaffinity = ROBOT_BIT
    floor.group = 2  # drawn with the pendulum; group 0 = robot collision hulls
    light = spec.worldbody.add_light()
    light.pos = [0.0, -1.0, 4.0]
    light.dir = [0.0, 0.3, -1.0]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.diffuse = [0.8, 0.8, 0.8]


def _move_soles(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    """Box sole from leg_*_6_link to *_sole_link, bottom face on the sole frame."""
    half = [s / 2.0 for s in SOLE_SIZE]
    for ankle_name, sole_name, site_name in zip(ANKLE_BODIES, SOLE_BODIES, SOLE_SITES, strict=True):
        ankle = spec.body(ankle_name)
        sole = spec.body(sole_name)
        if ankle is None or sole is None:
            raise ModelError(f"Talos URDF lacks {ankle_name!r} or {sole_name!r}")
        boxes = [g for g in ankle.geoms if g.type == mujoco.mjtGeom.mjGEOM_BOX]
        if len(boxes) != 1:
            raise ModelError(f"{ankle_name}: expected one box sole geom, found {len(boxes)}")
        spec.delete(boxes[0])
        box = sole.add_geom()
        box.name = f"{sole_name}_box"
        box.type = mujoco.mjtGeom.mjGEOM_BOX
        box.size = half
        box.pos = list(SOLE_FRAME_TO_BOX_CENTRE)
        box.friction = [cfg.sole_friction, 0.005, 0.0001]
        box.rgba = [0.2, 0.2, 0.2, 1.0]
        box.mass = 0.0
        site = sole.add_site()
        site.name = site_name
        site.size = [0.01, 0.01, 0.01]


def _filter_collisions(spec: mujoco.MjSpec) -> None:
    for geom in spec.geoms:
        if geom.name == FLOOR_GEOM:
            continue
        if geom.contype == 0 and geom.conaffinity == 0:  # URDF visual geom
            geom.group = 1
            continue
        geom.contype = ROBOT_BIT
        geom.conaffinity = 0
        geom.group = 0


def _add_servos(spec: mujoco.MjSpec, cfg: SimConfig, effort: dict[str, float]) -> None:
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = joint.name
        gains = getattr(cfg.gains, joint_group(name))
        joint.armature = cfg.armature
        joint.damping = [cfg.joint_damping, 0.0, 0.0]  # linear term first
        act = spec.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=gains.kp, kv=gains.kv)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = list(joint.range)
        if cfg.effort_limits and name in effort:
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-effort[name], effort[name]]


def _add_sensors(spec: mujoco.MjSpec) -> None:
    base = spec.body(BASE_BODY)
    imu = base.add_site()
    imu.name = IMU_SITE
    imu.size = [0.01, 0.01, 0.01]
    site = mujoco.mjtObj.mjOBJ_SITE
    for sensor_type, name in (
        (mujoco.mjtSensor.mjSENS_FRAMEQUAT, "imu_quat"),
        (mujoco.mjtSensor.mjSENS_GYRO, "imu_gyro"),
        (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "imu_acc"),
    ):
        s = spec.add_sensor()
        s.name = name
        s.type = sensor_type
        s.objtype = site
        s.objname = IMU_SITE
    for site_name in SOLE_SITES:
        for sensor_type, suffix in (
            (mujoco.mjtSensor.mjSENS_FORCE, "force"),
            (mujoco.mjtSensor.mjSENS_TORQUE, "torque"),
        ):
            s = spec.add_sensor()
            s.name = f"{site_name}_{suffix}"
            s.type = sensor_type
            s.objtype = site
            s.objname = site_name


def _add_pendulum(spec: mujoco.MjSpec, cfg: PendulumConfig) -> None:
    """Mocap pivot -> hinge (about the pivot's y axis) -> massless rod + bob.

    In the pivot frame the bob hangs at (0, 0, -L); a positive hinge angle moves
    it towards -x. The pivot's +x axis points from the robot to the pivot, so a
    release at a negative angle swings the bob into the robot.
    """
    pivot = spec.worldbody.add_body()
    pivot.name = PIVOT_BODY
    pivot.mocap = True
    pivot.pos = [0.0, 0.0, 10.0]  # placed at reset
    arm = pivot.add_body()
    arm.name = PENDULUM_BODY
    L = cfg.rod_length
    arm.explicitinertial = True
    arm.mass = cfg.mass
    arm.ipos = [0.0, 0.0, -L]
    sphere_inertia = 0.4 * cfg.mass * cfg.bob_radius**2  # [kg*m^2] solid sphere
    arm.inertia = [sphere_inertia] * 3
    hinge = arm.add_joint()
    hinge.name = PENDULUM_HINGE
    hinge.type = mujoco.mjtJoint.mjJNT_HINGE
    hinge.axis = [0.0, 1.0, 0.0]
    hinge.armature = 0.0
    hinge.damping = [0.0, 0.0, 0.0]
    rod = arm.add_geom()
    rod.name = "pendulum_rod"
    rod.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    rod.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -L + cfg.bob_radius]
    rod.size = [ROD_RADIUS, 0.0, 0.0]
    rod.contype = 0
    rod.conaffinity = 0
    rod.mass = 0.0
    rod.group = 2
    rod.rgba = [0.6, 0.6, 0.6, 1.0]
    bob = arm.add_geom()
    bob.name = BOB_GEOM
    bob.type = mujoco.mjtGeom.mjGEOM_SPHERE
    bob.size = [cfg.bob_radius, 0.0, 0.0]
    bob.pos = [0.0, 0.0, -L]
    bob.contype = BOB_BIT
    bob.conaffinity = ROBOT_BIT
    bob.mass = 0.0
    bob.group = 2
    bob.rgba = [0.85, 0.2, 0.1, 1.0]


def _index(
    model: mujoco.MjModel, pendulum: PendulumConfig, effort: dict[str, float], path: Path
) -> TalosModel:
    def oid(kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ModelError(f"model lacks {kind.name} {name!r}")
        return int(i)

    names = tuple(model.actuator(i).name for i in range(model.nu))
    missing = set(HALF_SITTING) ^ set(names)
    if missing:
        raise ModelError(f"actuated joints differ from the half-sitting table: {sorted(missing)}")
    jids = [oid(mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    qpos_adr = np.array([model.jnt_qposadr[j] for j in jids], dtype=int)
    dof_adr = np.array([model.jnt_dofadr[j] for j in jids], dtype=int)
    lower = np.array([model.jnt_range[j][0] for j in jids])
    upper = np.array([model.jnt_range[j][1] for j in jids])
    q_hs = np.array([HALF_SITTING[n] for n in names])
    base = oid(mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    sole_bodies = tuple(oid(mujoco.mjtObj.mjOBJ_BODY, n) for n in SOLE_BODIES)
    sole_geoms = tuple(oid(mujoco.mjtObj.mjOBJ_GEOM, f"{n}_box") for n in SOLE_BODIES)
    pendulum_body = oid(mujoco.mjtObj.mjOBJ_BODY, PENDULUM_BODY)
    pivot = oid(mujoco.mjtObj.mjOBJ_BODY, PIVOT_BODY)
    hinge = oid(mujoco.mjtObj.mjOBJ_JOINT, PENDULUM_HINGE)
    robot_bodies = {b for b in range(model.nbody) if b != 0 and _root_of(model, b) == base}
    robot_geom_mask = np.array(
        [int(model.geom_bodyid[g]) in robot_bodies for g in range(model.ngeom)]
    )

    def sens(name: str) -> int:
        return int(model.sensor_adr[oid(mujoco.mjtObj.mjOBJ_SENSOR, name)])

    # Half-sitting with the lowest sole corner on the floor.
    init = np.array(model.qpos0, dtype=float)
    init[0:3] = 0.0
    init[3:7] = (1.0, 0.0, 0.0, 0.0)
    init[qpos_adr] = q_hs
    data = mujoco.MjData(model)
    data.qpos[:] = init
    mujoco.mj_kinematics(model, data)
    lowest = min(_box_bottom_z(model, data, g) for g in sole_geoms)
    init[2] = -lowest
    robot_mass = float(model.body_subtreemass[base])
    del pendulum_body, pivot
    return TalosModel(
        model=model,
        joint_names=names,
        qpos_adr=qpos_adr,
        dof_adr=dof_adr,
        lower=lower,
        upper=upper,
        effort_limit=np.array([effort.get(n, math.inf) for n in names]),
        q_half_sitting=q_hs,
        init_qpos=init,
        nominal_base_height=float(init[2]),
        robot_mass=robot_mass,
        base_body=base,
        sole_bodies=(sole_bodies[0], sole_bodies[1]),
        sole_geoms=(sole_geoms[0], sole_geoms[1]),
        floor_geom=oid(mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM),
        bob_geom=oid(mujoco.mjtObj.mjOBJ_GEOM, BOB_GEOM),
        robot_geom_mask=robot_geom_mask,
        pivot_mocap=int(model.body_mocapid[oid(mujoco.mjtObj.mjOBJ_BODY, PIVOT_BODY)]),
        hinge_qpos=int(model.jnt_qposadr[hinge]),
        hinge_dof=int(model.jnt_dofadr[hinge]),
        imu_quat_adr=sens("imu_quat"),
        imu_gyro_adr=sens("imu_gyro"),
        imu_acc_adr=sens("imu_acc"),
        sole_force_adr=(sens(f"{SOLE_SITES[0]}_force"), sens(f"{SOLE_SITES[1]}_force")),
        sole_torque_adr=(sens(f"{SOLE_SITES[0]}_torque"), sens(f"{SOLE_SITES[1]}_torque")),
        pendulum=pendulum,
        urdf=path,
    )


def _root_of(model: mujoco.MjModel, body: int) -> int:
    """The child of the world at the top of ``body``'s branch."""
    while int(model.body_parentid[body]) != 0:
        body = int(model.body_parentid[body])
    return body


def _box_bottom_z(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    half = model.geom_size[geom]
    R = data.geom_xmat[geom].reshape(3, 3)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    return float(np.min(data.geom_xpos[geom][2] + corners @ R[2]))
