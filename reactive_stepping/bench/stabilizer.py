"""Benchmark of one stabilizer cycle: estimation + balance feedback + whole-body IK.

The references are those of a walk of the reactive stepper (computed before
timing, not timed). The "robot" is kinematic: the measured joints are the
previous command, the IMU reports the IK's base attitude, and each contact
foot carries its share of the weight at its sole centre — so every tick runs
the full estimation, feedback and IK path on realistic, moving inputs.

JSON keys: ``stabilizer_us`` (wall clock; target p99 <= 1000 us) and
``stabilizer_cpu_us`` (the thread's CPU time for the same cycles: the cost of
the computation without the preemptions of a shared machine).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from reactive_stepping.bench import between_ticks
from reactive_stepping.reference import Reference
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.timing import percentiles_us
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import GRAVITY, ImuSample, WrenchSample
from reactive_stepping.wholebody.robot_model import BASE_NQ, load_talos
from reactive_stepping.wholebody.stabilizer import Stabilizer

CONTROL_PERIOD = 5e-3  # [s]
WALK_STEPS = 6  # landings of the benchmark walk (0.2 m steps)
STEP_LENGTH = 0.2  # [m]
WARMUP = 50  # untimed ticks


def walk_references(n_ticks: int) -> list[Reference]:
    """References of a straight walk, one per control tick (a cycle of at most n_ticks)."""
    robot = load_talos()
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_half_sitting)
    com = pin.centerOfMass(robot.model, data, robot.q_half_sitting)
    feet = {s: data.oMf[robot.sole_frame_id[s]].translation.copy() for s in Side}
    stepper = ReactiveStepper(StepperConfig())
    stepper.reset(
        0.0,
        com,
        (feet[Side.LEFT], 0.0),
        (feet[Side.RIGHT], 0.0),
        WalkCommand(WALK_STEPS, STEP_LENGTH),
    )
    refs = []
    for k in range(n_ticks):
        refs.append(stepper.update(k * CONTROL_PERIOD, None))
    return refs


def run(n: int) -> dict[str, dict[str, float]]:
    """Time ``n`` stabilizer cycles [us percentiles]."""
    robot = load_talos()
    stabilizer = Stabilizer(robot)
    refs = walk_references(min(n + WARMUP, round(8.0 / CONTROL_PERIOD)))  # at most 8 s of walk
    joint_q = robot.half_sitting_joints()
    joint_dq = np.zeros(robot.n_joints)
    weight = robot.mass * GRAVITY  # [N]
    samples: list[float] = []
    cpu_samples: list[float] = []
    for k in range(n + WARMUP):
        i = k % len(refs)
        if i == 0:
            stabilizer = Stabilizer(robot)
            joint_q = robot.half_sitting_joints()
        ref = refs[i]
        ref_t = Reference(**{**ref.__dict__, "t": k * CONTROL_PERIOD})
        base_quat = stabilizer.ik.q[3:BASE_NQ]  # x, y, z, w
        loaded = [f.in_contact for f in (ref.left_foot, ref.right_foot)]
        share = weight / max(sum(loaded), 1)
        wrenches = [
            WrenchSample(np.array([0.0, 0.0, share if c else 0.0]), np.zeros(3)) for c in loaded
        ]
        imu = ImuSample(np.array(base_quat))
        start = time.perf_counter()
        cpu_start = time.thread_time()
        out = stabilizer.update(
            k * CONTROL_PERIOD, joint_q, joint_dq, imu, wrenches[0], wrenches[1], ref_t
        )
        cpu = time.thread_time() - cpu_start
        elapsed = time.perf_counter() - start
        between_ticks()
        joint_q = out.q_des
        if k >= WARMUP:
            samples.append(elapsed)
            cpu_samples.append(cpu)
    return {
        "stabilizer_us": percentiles_us(samples),
        "stabilizer_cpu_us": percentiles_us(cpu_samples),
    }
