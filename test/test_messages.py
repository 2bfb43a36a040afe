"""Round trips of reactive_stepping.ros.messages with real, wire-serialized message objects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.reference import FootReference, Footstep, Reference, TrunkError
from reactive_stepping.ros import messages as rmsg
from reactive_stepping.types import Side, Support

YAW_TOL = 1e-15  # [rad] a yaw through a quaternion comes back to within a few ulp


def _wire(msg, cls):  # type: ignore[no-untyped-def]
    """The message after CDR serialization, as a subscriber receives it."""
    return deserialize_message(serialize_message(msg), cls)


def _random_reference(rng: np.random.Generator, support: Support, n_steps: int) -> Reference:
    def foot(in_contact: bool) -> FootReference:
        return FootReference(
            position=rng.normal(size=3),
            yaw=float(rng.uniform(-math.pi, math.pi)),
            velocity=rng.normal(size=3),
            yaw_rate=float(rng.normal()),
            acceleration=rng.normal(size=3),
            in_contact=in_contact,
        )

    steps = [
        Footstep(
            index=3 + k,
            side=Side.LEFT if k % 2 == 0 else Side.RIGHT,
            t_land=float(10.0 + 0.8 * k + rng.uniform()),
            position=tuple(float(v) for v in rng.normal(size=3)),  # type: ignore[arg-type]
            yaw=float(rng.uniform(-math.pi, math.pi)),
        )
        for k in range(n_steps)
    ]
    return Reference(
        t=float(rng.uniform(0.0, 1e4)),
        com_position=rng.normal(size=3),
        com_velocity=rng.normal(size=3),
        com_acceleration=rng.normal(size=3),
        zmp=rng.normal(size=3),
        zmp_velocity=rng.normal(size=3),
        left_foot=foot(support is not Support.RIGHT),
        right_foot=foot(support is not Support.LEFT),
        support=support,
        phase_elapsed=float(rng.uniform(0.0, 0.7)),
        phase_duration=float(rng.uniform(0.7, 1.0)),
        footsteps=steps,
    )


def _assert_feet_equal(a: FootReference, b: FootReference) -> None:
    assert np.array_equal(a.position, b.position)
    assert np.array_equal(a.velocity, b.velocity)
    assert np.array_equal(a.acceleration, b.acceleration)
    assert a.yaw_rate == b.yaw_rate
    assert abs(a.yaw - b.yaw) <= YAW_TOL
    assert a.in_contact == b.in_contact


def _assert_references_equal(a: Reference, b: Reference) -> None:
    assert a.t == b.t
    for name in ("com_position", "com_velocity", "com_acceleration", "zmp", "zmp_velocity"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    _assert_feet_equal(a.left_foot, b.left_foot)
    _assert_feet_equal(a.right_foot, b.right_foot)
    assert a.support is b.support
    assert a.phase_elapsed == b.phase_elapsed
    assert a.phase_duration == b.phase_duration
    assert len(a.footsteps) == len(b.footsteps)
    for s, r in zip(a.footsteps, b.footsteps, strict=True):
        assert (s.index, s.side, s.t_land, s.position) == (r.index, r.side, r.t_land, r.position)
        assert abs(s.yaw - r.yaw) <= YAW_TOL


@pytest.mark.parametrize("support", list(Support))
@pytest.mark.parametrize("n_steps", [0, 1, 3])
def test_reference_round_trip_is_exact(support: Support, n_steps: int) -> None:
    rng = np.random.default_rng(7 + n_steps)
    for _ in range(20):
        ref = _random_reference(rng, support, n_steps)
        msg = _wire(rmsg.reference_to_msg(ref), MultiDOFJointTrajectory)
        assert msg.header.frame_id == "world"
        assert len(msg.points) == 1
        assert list(msg.joint_names[:5]) == ["com", "zmp", "left_foot", "right_foot", "contact"]
        assert list(msg.joint_names[5:]) == [f"footstep_{k}" for k in range(n_steps)]
        # The stamp is the reference time at 1 ns.
        assert abs(rmsg.seconds_from_time(msg.header.stamp) - ref.t) < 1e-9 + 1e-12 * ref.t
        _assert_references_equal(rmsg.reference_from_msg(msg), ref)


def test_reused_encoder_matches_a_fresh_message() -> None:
    """ReferenceEncoder overwrites every field it owns, also when the footstep count changes."""
    rng = np.random.default_rng(11)
    encoder = rmsg.ReferenceEncoder()
    for support, n_steps in [(Support.LEFT, 3), (Support.DOUBLE, 3), (Support.RIGHT, 1),
                             (Support.DOUBLE, 0), (Support.LEFT, 2)]:
        ref = _random_reference(rng, support, n_steps)
        reused = _wire(encoder.encode(ref), MultiDOFJointTrajectory)
        assert reused == rmsg.reference_to_msg(ref)  # field by field (CDR padding differs)
        _assert_references_equal(rmsg.reference_from_msg(reused), ref)


def test_reference_contact_entry_layout() -> None:
    ref = Reference(t=2.0, support=Support.LEFT, phase_elapsed=0.2, phase_duration=0.8)
    ref.right_foot.in_contact = False
    msg = rmsg.reference_to_msg(ref)
    i = list(msg.joint_names).index("contact")
    tr = msg.points[0].transforms[i].translation
    assert (tr.x, tr.y, tr.z) == (1.0, 0.0, 0.25)  # left in contact, right swinging, 25 % done
    lin = msg.points[0].velocities[i].linear
    assert (lin.x, lin.y, lin.z) == (0.2, 0.8, 1.0)


def test_reference_entries_are_looked_up_by_name() -> None:
    ref = _random_reference(np.random.default_rng(1), Support.RIGHT, 2)
    msg = rmsg.reference_to_msg(ref)
    order = [4, 6, 0, 3, 5, 1, 2]  # shuffle all entries consistently
    pt = msg.points[0]
    msg.joint_names = [msg.joint_names[i] for i in order]
    pt.transforms = [pt.transforms[i] for i in order]
    pt.velocities = [pt.velocities[i] for i in order]
    pt.accelerations = [pt.accelerations[i] for i in order]
    _assert_references_equal(rmsg.reference_from_msg(msg), ref)


def test_malformed_reference_raises_naming_the_problem() -> None:
    msg = rmsg.reference_to_msg(Reference())
    msg.header.frame_id = "map"
    with pytest.raises(InvalidInputError, match="frame_id"):
        rmsg.reference_from_msg(msg)
    msg = rmsg.reference_to_msg(Reference())
    msg.joint_names = ["com", "zmp", "left_foot", "right_foot", "phase"]
    with pytest.raises(InvalidInputError, match="contact"):
        rmsg.reference_from_msg(msg)
    msg = rmsg.reference_to_msg(Reference())
    msg.points[0].velocities = msg.points[0].velocities[:-1]
    with pytest.raises(InvalidInputError, match="same length"):
        rmsg.reference_from_msg(msg)


def test_non_finite_reference_is_detected_after_decoding() -> None:
    ref = _random_reference(np.random.default_rng(2), Support.DOUBLE, 2)
    assert rmsg.is_finite_reference(ref)
    ref.com_velocity[1] = math.nan
    decoded = rmsg.reference_from_msg(_wire(rmsg.reference_to_msg(ref), MultiDOFJointTrajectory))
    assert math.isnan(decoded.com_velocity[1])
    assert not decoded.is_finite()
    assert not rmsg.is_finite_reference(decoded)

    ref = _random_reference(np.random.default_rng(3), Support.DOUBLE, 2)
    step = ref.footsteps[1]
    ref.footsteps[1] = Footstep(step.index, step.side, step.t_land, (1.0, math.inf, 0.0), step.yaw)
    assert ref.is_finite()  # Reference.is_finite does not look at the footsteps ...
    assert not rmsg.is_finite_reference(ref)  # ... this does


def test_trunk_error_round_trip_and_layout() -> None:
    err = TrunkError(position=np.array([-0.03, 0.01, 0.002]), velocity=np.array([-0.4, 0.2, 0.0]),
                     stamp=12.345678901)
    msg = _wire(rmsg.trunk_error_to_odometry(err), Odometry)
    assert msg.header.frame_id == "world"
    assert (msg.pose.pose.position.x, msg.twist.twist.linear.x) == (-0.03, -0.4)
    back = rmsg.trunk_error_from_odometry(msg)
    assert np.array_equal(back.position, err.position)
    assert np.array_equal(back.velocity, err.velocity)
    assert abs(back.stamp - err.stamp) <= 0.5e-9 + 1e-15 * err.stamp
    assert back.is_finite()

    msg.twist.twist.linear.y = math.nan
    assert not rmsg.trunk_error_from_odometry(msg).is_finite()
    msg.header.frame_id = "odom"
    with pytest.raises(InvalidInputError, match="frame_id"):
        rmsg.trunk_error_from_odometry(msg)


def test_time_conversion_carries_and_rounds() -> None:
    t = rmsg.time_from_seconds(0.9999999999)
    assert (t.sec, t.nanosec) == (1, 0)
    t = rmsg.time_from_seconds(3.0000000015)
    assert (t.sec, t.nanosec) == (3, 2)
    with pytest.raises(InvalidInputError):
        rmsg.time_from_seconds(math.nan)


def test_footstep_path_round_trip() -> None:
    steps = [
        Footstep(index=4 + k, side=[Side.RIGHT, Side.LEFT][k % 2], t_land=1.5 + 0.8 * k,
                 position=(0.2 * k, [-0.085, 0.085][k % 2], 0.0), yaw=0.1 * k)
        for k in range(3)
    ]
    path = _wire(rmsg.path_from_footsteps(steps, t=1.0), Path)
    assert path.header.frame_id == "world"
    assert len(path.poses) == 3
    back = rmsg.footsteps_from_path(path, first_side=Side.RIGHT, first_index=4)
    for s, b in zip(steps, back, strict=True):
        assert (s.index, s.side, s.position) == (b.index, b.side, b.position)
        assert abs(s.t_land - b.t_land) < 1e-9
        assert abs(s.yaw - b.yaw) <= YAW_TOL


def test_yaw_quaternion_is_a_rotation_about_z() -> None:
    for yaw in np.linspace(-math.pi + 1e-9, math.pi, 17):
        q = rmsg.quaternion_from_yaw(float(yaw))
        assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-15
        assert abs(rmsg.yaw_from_quaternion(q) - yaw) <= 2 * YAW_TOL


def test_markers_show_footsteps_as_foot_sized_boxes() -> None:
    ref = _random_reference(np.random.default_rng(4), Support.LEFT, 3)
    arr = _wire(rmsg.markers_from_reference(ref, foot_length=0.21, foot_width=0.13), MarkerArray)
    assert arr.markers[0].action == Marker.DELETEALL
    boxes = [m for m in arr.markers if m.ns == "footsteps"]
    assert len(boxes) == 3
    for m, step in zip(boxes, ref.footsteps, strict=True):
        assert m.type == Marker.CUBE
        assert (m.scale.x, m.scale.y) == (0.21, 0.13)
        assert (m.pose.position.x, m.pose.position.y) == step.position[:2]
        assert abs(rmsg.yaw_from_quaternion(m.pose.orientation) - step.yaw) <= YAW_TOL
    (zmp,) = [m for m in arr.markers if m.ns == "zmp"]
    (com,) = [m for m in arr.markers if m.ns == "com"]
    assert np.array_equal(rmsg.array3(zmp.pose.position), ref.zmp)
    assert np.array_equal(rmsg.array3(com.pose.position), ref.com_position)
    assert all(m.header.frame_id == "world" for m in arr.markers)


def test_diagnostics_from_dict() -> None:
    values = {"cycle_time_p99_us": 123.456789, "qp_fallbacks": 2, "qp_status": "solved", "ok": True}
    arr = _wire(rmsg.diagnostic_array(5.0, "planner_node: planner", values, level="warn",
                                      message="2 fallbacks"), DiagnosticArray)
    assert arr.status[0].level == DiagnosticStatus.WARN
    got = rmsg.diagnostic_values(arr, "planner_node: planner")
    assert got == {"cycle_time_p99_us": "123.457", "qp_fallbacks": "2", "qp_status": "solved",
                   "ok": "true"}
    assert rmsg.diagnostic_values(arr, "other") is None
    with pytest.raises(InvalidInputError, match="level"):
        rmsg.diagnostic_array(0.0, "x", {}, level="fatal")
