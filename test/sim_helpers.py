"""Test helpers: the MuJoCo Talos with the stabilizer in the loop (test code only)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from reactive_stepping.reference import FootReference, Reference
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import EstimatedState, ImuSample, WrenchSample
from reactive_stepping.wholebody.robot_model import RobotModel
from reactive_stepping.wholebody.stabilizer import Stabilizer, StabilizerOutput
from sim_bridge.robot.observation import Observation
from sim_bridge.robot.sim import TalosSim


def sensors(
    robot: RobotModel, sim: TalosSim, obs: Observation
) -> tuple[np.ndarray, np.ndarray, ImuSample, WrenchSample, WrenchSample]:
    """(joint_q, joint_dq, imu, left, right) in the core's conventions (model joint order)."""
    q = robot.joint_vector_from_names(sim.joint_names, obs.q)
    dq = robot.joint_vector_from_names(sim.joint_names, obs.dq, default=np.zeros(robot.n_joints))
    w, x, y, z = obs.imu.quat
    imu = ImuSample(np.array([x, y, z, w]), obs.imu.gyro, obs.imu.acc)
    left = WrenchSample(obs.left_wrench.force, obs.left_wrench.torque)
    right = WrenchSample(obs.right_wrench.force, obs.right_wrench.torque)
    return q, dq, imu, left, right


def to_sim_order(robot: RobotModel, sim: TalosSim, q_des: np.ndarray) -> np.ndarray:
    """Model-order joint vector -> the simulator's order."""
    return q_des[[robot.joint_index(n) for n in sim.joint_names]]


def standing_reference(robot: RobotModel, t: float = 0.0) -> Reference:
    """COM at rest over the middle of the half-sitting soles, both feet in contact."""
    data = robot.model.createData()
    q0 = robot.q_half_sitting
    pin.framesForwardKinematics(robot.model, data, q0)
    com = pin.centerOfMass(robot.model, data, q0)
    feet = {s: data.oMf[robot.sole_frame_id[s]].translation.copy() for s in Side}
    mid = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT])
    return Reference(
        t=t,
        com_position=np.array([mid[0], mid[1], com[2]]),
        zmp=mid,
        left_foot=FootReference(position=feet[Side.LEFT]),
        right_foot=FootReference(position=feet[Side.RIGHT]),
    )


def contact_force_centre(sim: TalosSim) -> tuple[np.ndarray, float]:
    """Centre of the floor contact forces on the soles (x, y) [m] and their vertical sum [N]."""
    model, data = sim.model, sim.data
    soles = set(sim.talos.sole_geoms)
    force6 = np.zeros(6)
    moment = np.zeros(2)
    total = 0.0
    for i in range(data.ncon):
        c = data.contact[i]
        pair = {int(c.geom1), int(c.geom2)}
        if sim.talos.floor_geom not in pair or not pair & soles:
            continue
        mujoco.mj_contactForce(model, data, i, force6)
        f_world = c.frame.reshape(3, 3).T @ force6[:3]
        fz = abs(float(f_world[2]))
        moment += fz * np.asarray(c.pos[:2])
        total += fz
    return (moment / total if total > 0.0 else np.full(2, np.nan)), total


@dataclass
class LoopLog:
    """What a closed-loop run recorded, one row per tick."""

    t: list[float] = field(default_factory=list)
    com_error: list[np.ndarray] = field(default_factory=list)  # reference - true COM
    base_error: list[np.ndarray] = field(default_factory=list)  # estimate - true base
    com_estimate_error: list[np.ndarray] = field(default_factory=list)
    zmp_error: list[np.ndarray] = field(default_factory=list)  # estimate - contact centre
    q_des: list[np.ndarray] = field(default_factory=list)
    outputs: list[StabilizerOutput] = field(default_factory=list)
    fell: bool = False

    def rms_com_error(self) -> float:
        e = np.array(self.com_error)[:, :2]
        return float(np.sqrt((e**2).sum(axis=1).mean()))


def run_closed_loop(
    robot: RobotModel,
    stabilizer: Stabilizer,
    reference: Callable[[float], Reference],
    duration: float,
    sim: TalosSim | None = None,
    keep_outputs: bool = False,
) -> tuple[LoopLog, TalosSim]:
    """Run the stabilizer on the MuJoCo Talos for ``duration`` [s] (stops at a fall)."""
    sim = sim if sim is not None else TalosSim()
    obs = sim.reset()
    log = LoopLog()
    while obs.t < duration - 1e-9:
        ref = reference(obs.t)
        out = stabilizer.update(obs.t, *sensors(robot, sim, obs), ref)
        est: EstimatedState | None = stabilizer.estimator.last
        gt = obs.ground_truth
        log.t.append(obs.t)
        log.com_error.append(ref.com_position - gt.com)
        if est is not None:
            log.base_error.append(est.base_position - gt.base_pos)
            log.com_estimate_error.append(est.com - gt.com)
            centre, fz = contact_force_centre(sim)
            if fz > 50.0 and est.zmp_valid:  # [N] loaded
                log.zmp_error.append(est.zmp[:2] - centre)
        log.q_des.append(out.q_des)
        if keep_outputs:
            log.outputs.append(out)
        obs = sim.step(to_sim_order(robot, sim, out.q_des))
        if obs.fallen:
            log.fell = True
            break
    return log, sim
