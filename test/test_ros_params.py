"""ROS parameters declared from config dataclasses: descriptors and refused updates."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

pytest.importorskip("rclpy")
from rclpy.parameter import Parameter
from ros_helpers import RosProbe

from reactive_stepping.params import param
from reactive_stepping.ros.parameters import ConfigParameters


@dataclass(frozen=True)
class _Limits:
    forward: float = param(0.3, unit="m", description="reach forward", low=0.0, high=1.0)


@dataclass(frozen=True)
class _Cfg:
    rate: float = param(200.0, unit="Hz", description="control rate", low=1.0, high=2000.0,
                        dynamic=False)
    threshold: float = param(0.02, unit="m", description="dead zone", low=0.0, high=0.5)
    limits: _Limits = field(default_factory=_Limits)


def test_declared_with_ranges_and_updates_validated(ros_env: dict[str, str]) -> None:
    probe = RosProbe("params_test", domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        node = probe.node
        seen: list[_Cfg] = []
        bound = ConfigParameters(node, _Cfg(), on_change=seen.append)
        desc = node.describe_parameter("limits.forward")
        assert desc.floating_point_range[0].from_value == 0.0
        assert desc.floating_point_range[0].to_value == 1.0
        assert "[m]" in desc.description
        assert node.describe_parameter("rate").read_only

        ok = node.set_parameters([Parameter("threshold", value=0.05)])[0]
        assert ok.successful and bound.config.threshold == 0.05 and seen[-1].threshold == 0.05

        # Out of range: refused by the descriptor range or by our validation, with a reason.
        bad = node.set_parameters([Parameter("limits.forward", value=2.0)])[0]
        assert not bad.successful and bad.reason
        assert bound.config.limits.forward == 0.3
    finally:
        probe.close()


def test_refusals_name_the_parameter_over_the_service(ros_env: dict[str, str]) -> None:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically

    from reactive_stepping.ros.parameters import NamedParametersNode

    probe = RosProbe("params_client", domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = NamedParametersNode("named_params", context=probe.context)
    try:
        ConfigParameters(node, _Cfg())
        probe.executor.add_node(node)
        set_one = probe.node.create_client(SetParameters, "/named_params/set_parameters")
        set_all = probe.node.create_client(
            SetParametersAtomically, "/named_params/set_parameters_atomically"
        )

        def call(client, parameters):  # type: ignore[no-untyped-def]
            probe.spin_until(client.service_is_ready, 15.0, client.srv_name)
            future = client.call_async(client.srv_type.Request(parameters=parameters))
            probe.spin_until(future.done, 10.0, f"answer of {client.srv_name}")
            return future.result()

        text = ParameterMsg(
            name="limits.forward",
            value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="far"),
        )
        undeclared = ParameterMsg(
            name="limits.sideways",
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.1),
        )
        for result in (
            call(set_one, [text]).results[0],
            call(set_all, [text]).result,
        ):
            assert not result.successful
            assert "limits.forward" in result.reason and "double" in result.reason, result.reason
        for result in (
            call(set_one, [undeclared]).results[0],
            call(set_all, [undeclared]).result,
        ):
            assert not result.successful
            assert "limits.sideways" in result.reason and "undeclared" in result.reason, (
                result.reason
            )
        # In-process calls say the same.
        bad = node.set_parameters([Parameter("threshold", value="x")])[0]
        assert not bad.successful and "threshold" in bad.reason
        with pytest.raises(Exception, match=r"limits\.sideways"):
            node.set_parameters([Parameter("limits.sideways", value=0.1)])
        assert node.set_parameters([Parameter("threshold", value=0.04)])[0].successful
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.close()
