"""Talos in pinocchio: free-flyer model, joint naming, half-sitting posture, frames, limits.

The model is the ``talos_reduced_box.urdf`` of the ``example-robot-data`` wheel
with a free-flyer root (``q = [base position (3), base quaternion xyzw (4),
joints (32)]``, ``v = [base linear (3, local), base angular (3, local),
joints (32)]``, pinocchio conventions).

Actuated joints are named as in the URDF (``leg_left_1_joint`` ...); arrays of
joint values in this package ("joint vectors") follow :attr:`RobotModel.joint_names`,
the pinocchio order, and :meth:`RobotModel.joint_vector_from_names` maps any
other order (a ``sensor_msgs/JointState``, the simulator's actuators) onto it.

Frames used by the controller:

* ``left_sole_link`` / ``right_sole_link``: sole centres on the ground plane,
  z up, x forward (0.107 m below the ankle roll axis);
* ``torso_2_link``: the trunk whose attitude the stabilizer controls;
* ``imu_link``: the trunk IMU (fixed to ``torso_2_link``);
* ``leg_left_6_link`` / ``leg_right_6_link``: the ankle (F/T sensor) links.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from reactive_stepping.errors import InvalidInputError, ModelError
from reactive_stepping.types import Side

LOG = logging.getLogger(__name__)

BASE_NQ = 7  # free-flyer configuration size: position (3) + quaternion (4)
BASE_NV = 6  # free-flyer velocity size: linear (3) + angular (3)

SOLE_FRAME = {Side.LEFT: "left_sole_link", Side.RIGHT: "right_sole_link"}
ANKLE_FRAME = {Side.LEFT: "leg_left_6_link", Side.RIGHT: "leg_right_6_link"}
TORSO_FRAME = "torso_2_link"
IMU_FRAME = "imu_link"
BASE_FRAME = "base_link"

SOLE_LENGTH = 0.21  # [m] box sole along x
SOLE_WIDTH = 0.13  # [m] box sole along y

# Half-sitting posture of the Talos SRDF (example-robot-data talos.srdf), [rad].
HALF_SITTING: dict[str, float] = {
    "leg_left_1_joint": 0.0,
    "leg_left_2_joint": 0.0,
    "leg_left_3_joint": -0.411354,
    "leg_left_4_joint": 0.859395,
    "leg_left_5_joint": -0.448041,
    "leg_left_6_joint": -0.001708,
    "leg_right_1_joint": 0.0,
    "leg_right_2_joint": 0.0,
    "leg_right_3_joint": -0.411354,
    "leg_right_4_joint": 0.859395,
    "leg_right_5_joint": -0.448041,
    "leg_right_6_joint": -0.001708,
    "torso_1_joint": 0.0,
    "torso_2_joint": 0.006761,
    "arm_left_1_joint": 0.25847,
    "arm_left_2_joint": 0.173046,
    "arm_left_3_joint": -0.0002,
    "arm_left_4_joint": -0.525366,
    "arm_left_5_joint": 0.0,
    "arm_left_6_joint": 0.0,
    "arm_left_7_joint": 0.1,
    "gripper_left_joint": 0.0,
    "arm_right_1_joint": -0.25847,
    "arm_right_2_joint": -0.173046,
    "arm_right_3_joint": 0.0002,
    "arm_right_4_joint": -0.525366,
    "arm_right_5_joint": 0.0,
    "arm_right_6_joint": 0.0,
    "arm_right_7_joint": 0.1,
    "gripper_right_joint": 0.0,
    "head_1_joint": 0.0,
    "head_2_joint": 0.0,
}

LEG_JOINT_PREFIXES = ("leg_left_", "leg_right_")
TORSO_JOINT_PREFIX = "torso_"


def default_urdf_path() -> Path:
    """``talos_reduced_box.urdf`` of the example-robot-data wheel installed in this prefix."""
    rel = Path("share/example-robot-data/robots/talos_data/robots/talos_reduced_box.urdf")
    candidates = [Path(p) / "cmeel.prefix" / rel for p in sys.path if p.endswith("site-packages")]
    candidates.append(Path(sys.prefix) / rel)
    for c in candidates:
        if c.is_file():
            return c
    raise ModelError(
        "talos_reduced_box.urdf not found; install the example-robot-data wheel",
        looked_in=[str(c) for c in candidates],
    )


@dataclass(frozen=True)
class RobotModel:
    """A pinocchio free-flyer model plus the names and indices the controller needs.

    Attributes:
        model: pinocchio model (free-flyer root).
        joint_names: Actuated joint names in pinocchio order (length ``n_joints``).
        joint_lower: Lower position limits [rad], (n_joints,).
        joint_upper: Upper position limits [rad], (n_joints,).
        joint_velocity_limit: Velocity limits [rad/s], (n_joints,).
        q_half_sitting: Full configuration (nq,) of the half-sitting posture with
            both soles on the ground plane z = 0 and the base above the world
            origin (as the MuJoCo bridge spawns the robot).
        sole_frame_id: Side -> pinocchio frame id of the sole.
        ankle_frame_id: Side -> pinocchio frame id of the ankle (F/T) link.
        torso_frame_id: Frame id of ``torso_2_link``.
        imu_frame_id: Frame id of ``imu_link``.
        base_frame_id: Frame id of ``base_link``.
        mass: Total mass [kg].
    """

    model: pin.Model
    joint_names: tuple[str, ...]
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    joint_velocity_limit: np.ndarray
    q_half_sitting: np.ndarray
    sole_frame_id: Mapping[Side, int]
    ankle_frame_id: Mapping[Side, int]
    torso_frame_id: int
    imu_frame_id: int
    base_frame_id: int
    mass: float

    @property
    def n_joints(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    @property
    def nq(self) -> int:
        """Configuration size (free flyer included)."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Velocity size (free flyer included)."""
        return int(self.model.nv)

    def frame_id(self, name: str) -> int:
        """pinocchio frame id of ``name``; :class:`ModelError` if the model has none."""
        if not self.model.existFrame(name):
            raise ModelError(f"the model has no frame {name!r}", frame=name)
        return int(self.model.getFrameId(name))

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in joint vectors."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise InvalidInputError("joint name", name, "not a joint of the Talos model") from None

    def joint_indices(self, prefixes: Sequence[str]) -> np.ndarray:
        """Indices (in joint vectors) of the joints whose name starts with one of ``prefixes``."""
        return np.array(
            [i for i, n in enumerate(self.joint_names) if n.startswith(tuple(prefixes))], dtype=int
        )

    def joint_vector_from_names(
        self, names: Sequence[str], values: np.ndarray, *, default: np.ndarray | None = None
    ) -> np.ndarray:
        """Reorder ``values`` given for ``names`` into a joint vector of this model.

        Joints of the model absent from ``names`` take ``default`` (half-sitting
        if None). Unknown names raise :class:`InvalidInputError`.
        """
        values = np.asarray(values, dtype=float)
        if len(names) != values.shape[0]:
            raise InvalidInputError(
                "joint values", values.shape, f"expected {len(names)} values for {len(names)} names"
            )
        out = self.half_sitting_joints() if default is None else np.array(default, dtype=float)
        for name, value in zip(names, values, strict=True):
            out[self.joint_index(name)] = value
        return out

    def half_sitting_joints(self) -> np.ndarray:
        """Joint vector (n_joints,) of the half-sitting posture [rad]."""
        return self.q_half_sitting[BASE_NQ:].copy()

    def configuration(
        self, base_position: np.ndarray, base_rotation: np.ndarray, joint_q: np.ndarray
    ) -> np.ndarray:
        """Full configuration q (nq,) from a base pose (world) and a joint vector."""
        q = np.empty(self.nq)
        q[:3] = base_position
        q[3:BASE_NQ] = pin.Quaternion(np.asarray(base_rotation, dtype=float)).coeffs()  # xyzw
        q[BASE_NQ:] = joint_q
        return q

    def clamp_joints(self, joint_q: np.ndarray) -> np.ndarray:
        """``joint_q`` clipped to the position limits."""
        return np.minimum(np.maximum(joint_q, self.joint_lower), self.joint_upper)


def load_talos(urdf_path: str | Path | None = None) -> RobotModel:
    """Load Talos with a free-flyer root and place the half-sitting posture on the ground.

    Args:
        urdf_path: URDF file; the example-robot-data ``talos_reduced_box.urdf`` if None.

    Raises:
        ModelError: the file cannot be loaded or lacks a frame or joint used here.
    """
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    try:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"cannot load URDF {path}: {exc}", path=str(path)) from exc
    names = tuple(model.names[i] for i in range(2, model.njoints))  # 0 universe, 1 root
    for j in range(2, model.njoints):
        if model.joints[j].nq != 1:
            raise ModelError(f"joint {model.names[j]} is not a 1-DoF joint", joint=model.names[j])
    missing = sorted(set(HALF_SITTING) - set(names))
    if missing:
        raise ModelError(f"URDF {path} lacks joints {missing}", path=str(path))

    def frame(name: str) -> int:
        if not model.existFrame(name):
            raise ModelError(f"URDF {path} has no frame {name!r}", frame=name)
        return int(model.getFrameId(name))

    sole = {s: frame(SOLE_FRAME[s]) for s in Side}
    ankle = {s: frame(ANKLE_FRAME[s]) for s in Side}

    q = pin.neutral(model)
    q[BASE_NQ:] = [HALF_SITTING.get(n, 0.0) for n in names]
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    left = data.oMf[sole[Side.LEFT]].translation
    right = data.oMf[sole[Side.RIGHT]].translation
    q[2] -= (left[2] + right[2]) / 2.0  # soles on z = 0, base above the world origin

    lower = model.lowerPositionLimit[BASE_NQ:].copy()
    upper = model.upperPositionLimit[BASE_NQ:].copy()
    return RobotModel(
        model=model,
        joint_names=names,
        joint_lower=lower,
        joint_upper=upper,
        joint_velocity_limit=model.velocityLimit[BASE_NV:].copy(),
        q_half_sitting=q,
        sole_frame_id=sole,
        ankle_frame_id=ankle,
        torso_frame_id=frame(TORSO_FRAME),
        imu_frame_id=frame(IMU_FRAME),
        base_frame_id=frame(BASE_FRAME),
        mass=float(sum(inertia.mass for inertia in model.inertias)),
    )
