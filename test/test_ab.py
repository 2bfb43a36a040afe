"""Reactive-stepping A/B at CI size: the paper's push from the front, reactive stepping on vs off.

Three node processes (sim_bridge_node, planner_node, stabilizer_node) over real
topics in lockstep, recorded to MCAP and read back:

* reactive on: no fall, at least one footstep modified — checked both in the
  summary (the stepper's counters) and in the recording (a landing on
  ``/reference`` moved from where it was first planned);
* reactive off on the same push: the robot falls;
* the two runs differ only in ``stepping.fixed_footsteps`` (parameter files
  compared key by key); ``inproc`` gives the same joint command at every tick up to
  the impact and the same outcome.

Reduced duration: the bob strikes at 2 s; 4 s covers the fall of the off arm.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from reactive_stepping.recording.loop_stages import loop_stages
from reactive_stepping.recording.mcap_io import iter_messages, read_channels
from reactive_stepping.ros.messages import reference_from_msg
from sim_bridge.controllers import make_controller
from sim_bridge.full_controller import with_reactive
from sim_bridge.robot.config import load_scenario
from sim_bridge.robot.sim import TalosSim

pytestmark = [pytest.mark.sim, pytest.mark.slow]

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
SCENARIO = "paper_push_front"
SCENARIO_BACK = "paper_push_back"  # reactive on recovers with margin (steady in 0.35 s)
DURATION = 4.0  # [s] impact at 2.0 s
CONTROL_PERIOD = 5e-3  # [s] config/sim_bridge.yaml
RUN_TIMEOUT = 300.0  # [s] wall
MOVED = 0.01  # [m] a landing this far from its first plan was modified
COMMAND_TOLERANCE = 1e-9  # [rad] ROS vs in-process joint command before the impact (seen: 0)
EXPECTED_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/imu": "sensor_msgs/msg/Imu",
    "/left_foot/wrench": "geometry_msgs/msg/WrenchStamped",
    "/right_foot/wrench": "geometry_msgs/msg/WrenchStamped",
    "/sim/ground_truth": "nav_msgs/msg/Odometry",
    "/sim/ground_truth/com": "geometry_msgs/msg/PointStamped",
    "/sim/events": "diagnostic_msgs/msg/DiagnosticArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/joint_commands": "sensor_msgs/msg/JointState",
    "/reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/reference/com": "geometry_msgs/msg/PointStamped",
    "/reference/zmp": "geometry_msgs/msg/PointStamped",
    "/reference/footsteps": "nav_msgs/msg/Path",
    "/trunk_error": "nav_msgs/msg/Odometry",
    "/stabilizer/com": "geometry_msgs/msg/PointStamped",
    "/stabilizer/zmp": "geometry_msgs/msg/PointStamped",
}


@pytest.fixture(scope="module")
def runs(
    tmp_path_factory: pytest.TempPathFactory, ros_module_env: dict[str, str]
) -> Iterator[dict[str, Path]]:
    """Both arms over ROS, once for the module (own DDS domain, loopback only)."""
    env = ros_module_env
    root = tmp_path_factory.mktemp("ab")
    out: dict[str, Path] = {}
    for arm in ("on", "off"):
        out[arm] = root / arm
        cmd = [CLI, "run", "--scenario", SCENARIO, "--controller", "full", "--reactive", arm,
               "--transport", "ros", "--duration", str(DURATION), "--out", str(out[arm])]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    yield out


@pytest.fixture(scope="module")
def back_on(
    tmp_path_factory: pytest.TempPathFactory, ros_module_env: dict[str, str]
) -> Path:
    """Reactive on, the paper's push from the back, over ROS."""
    out = tmp_path_factory.mktemp("ab_back") / "on"
    cmd = [CLI, "run", "--scenario", SCENARIO_BACK, "--controller", "full", "--reactive", "on",
           "--transport", "ros", "--duration", str(DURATION), "--out", str(out)]
    proc = subprocess.run(cmd, env=ros_module_env, capture_output=True, text=True,
                          timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


REPRODUCED_REL = 1e-9  # [-] a rerun in another process: floats equal to this (numpy's SIMD
# reductions depend on memory alignment, so bitwise equality across processes is not given;
# seen 1e-14 in the push figures), every other value exactly


def _same(a: object, b: object) -> bool:
    """``a == b`` with floats compared to REPRODUCED_REL, recursively."""
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=REPRODUCED_REL, abs=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _summary(run_dir: Path) -> dict:
    summary: dict = json.loads((run_dir / "summary.json").read_text())
    return summary


def largest_foothold_displacement(mcap: Path) -> float:
    """Largest distance [m] of a support foot on /reference from its initial position.

    The scenario steps in place, so every nominal landing is the initial foothold of
    its side: a support foot elsewhere is a modified footstep (read from the
    recording, independently of the stepper's counters).
    """
    initial: dict[str, np.ndarray] = {}
    largest = 0.0
    for rec in iter_messages(mcap, ["/reference"]):
        ref = reference_from_msg(rec.decoded)
        for side, foot in (("left", ref.left_foot), ("right", ref.right_foot)):
            pos = np.array(foot.position[:2])
            initial.setdefault(side, pos)
            if foot.in_contact:
                largest = max(largest, float(np.linalg.norm(pos - initial[side])))
    return largest


def test_reactive_on_keeps_talos_up(runs: dict[str, Path]) -> None:
    s = _summary(runs["on"])
    assert s["fell"] is False, s


def test_reactive_on_keeps_talos_up_after_the_push_from_the_back(back_on: Path) -> None:
    s = _summary(back_on)
    assert s["reactive"] is True and s["push"]["contact_time"] is not None
    assert s["fell"] is False, s
    assert s["footsteps_modified"]["count"] >= 1


def test_reactive_on_modifies_a_footstep(runs: dict[str, Path]) -> None:
    s = _summary(runs["on"])
    assert s["transport"] == "ros" and s["controller"] == "full" and s["reactive"] is True
    assert s["push"]["speed"] == pytest.approx(4.3, rel=0.02)
    assert s["push"]["contact_time"] is not None and s["push"]["contact_time"] < DURATION
    assert s["footsteps_modified"]["count"] >= 1
    assert s["footsteps_modified"]["largest_change"] > MOVED
    # Lockstep over three processes: every tick answered by stabilizer_node. (One tick
    # held after a 5 s wall-clock stall was seen once on an oversubscribed machine;
    # more than one is a broken lockstep.)
    ticks = round(DURATION / 5e-3)
    assert s["ticks"] == ticks and s["commands"]["timeouts"] <= 1
    assert s["recording"]["lost"] == 0
    assert largest_foothold_displacement(runs["on"] / "run.mcap") > MOVED


def test_the_mcap_reads_back_with_every_expected_topic(runs: dict[str, Path]) -> None:
    mcap = runs["on"] / "run.mcap"
    channels = {c.topic: c for c in read_channels(mcap)}
    for topic, type_name in EXPECTED_TOPICS.items():
        assert topic in channels, f"{topic} missing from {sorted(channels)}"
        assert channels[topic].type_name == type_name
        assert channels[topic].message_count > 0, topic
    ticks = round(DURATION / 5e-3)
    for topic in ("/clock", "/joint_states", "/sim/ground_truth/com"):
        assert channels[topic].message_count == ticks, topic
    # One answer per tick (at most one tick held, as above).
    assert ticks - 1 <= channels["/joint_commands"].message_count <= ticks
    # Every message decodes; the /reference ones into finite references.
    n = 0
    for rec in iter_messages(mcap, ["/reference"]):
        assert reference_from_msg(rec.decoded).is_finite()
        n += 1
    assert n == ticks  # trigger clock: the planner answers every tick, t_0 included


def test_the_recorded_loop_keeps_the_lockstep_order_every_tick(runs: dict[str, Path]) -> None:
    # From the recording's publish times (DDS source timestamps): every tick goes /clock ->
    # /reference/com -> the four sensors -> /joint_commands -> /trunk_error -> next /clock,
    # tick 0 included, and the stages add up to the wall time the run took.
    summary = _summary(runs["on"])
    stages = loop_stages(runs["on"] / "run.mcap")
    assert stages is not None
    assert stages["ticks"] == round(DURATION / CONTROL_PERIOD) - 1
    assert stages["out_of_order_ticks"] == 0
    assert all(s["p50"] > 0.0 for s in stages["stages"].values())
    assert sum(s["share"] for s in stages["stages"].values()) == pytest.approx(1.0)
    assert stages["real_time_factor"] == pytest.approx(summary["real_time_factor"], rel=0.1)


def test_reactive_off_falls_on_the_same_push(runs: dict[str, Path]) -> None:
    s = _summary(runs["off"])
    assert s["reactive"] is False
    assert s["footsteps_modified"] == {"count": 0, "largest_change": 0.0}
    assert s["fell"] is True, s
    assert s["fall_time"] > s["push"]["contact_time"]
    assert s["time_to_recover"] is None
    assert largest_foothold_displacement(runs["off"] / "run.mcap") < 1e-3  # [m] truly fixed


def test_on_and_off_differ_only_in_fixed_footsteps(runs: dict[str, Path]) -> None:
    def params(run_dir: Path, name: str) -> dict:
        doc = yaml.safe_load((run_dir / f"{name}_params.yaml").read_text())
        result: dict = next(iter(doc.values()))["ros__parameters"]
        return result

    for name in ("stabilizer", "sim_bridge"):
        on, off = params(runs["on"], name), params(runs["off"], name)
        on.pop("summary_path", None), off.pop("summary_path", None)
        on.pop("scenario", None), off.pop("scenario", None)
        assert on == off, name
    planner_on, planner_off = params(runs["on"], "planner"), params(runs["off"], "planner")
    differ = {k for k in planner_on.keys() | planner_off.keys()
              if planner_on.get(k) != planner_off.get(k)}
    assert differ == {"stepping.fixed_footsteps"}
    assert planner_on["stepping.fixed_footsteps"] is False
    assert planner_off["stepping.fixed_footsteps"] is True


def inproc_run(scenario_name: str, reactive: bool, duration: float) -> tuple[np.ndarray, bool]:
    """Joint commands [rad] of every tick of an in-process run, (ticks, joints) in sim
    order, and whether the robot fell."""
    scenario = with_reactive(load_scenario(scenario_name), reactive).with_duration(duration)
    sim = TalosSim.from_scenario(scenario)
    ctrl = make_controller("full", scenario=scenario)
    obs = sim.reset()
    ctrl.reset(obs, sim.info)
    commands = []
    for _ in range(round(duration / sim.cfg.control_period)):
        command = ctrl.step(obs)
        commands.append(command)
        obs = sim.step(command)
    fell = obs.fall_time is not None
    sim.close()
    return np.array(commands), fell


def recorded_commands(mcap: Path, joint_names: list[str]) -> np.ndarray:
    """/joint_commands of a run, one row per tick in stamp order, columns in sim order."""
    rows = []
    for rec in iter_messages(mcap, ["/joint_commands"]):
        msg = rec.decoded
        by_name = dict(zip(msg.name, msg.position, strict=True))
        rows.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                     [by_name[n] for n in joint_names]))
    rows.sort(key=lambda r: r[0])
    return np.array([r[1] for r in rows])


def test_ros_and_inproc_run_the_same_ticks(runs: dict[str, Path], back_on: Path) -> None:
    """Lockstep over three processes is the in-process loop: same command at every tick.

    Both arms of the front push and the back push: up to the impact the joint commands
    recorded on /joint_commands equal, tick by tick, those of the in-process controller
    (the same core objects; times on the same nanosecond grid; the planner ticks on
    /clock and waits for the previous trunk error; the stabilizer waits for its tick's
    reference). After the impact, rounding at the 1e-12 level (numpy's SIMD sums depend
    on memory alignment: two in-process runs differ as much) can be amplified by the
    contact dynamics; the outcome must be the same.
    """
    joint_names = list(TalosSim.from_scenario(load_scenario(SCENARIO)).info.joint_names)
    for name, reactive, run_dir in (
        (SCENARIO, True, runs["on"]), (SCENARIO, False, runs["off"]),
        (SCENARIO_BACK, True, back_on),
    ):
        summary = _summary(run_dir)
        ros = recorded_commands(run_dir / "run.mcap", joint_names)
        inproc, inproc_fell = inproc_run(name, reactive, DURATION)
        assert ros.shape == inproc.shape, (name, reactive, ros.shape, inproc.shape)
        impact = round(summary["push"]["contact_time"] / 5e-3)  # [ticks]
        assert impact > 300  # stepping in place since 0.7 s: landings, re-plans, all compared
        worst = np.abs(ros[:impact] - inproc[:impact]).max(axis=1)  # [rad] per tick
        bad = np.flatnonzero(worst > COMMAND_TOLERANCE)
        assert bad.size == 0, (name, reactive, "first differing tick", bad[:1], worst.max())
        assert summary["fell"] is inproc_fell is (not reactive and name == SCENARIO), name


def test_sweep_prints_the_ab_rows_with_their_commands(tmp_path: Path) -> None:
    duration = 2.5  # [s] past the impact at 2.0 s
    cmd = [CLI, "sweep", "--transport", "inproc", "--directions", "front", "--no-scaled",
           "--duration", str(duration), "--out", str(tmp_path), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(proc.stdout)
    assert [(r["scenario"], r["reactive"]) for r in rows] == [
        (SCENARIO, "off"), (SCENARIO, "on")
    ]
    for row in rows:
        summary = _summary(tmp_path / SCENARIO / row["reactive"])
        assert row["fell"] == summary["fell"]
        assert row["footsteps_modified"] == summary["footsteps_modified"]["count"]
        assert f"--reactive {row['reactive']}" in row["command"]
        assert summary["reactive"] is (row["reactive"] == "on")
    assert rows[0]["footsteps_modified"] == 0  # off never moves a footstep
    from reactive_stepping.cli.sweep import markdown_table

    table = markdown_table(rows).splitlines()
    assert len(table) == 2 + len(rows) and table[0].startswith("| scenario | reactive | fell")


def test_reactive_flag_is_refused_for_a_controller_without_stepper(tmp_path: Path) -> None:
    cmd = [CLI, "run", "--scenario", SCENARIO, "--controller", "posture", "--reactive", "on",
           "--transport", "inproc", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 2
    assert "--reactive" in proc.stderr and "posture" in proc.stderr
    assert not (tmp_path / "summary.json").exists()


def test_sweep_impact_time_and_set_reach_the_runs_and_the_row_commands(tmp_path: Path) -> None:
    """``--impact-time`` / ``--set`` change both arms; each row's command reproduces it."""
    from sim_bridge.full_controller import stepper_config_of, with_stepper_overrides

    duration, impact = 2.4, 2.1  # [s]
    flags = ["--impact-time", str(impact), "--set", "timing.min_single_support=0.3"]
    cmd = [CLI, "sweep", "--transport", "inproc", "--directions", "right", "--no-scaled",
           "--duration", str(duration), "--out", str(tmp_path / "sweep"), "--json", *flags]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(proc.stdout)
    for row in rows:
        assert row["command"].endswith(" ".join(flags)), row["command"]
        summary = _summary(tmp_path / "sweep" / "paper_push_right" / row["reactive"])
        assert impact <= summary["push"]["contact_time"] < impact + 0.1  # the strike moved
    on = rows[1]
    rerun = [*shlex.split(on["command"])[1:], "--out", str(tmp_path / "rerun")]
    proc = subprocess.run([CLI, *rerun], capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = _summary(tmp_path / "rerun")
    first = _summary(tmp_path / "sweep" / "paper_push_right" / "on")
    for key in ("fell", "fall_time", "footsteps_modified", "push", "max_tilt_deg"):
        assert _same(again[key], first[key]), (key, again[key], first[key])
    # --set reaches the planner configuration both transports build from the scenario
    scenario = with_stepper_overrides(
        load_scenario("paper_push_right"), {"timing.min_single_support": 0.3}
    )
    assert stepper_config_of(scenario).timing.min_single_support == 0.3
    assert stepper_config_of(scenario).swing.apex_time_fraction == 0.8  # the scenario's own kept
    bad = [CLI, "run", "--scenario", "paper_push_right", "--transport", "inproc",
           "--set", "timing.min_single_support=-1", "--out", str(tmp_path / "bad")]
    proc = subprocess.run(bad, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 2 and "timing.min_single_support" in proc.stderr
    assert not (tmp_path / "bad" / "summary.json").exists()
