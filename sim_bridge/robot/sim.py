"""``TalosSim``: the MuJoCo Talos as a hardware backend (plain class, no rclpy).

API (stable; used unchanged by ``sim_bridge.ros.bridge_node`` and the in-process runner)::

    sim = TalosSim(SimConfig(), push=PendulumConfig(...))   # or TalosSim.from_scenario(sc)
    sim.joint_names        # tuple[str, ...], actuated joints in a fixed order (32)
    sim.lower, sim.upper   # (n,) [rad] joint limits, same order
    sim.q_nominal          # (n,) [rad] half-sitting, the posture at reset
    sim.info               # SimInfo: the above + periods, mass, frames (for controllers)
    obs = sim.reset()      # half-sitting, soles on the floor, t = 0 -> Observation
    obs = sim.step(q_des)  # hold q_des (n,) [rad] for one control period -> Observation
    sim.fire_push()        # release the pendulum now (re-aimed at the robot) -> impact time [s]
    sim.log                # RunLog: max tilt, fall, pushes (speed at contact, impulse), frames
    sim.close()

* ``step`` advances ``SimConfig.control_period`` (default 5 ms) as
  ``control_period / timestep`` physics steps (default 1 ms). ``q_des`` must
  have ``len(joint_names)`` finite entries (else
  :class:`~reactive_stepping.errors.InvalidInputError`, nothing applied);
  entries outside the joint limits are clamped and counted in
  ``sim.clamped_commands``. The servos then apply
  ``tau = kp (q_des - q) - kv dq`` per joint group. ``obs.q, obs.dq`` are
  the exact encoder values, ``obs.tau`` the servo torques (no noise, no delay).
* At reset the robot stands in half-sitting with its soles on the floor; an
  idle rig hangs at its release angle beside the robot (drawn in the video).
* :class:`~sim_bridge.robot.observation.Observation` documents frames and signs of
  every sensor (IMU at the base_link origin, sole-frame wrenches = ground
  reaction on the foot). ``obs.events`` lists what happened during the step
  (``release``, ``impact``, ``fall``; ``reset`` after ``reset()``).
* The pendulum (see :mod:`sim_bridge.robot.model`, :mod:`sim_bridge.robot.pendulum`) is
  held at its release angle until ``impact_time - T_swing`` (closed form), then
  swings freely; at release it is aimed at the robot's current pose: bob
  coming from ``azimuth_deg`` (base frame), touching the robot's collision
  surface at ``height`` when the rod is vertical. Its speed at contact and the
  integrated contact force on the robot (impulse) are in ``sim.log.pushes``.
* One swing is one strike: from the first bob/robot contact to separation
  (the first physics step without a bob contact at which the bob no longer
  approaches the robot's COM along its incoming direction, or has passed it: a
  graze of an arm on the way to the chest is not a separation) the contact
  force on the robot, the
  floor's force on the robot and the ground-truth COM and bob velocities at
  both ends are recorded (:class:`PushRecord`); at separation the bob leaves
  the scene (its collisions are switched off, the rig is held and parked
  :data:`PARK_HEIGHT` above the floor), so a robot stepping back into it or
  falling onto it never touches it again. The next release (``fire_push``)
  brings it back. :meth:`TalosSim.configure_push` changes the push of a
  compiled simulation (same bob: no recompilation) for the next ``reset``.
* Fall: trunk (base_link) tilt > ``fall.tilt_deg``, base height <
  ``fall.height_ratio`` × nominal, or any robot geom other than the soles
  touching the floor; the first time is ``obs.fall_time``. The simulation goes
  on after a fall (the caller decides when to stop).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from reactive_stepping.errors import InvalidInputError, ModelError
from reactive_stepping.timing import on_ns_grid
from sim_bridge.robot.config import PendulumConfig, Scenario, SimConfig
from sim_bridge.robot.model import TalosModel, build_talos_model
from sim_bridge.robot.observation import (
    EVENT_FALL,
    EVENT_IMPACT,
    EVENT_RELEASE,
    EVENT_RESET,
    GroundTruth,
    ImuReading,
    Observation,
    SimEvent,
    SimInfo,
    Wrench,
)
from sim_bridge.robot.pendulum import pivot_inertia, quarter_swing_time, release_angle

__all__ = [
    "Frame",
    "GroundTruth",
    "ImuReading",
    "Observation",
    "PushRecord",
    "RunLog",
    "SimEvent",
    "SimInfo",
    "TalosSim",
    "Wrench",
]

LOG = logging.getLogger(__name__)

AIM_DISTANCE = 3.0  # [m] ray start from the robot's vertical axis when aiming the bob
PARK_HEIGHT = 50.0  # [m] the rig's pivot is parked this high after the strike (out of the scene)
ARM_MARGIN = 0.2  # [s] strike bookkeeping starts this long before the predicted impact
GEOMGROUP_COLLISION = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # robot collision geoms only


@dataclass
class PushRecord:
    """One swing of the pendulum: what was asked and what happened."""

    mass: float  # [kg]
    speed_requested: float  # [m/s]
    azimuth_deg: float  # [deg] side the bob came from (base frame at release)
    height: float  # [m] aimed impact height above the floor
    release_time: float  # [s]
    predicted_impact_time: float  # [s]
    robot_mass: float  # [kg] the robot's (the strike's velocity change is impulse / robot_mass)
    contact_time: float | None = None  # [s] first bob/robot contact
    contact_speed: float | None = None  # [m/s] bob speed just before contact
    impulse: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [N*s] on the robot, world
    separation_time: float | None = None  # [s] first physics step without bob contact
    floor_impulse: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [N*s] floor on robot
    com_velocity_before: np.ndarray | None = None  # [m/s] true robot COM velocity at contact
    com_velocity_after: np.ndarray | None = None  # [m/s] ... at separation
    bob_velocity_before: np.ndarray | None = None  # [m/s] bob centre velocity at contact
    bob_velocity_after: np.ndarray | None = None  # [m/s] ... at separation

    @property
    def impulse_norm(self) -> float:
        """|integrated contact force| [N*s]."""
        return float(np.linalg.norm(self.impulse))

    @property
    def push_velocity_change(self) -> np.ndarray:
        """(3,) [m/s] the strike's own velocity change: the bob's impulse / the robot's mass.

        The measure of how hard the push was: a property of the strike alone. The true
        COM velocity change (:attr:`com_velocity_change`) also holds the floor's impulse
        over the strike, which is the controller's answer to it and differs by arm."""
        return np.asarray(self.impulse / self.robot_mass)

    @property
    def com_velocity_change(self) -> np.ndarray | None:
        """(3,) [m/s] true COM velocity change over the strike (None: no separation yet)."""
        if self.com_velocity_before is None or self.com_velocity_after is None:
            return None
        return np.asarray(self.com_velocity_after - self.com_velocity_before)

    @property
    def strike_duration(self) -> float | None:
        """[s] first contact to separation."""
        if self.contact_time is None or self.separation_time is None:
            return None
        return self.separation_time - self.contact_time


@dataclass(frozen=True)
class Frame:
    """State needed to redraw the scene (for --video after the run)."""

    t: float  # [s]
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray


@dataclass
class RunLog:
    """What a run produced, for the summary (see :mod:`sim_bridge.summary`)."""

    sim_time: float = 0.0  # [s]
    max_tilt_deg: float = 0.0  # [deg]
    fall_time: float | None = None  # [s]
    fall_reason: str | None = None
    pushes: list[PushRecord] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    control_steps: int = 0


class TalosSim:
    """Talos in MuJoCo with its sensors and the disturbance pendulum (see module docstring)."""

    def __init__(self, cfg: SimConfig | None = None, push: PendulumConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else SimConfig()
        self._push_cfg = push if push is not None else PendulumConfig(enabled=False)
        self.talos: TalosModel = build_talos_model(self.cfg, self._push_cfg)
        self.model: mujoco.MjModel = self.talos.model
        self.data = mujoco.MjData(self.model)
        self._substeps = self.cfg.substeps
        self._g = float(-self.model.opt.gravity[2])  # [m/s^2]
        self._inertia = 0.0  # [kg*m^2]
        self._theta0 = 0.0  # [rad]
        self._t_swing = 0.0  # [s]
        self.configure_push(self._push_cfg)
        self.clamped_commands = 0
        self.log = RunLog()
        self._events: list[SimEvent] = []
        self._held = True
        self._release_at: float | None = None
        self._active_push: PushRecord | None = None
        self._fallen = False
        self._next_frame_t = 0.0
        n = len(self.talos.joint_names)
        self._sole_geom_mask = np.zeros(self.model.ngeom, dtype=bool)
        self._sole_geom_mask[list(self.talos.sole_geoms)] = True
        self._pendulum_body = int(self.model.geom_bodyid[self.talos.bob_geom])
        bob = self.talos.bob_geom
        self._bob_collision = (
            int(self.model.geom_contype[bob]),
            int(self.model.geom_conaffinity[bob]),
        )
        self._vel6 = np.zeros(6)
        self._pre_com_vel = np.zeros(3)  # [m/s] state at the start of the current physics step
        self._pre_bob_vel = np.zeros(3)  # [m/s]
        self._armed_from: float | None = None  # [s] strike bookkeeping from this time
        self._force6 = np.zeros(6)
        self._not_sole_robot_geom = self.talos.robot_geom_mask & ~self._sole_geom_mask
        self._cos_fall_tilt = math.cos(math.radians(self.cfg.fall.tilt_deg))
        self._fall_height = self.cfg.fall.height_ratio * self.talos.nominal_base_height  # [m]
        self._min_cos_tilt = 1.0
        self.info = SimInfo(
            joint_names=self.talos.joint_names,
            lower=self.talos.lower.copy(),
            upper=self.talos.upper.copy(),
            q_nominal=self.talos.q_half_sitting.copy(),
            control_period=self.cfg.control_period,
            timestep=self.cfg.timestep,
            robot_mass=self.talos.robot_mass,
            nominal_base_height=self.talos.nominal_base_height,
            urdf=str(self.talos.urdf),
        )
        assert n == self.model.nu

    # ------------------------------------------------------------------ construction
    def same_bob(self, push: PendulumConfig | None) -> bool:
        """True if ``push`` has the compiled bob (mass, radius, rod length): no recompilation."""
        p = push if push is not None else PendulumConfig(enabled=False)
        c = self._push_cfg
        return (p.mass, p.bob_radius, p.rod_length) == (c.mass, c.bob_radius, c.rod_length)

    def configure_push(self, push: PendulumConfig | None) -> None:
        """Use ``push`` (speed, azimuth, height, impact time) from the next :meth:`reset`.

        Raises:
            InvalidInputError: the bob differs from the compiled one (build a new
                ``TalosSim``), or the impact is earlier than the swing from release.
        """
        p = push if push is not None else PendulumConfig(enabled=False)
        if hasattr(self, "talos") and not self.same_bob(p) and p is not self._push_cfg:
            raise InvalidInputError(
                "push",
                (p.mass, p.bob_radius, p.rod_length),
                "another bob (mass, radius, rod length) needs a new TalosSim",
            )
        inertia = pivot_inertia(p.mass, p.rod_length, p.bob_radius)
        theta0 = release_angle(p.speed, p.mass, p.rod_length, inertia, self._g)
        t_swing = quarter_swing_time(theta0, p.mass, p.rod_length, inertia, self._g)
        if p.enabled and p.impact_time < t_swing:
            raise InvalidInputError(
                "push.impact_time",
                p.impact_time,
                f"earlier than the swing time {t_swing:.3f} s from release to impact",
            )
        self._push_cfg = p
        self._inertia, self._theta0, self._t_swing = inertia, theta0, t_swing

    @classmethod
    def from_scenario(cls, scenario: Scenario, base: SimConfig | None = None) -> TalosSim:
        """A simulation with the scenario's physics overrides and pendulum."""
        return cls(scenario.sim_config(base), push=scenario.push)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Actuated joints, the order of every joint vector."""
        return self.talos.joint_names

    @property
    def lower(self) -> np.ndarray:
        """(n,) [rad] lower joint limits."""
        return self.info.lower

    @property
    def upper(self) -> np.ndarray:
        """(n,) [rad] upper joint limits."""
        return self.info.upper

    @property
    def q_nominal(self) -> np.ndarray:
        """(n,) [rad] half-sitting."""
        return self.info.q_nominal

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def swing_time(self) -> float:
        """[s] from release to impact (closed form)."""
        return self._t_swing

    @property
    def release_angle(self) -> float:
        """[rad] from the vertical."""
        return self._theta0

    # ------------------------------------------------------------------ hardware API
    def reset(self) -> Observation:
        """Half-sitting on the floor at t = 0, servos at the posture, pendulum held."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.talos.init_qpos
        self.data.ctrl[:] = self.talos.q_half_sitting
        self.log = RunLog()
        self.clamped_commands = 0
        self._events = [SimEvent(0.0, EVENT_RESET)]
        self._fallen = False
        self._min_cos_tilt = 1.0
        self._next_frame_t = 0.0
        self._held = True
        self._active_push = None
        self._armed_from = None
        self._set_bob_collision(True)
        p = self._push_cfg
        self._release_at = p.impact_time - self._t_swing if p.enabled else None
        mujoco.mj_forward(self.model, self.data)
        self._aim(p.azimuth_deg, p.height)
        mujoco.mj_forward(self.model, self.data)
        self._record_frame(force=True)
        return self._observe()

    def step(self, command: np.ndarray) -> Observation:
        """Hold ``command`` (desired joint positions [rad]) for one control period."""
        q_des = self._validate(command)
        self.data.ctrl[:] = q_des
        for _ in range(self._substeps):
            self._physics_step()
        # mj_step leaves sensors and contacts at the state before its last
        # integration: recompute them for the state we report.
        mujoco.mj_forward(self.model, self.data)
        self.log.control_steps += 1
        self.log.sim_time = self.t
        self._record_frame()
        return self._observe()

    def fire_push(self) -> float:
        """Release the pendulum at the next physics step; returns the predicted impact time [s].

        The bob is re-aimed at the robot's current pose; raises
        :class:`~reactive_stepping.errors.ModelError` (nothing fired) when the aim
        at the configured height misses the robot (e.g. it is lying on the floor).
        """
        self._aim(self._push_cfg.azimuth_deg, self._push_cfg.height)
        self._held = True
        self._release_at = self.t
        return self.t + self._t_swing

    def close(self) -> None:
        """Drop the recorded frames (MuJoCo's buffers go with the object)."""
        self.log.frames.clear()

    # ------------------------------------------------------------------ internals
    def _validate(self, command: np.ndarray) -> np.ndarray:
        n = len(self.talos.joint_names)
        try:
            q = np.asarray(command, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("command", command, f"not a vector of {n} numbers") from exc
        if q.shape != (n,):
            raise InvalidInputError("command", q.shape, f"expected {n} joint positions")
        if not np.all(np.isfinite(q)):
            bad = [self.talos.joint_names[i] for i in np.flatnonzero(~np.isfinite(q))]
            raise InvalidInputError("command", bad, "non-finite joint positions")
        clipped = np.clip(q, self.talos.lower, self.talos.upper)
        n_clamped = int(np.count_nonzero(clipped != q))
        if n_clamped:
            self.clamped_commands += n_clamped
        return clipped

    def _aim(self, azimuth_deg: float, height: float) -> None:
        """Place the pivot so the hanging bob touches the robot at (azimuth, height)."""
        d, m, tm = self.data, self.model, self.talos
        base_pos = d.xpos[tm.base_body]
        R = d.xmat[tm.base_body].reshape(3, 3)
        yaw = math.atan2(R[1, 0], R[0, 0])
        psi = yaw + math.radians(azimuth_deg)
        u = np.array([math.cos(psi), math.sin(psi), 0.0])  # robot -> bob, horizontal
        start = np.array([base_pos[0], base_pos[1], height]) + AIM_DISTANCE * u
        geomid = np.zeros(1, dtype=np.int32)
        dist = mujoco.mj_ray(m, d, start, -u, GEOMGROUP_COLLISION, 0, self._pendulum_body, geomid)
        if dist < 0.0 or not tm.robot_geom_mask[int(geomid[0])]:
            raise ModelError(
                f"pendulum aim at height {height} m, azimuth {azimuth_deg} deg misses the robot",
                height=height,
                azimuth_deg=azimuth_deg,
            )
        hit = start - dist * u
        r = self._push_cfg.bob_radius
        bob_centre = hit + r * u
        pivot = bob_centre + np.array([0.0, 0.0, self._push_cfg.rod_length])
        mocap = tm.pivot_mocap
        d.mocap_pos[mocap] = pivot
        d.mocap_quat[mocap] = (math.cos(psi / 2.0), 0.0, 0.0, math.sin(psi / 2.0))
        d.qpos[tm.hinge_qpos] = -self._theta0
        d.qvel[tm.hinge_dof] = 0.0

    def _release(self) -> None:
        p = self._push_cfg
        mujoco.mj_kinematics(self.model, self.data)
        try:
            self._aim(p.azimuth_deg, p.height)
        except ModelError as exc:  # e.g. fallen before a scheduled release: keep the last aim
            LOG.warning("pendulum released from its previous place: %s", exc)
        self._held = False
        self._release_at = None
        self._set_bob_collision(True)
        t = self.t
        self._armed_from = t + self._t_swing - ARM_MARGIN
        rec = PushRecord(
            mass=p.mass,
            speed_requested=p.speed,
            azimuth_deg=p.azimuth_deg,
            height=p.height,
            release_time=t,
            predicted_impact_time=t + self._t_swing,
            robot_mass=self.talos.robot_mass,
        )
        self.log.pushes.append(rec)
        self._active_push = rec
        self._events.append(
            SimEvent(t, EVENT_RELEASE, {"predicted_impact_time": rec.predicted_impact_time})
        )

    def _physics_step(self) -> None:
        d, tm = self.data, self.talos
        if self._release_at is not None and d.time >= self._release_at - 0.5 * self.cfg.timestep:
            self._release()
        if self._held:
            d.qpos[tm.hinge_qpos] = -self._theta0
            d.qvel[tm.hinge_dof] = 0.0
        t_before = float(d.time)
        bob_speed = abs(float(d.qvel[tm.hinge_dof])) * self._push_cfg.rod_length
        if self._armed_from is not None and t_before >= self._armed_from:
            self._sample_strike_state()
        mujoco.mj_step(self.model, d)
        self._after_step(t_before, bob_speed)

    def _sample_strike_state(self) -> None:
        """True COM and bob velocities of the state at the start of this physics step.

        ``mj_forward`` reads the state and writes only derived quantities, so the
        ``mj_step`` that follows is unchanged; it runs only around the strike.
        """
        m, d, tm = self.model, self.data, self.talos
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        self._pre_com_vel[:] = d.subtree_linvel[tm.base_body]
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, tm.bob_geom, self._vel6, 0)
        self._pre_bob_vel[:] = self._vel6[3:]

    def _set_bob_collision(self, on: bool) -> None:
        bob = self.talos.bob_geom
        contype, conaffinity = self._bob_collision if on else (0, 0)
        self.model.geom_contype[bob] = contype
        self.model.geom_conaffinity[bob] = conaffinity

    def _separating(self) -> bool:
        """No bob contact at the start of this step: is the bob leaving (not just a gap)?

        It is when, along the bob's incoming horizontal direction, it no longer
        approaches the robot's COM (relative velocity <= 0) or has passed it; a bob
        that grazed an arm and still flies at the chest is not separated yet.
        """
        rec = self._active_push
        assert rec is not None
        if rec.bob_velocity_before is None:  # contact before the strike window: not sampled
            return True
        incoming = rec.bob_velocity_before[:2]
        norm = float(np.hypot(incoming[0], incoming[1]))
        if norm <= 0.0:
            return True
        u = incoming / norm
        d, tm = self.data, self.talos
        approach = float((self._pre_bob_vel[:2] - self._pre_com_vel[:2]) @ u)  # [m/s]
        ahead = float((d.geom_xpos[tm.bob_geom][:2] - d.subtree_com[tm.base_body][:2]) @ u)  # [m]
        return approach <= 0.0 or ahead > 0.0

    def _end_strike(self, t: float) -> None:
        """Separation at ``t`` [s]: record the state, the bob leaves the scene."""
        rec = self._active_push
        assert rec is not None
        rec.separation_time = t
        rec.com_velocity_after = self._pre_com_vel.copy()
        rec.bob_velocity_after = self._pre_bob_vel.copy()
        self._active_push = None
        self._armed_from = None
        self._set_bob_collision(False)
        self._held = True
        self.data.mocap_pos[self.talos.pivot_mocap][2] = PARK_HEIGHT

    def _after_step(self, t_before: float, bob_speed: float) -> None:
        """Tilt, fall criteria and the bob's blow, after each physics step (hot path)."""
        d, tm = self.data, self.talos
        qpos = d.qpos
        qx, qy = float(qpos[4]), float(qpos[5])
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # z_body . z_world
        if cos_tilt < self._min_cos_tilt:
            self._min_cos_tilt = cos_tilt
            self.log.max_tilt_deg = math.degrees(math.acos(max(-1.0, cos_tilt)))
        reason: str | None = None
        if not self._fallen:
            if cos_tilt < self._cos_fall_tilt:
                reason = f"tilt {math.degrees(math.acos(max(-1.0, cos_tilt))):.1f} deg"
            elif qpos[2] < self._fall_height:
                reason = f"base height {qpos[2]:.3f} m"
        ncon = d.ncon
        if ncon and ((reason is None and not self._fallen) or self._active_push is not None):
            geom = d.contact.geom[:ncon]
            if reason is None and not self._fallen:
                floor_rows = np.flatnonzero(geom[:, 0] == tm.floor_geom)
                other = geom[floor_rows, 1]
                floor_rows2 = np.flatnonzero(geom[:, 1] == tm.floor_geom)
                other = np.concatenate((other, geom[floor_rows2, 0]))
                bad = other[self._not_sole_robot_geom[other]]
                if bad.size:
                    g = int(bad[0])
                    name = self.model.geom(g).name
                    body = self.model.body(int(self.model.geom_bodyid[g])).name
                    reason = f"{name or body} touches the floor"
            if self._active_push is not None:
                with_bob = np.flatnonzero((geom[:, 0] == tm.bob_geom) | (geom[:, 1] == tm.bob_geom))
                if with_bob.size:
                    self._accumulate_push(with_bob, t_before, bob_speed)
                elif self._active_push.contact_time is not None and self._separating():
                    self._end_strike(t_before)
        elif (
            self._active_push is not None
            and self._active_push.contact_time is not None
            and self._separating()
        ):
            self._end_strike(t_before)
        if reason is not None:
            self._fallen = True
            self.log.fall_time = t_before + self.cfg.timestep
            self.log.fall_reason = reason
            self._events.append(SimEvent(self.log.fall_time, EVENT_FALL, {"reason": reason}))
            LOG.info("fall at t = %.3f s: %s", self.log.fall_time, reason)

    def _accumulate_push(self, contact_ids: np.ndarray, t_before: float, bob_speed: float) -> None:
        rec = self._active_push
        assert rec is not None
        d, tm = self.data, self.talos
        if rec.contact_time is None:
            rec.contact_time = t_before
            rec.contact_speed = bob_speed
            if self._armed_from is not None and t_before >= self._armed_from:
                rec.com_velocity_before = self._pre_com_vel.copy()
                rec.bob_velocity_before = self._pre_bob_vel.copy()
            else:  # contact more than ARM_MARGIN before the predicted impact: not sampled
                LOG.warning("bob contact at %.3f s before the strike window", t_before)
            self._events.append(
                SimEvent(t_before, EVENT_IMPACT, {"speed": bob_speed, "mass": rec.mass})
            )
        for i in contact_ids:
            mujoco.mj_contactForce(self.model, d, int(i), self._force6)
            frame = d.contact.frame[i].reshape(3, 3)
            f_on_geom2 = frame.T @ self._force6[:3]  # world; geom1 pushes geom2 along +normal
            f_on_robot = f_on_geom2 if d.contact.geom2[i] != tm.bob_geom else -f_on_geom2
            rec.impulse += f_on_robot * self.cfg.timestep
        rec.floor_impulse += self._floor_force_on_robot() * self.cfg.timestep

    def _floor_force_on_robot(self) -> np.ndarray:
        """(3,) [N] total force of the floor on the robot (every floor contact), world."""
        d, tm = self.data, self.talos
        total = np.zeros(3)
        geom = d.contact.geom[: d.ncon]
        for i in np.flatnonzero((geom[:, 0] == tm.floor_geom) | (geom[:, 1] == tm.floor_geom)):
            mujoco.mj_contactForce(self.model, d, int(i), self._force6)
            f_on_geom2 = d.contact.frame[i].reshape(3, 3).T @ self._force6[:3]
            total += f_on_geom2 if d.contact.geom1[i] == tm.floor_geom else -f_on_geom2
        return total

    def _record_frame(self, force: bool = False) -> None:
        if not self.cfg.record_frames:
            return
        if not force and self.t + 1e-9 < self._next_frame_t:
            return
        d = self.data
        self.log.frames.append(
            Frame(self.t, d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy())
        )
        self._next_frame_t = self.t + 1.0 / self.cfg.video.fps

    def _floor_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Total floor contact force on each sole [N], world frame."""
        d, tm = self.data, self.talos
        forces = (np.zeros(3), np.zeros(3))
        ncon = d.ncon
        if not ncon:
            return forces
        geom = d.contact.geom[:ncon]
        frames = d.contact.frame[:ncon]
        floor_first = geom[:, 0] == tm.floor_geom
        floor_second = geom[:, 1] == tm.floor_geom
        for side, sole in enumerate(tm.sole_geoms):
            # geom1 pushes geom2 along +normal: sign +1 when the sole is geom2.
            for rows, sign in (
                (np.flatnonzero(floor_first & (geom[:, 1] == sole)), 1.0),
                (np.flatnonzero(floor_second & (geom[:, 0] == sole)), -1.0),
            ):
                for i in rows:
                    mujoco.mj_contactForce(self.model, d, int(i), self._force6)
                    forces[side][:] += sign * (frames[i].reshape(3, 3).T @ self._force6[:3])
        return forces

    def _observe(self) -> Observation:
        d, tm = self.data, self.talos
        s = d.sensordata
        wrenches = []
        for side in range(2):
            fa, ta = tm.sole_force_adr[side], tm.sole_torque_adr[side]
            # MuJoCo reports the force of the parent (ankle) on the sole body;
            # the ground reaction transmitted to the robot is its opposite.
            wrenches.append(Wrench(force=-s[fa : fa + 3].copy(), torque=-s[ta : ta + 3].copy()))
        left_f, right_f = self._floor_forces()
        thr = self.cfg.contact_threshold
        R = d.xmat[tm.base_body].reshape(3, 3)
        com = d.subtree_com[tm.base_body].copy()
        com_vel = self._com_velocity()
        gt = GroundTruth(
            base_pos=d.qpos[0:3].copy(),
            base_quat=d.qpos[3:7].copy(),
            base_lin_vel=d.qvel[0:3].copy(),
            base_ang_vel=R @ d.qvel[3:6],
            com=com,
            com_vel=com_vel,
            left_sole_force=left_f,
            right_sole_force=right_f,
            left_contact=bool(left_f[2] > thr),
            right_contact=bool(right_f[2] > thr),
            bob_pos=d.geom_xpos[tm.bob_geom].copy(),
        )
        qa = tm.imu_quat_adr
        imu = ImuReading(
            quat=s[qa : qa + 4].copy(),
            gyro=s[tm.imu_gyro_adr : tm.imu_gyro_adr + 3].copy(),
            acc=s[tm.imu_acc_adr : tm.imu_acc_adr + 3].copy(),
        )
        events = tuple(self._events)
        self._events = []
        return Observation(
            t=on_ns_grid(self.t),  # the stamp's time, as the ROS transport sees it
            q=d.qpos[tm.qpos_adr].copy(),
            dq=d.qvel[tm.dof_adr].copy(),
            tau=d.actuator_force.copy(),
            imu=imu,
            left_wrench=wrenches[0],
            right_wrench=wrenches[1],
            ground_truth=gt,
            fallen=self._fallen,
            fall_time=self.log.fall_time,
            events=events,
        )

    def _com_velocity(self) -> np.ndarray:
        """Robot COM velocity [m/s], world: mass-weighted body COM velocities."""
        d, m, tm = self.data, self.model, self.talos
        # cvel is (angular, linear) at the subtree COM of the tree root; use mj_subtreeVel.
        mujoco.mj_subtreeVel(m, d)
        return d.subtree_linvel[tm.base_body].copy()
