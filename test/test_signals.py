"""Signals from outside the runner, as a terminal user or a crash sends them.

``reactive-stepping run --transport ros`` through the real command line: Ctrl-C
(SIGINT) at moments of start-up, a double Ctrl-C while shutting down, SIGKILL
of the runner (every child must die with it), and the cut recording it leaves
repaired with ``reactive-stepping recover`` and opened by readers we did not
write.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from reactive_stepping.recording.mcap_io import is_cut, read_contents

pytestmark = [pytest.mark.ros, pytest.mark.sim, pytest.mark.slow]

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
EXIT_TIMEOUT = 60.0  # [s] wall: the runner exits after the signal
UNDER_WAY_TIMEOUT = 120.0  # [s] wall: until the recording grows (start-up on a loaded machine)
CHILDREN_GONE = 5.0  # [s] acceptance: no process of the run alive 5 s after SIGKILL
DOUBLE_CTRL_C_INTERVAL = 0.3  # [s]
NOTHING_RECORDED = "nothing was recorded yet"
BAD_OUTPUT = ("Traceback", "terminate called", "Aborted", "core dumped")


def _start(env: dict[str, str], out: Path, controller: str = "posture") -> subprocess.Popen:
    cmd = [
        CLI, "run", "--scenario", "stand", "--transport", "ros", "--controller", controller,
        "--out", str(out), "--duration", "120",
    ]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _wait_recording(proc: subprocess.Popen, mcap: Path, size: int) -> None:
    """Until ``mcap`` holds more than ``size`` bytes (the run is under way)."""
    deadline = time.monotonic() + UNDER_WAY_TIMEOUT
    while not (mcap.exists() and mcap.stat().st_size > size):
        assert proc.poll() is None, proc.communicate()[0].decode(errors="replace")
        assert time.monotonic() < deadline, "the run never got under way"
        time.sleep(0.05)


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    output, _ = proc.communicate(timeout=EXIT_TIMEOUT)
    text = output.decode(errors="replace")
    for bad in BAD_OUTPUT:
        assert bad not in text, text[-3000:]
    return int(proc.returncode), text


def _assert_clean_outcome(returncode: int, text: str, out: Path) -> str:
    """Exit 0 with a finalized MCAP and summary.json (interrupted), or 130 with one line;
    no child logged a traceback or a FATAL line either."""
    assert returncode in (0, 130), text[-3000:]
    for log in out.glob("*.log"):
        child = log.read_text(errors="replace")
        assert "Traceback" not in child and "FATAL" not in child, (log.name, child[-3000:])
    if returncode == 130:
        lines = [line for line in text.splitlines() if NOTHING_RECORDED in line]
        assert len(lines) == 1, text[-3000:]
        assert not (out / "summary.json").exists()
        return "nothing recorded"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert read_contents(out / "run.mcap").complete  # summary and footer written
    return "finalized"


def _descendants(pid: int) -> set[int]:
    """Every process whose parent chain leads to ``pid``."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            parents[int(entry.name)] = int(fields[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        children = {p for p, ppid in parents.items() if ppid in frontier} - found
        found |= children
        frontier = children
    return found


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.parametrize("delay", [0.5, 1.0, 2.0])
def test_ctrl_c_at_any_moment_of_start_up_exits_cleanly(
    ros_env: dict[str, str], tmp_path: Path, delay: float
) -> None:
    out = tmp_path / "run"
    proc = _start(ros_env, out, controller="full")  # three children starting up
    time.sleep(delay)  # the fault: a Ctrl-C at this moment after launch
    proc.send_signal(signal.SIGINT)
    returncode, text = _finish(proc)
    _assert_clean_outcome(returncode, text, out)


def test_double_ctrl_c_is_ignored_while_shutting_down(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    out = tmp_path / "run"
    proc = _start(ros_env, out)
    _wait_recording(proc, out / "run.mcap", 300_000)
    proc.send_signal(signal.SIGINT)
    time.sleep(DOUBLE_CTRL_C_INTERVAL)  # the fault: the user presses Ctrl-C again
    proc.send_signal(signal.SIGINT)
    returncode, text = _finish(proc)
    assert _assert_clean_outcome(returncode, text, out) == "finalized", text[-3000:]
    assert returncode == 0
    # Said once per extra Ctrl-C (unless the run had already finished shutting down).
    assert text.count("SIGINT ignored: already shutting down") <= 1, text[-3000:]


def test_sigkill_of_the_runner_stops_every_child_and_the_cut_recording_is_recovered(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    from rosbags.rosbag2 import Reader as RosbagsReader

    out = tmp_path / "run"
    proc = _start(ros_env, out, controller="full")  # bridge, planner and stabilizer
    mcap = out / "run.mcap"
    _wait_recording(proc, mcap, 400_000)
    children = _descendants(proc.pid)
    assert len(children) >= 3, children
    proc.send_signal(signal.SIGKILL)
    proc.wait(EXIT_TIMEOUT)
    killed_at = time.monotonic()
    while any(_alive(p) for p in children) and time.monotonic() - killed_at < CHILDREN_GONE:
        time.sleep(0.05)
    survivors = [p for p in children if _alive(p)]
    print(f"{len(children)} children gone {time.monotonic() - killed_at:.2f} s after SIGKILL")
    for p in survivors:  # leave nothing behind for the next test, then fail
        os.kill(p, signal.SIGKILL)
    assert not survivors, f"alive {CHILDREN_GONE} s after SIGKILL of the runner: {survivors}"

    assert is_cut(mcap)
    fixed = tmp_path / "fixed.mcap"
    result = subprocess.run(
        [CLI, "recover", str(mcap), "--out", str(fixed)],
        env=ros_env, capture_output=True, text=True, timeout=EXIT_TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    assert "kept" in result.stdout and "messages" in result.stdout and " s " in result.stdout
    with RosbagsReader(fixed) as bag:
        assert bag.message_count > 0
        assert "/joint_states" in {c.topic for c in bag.connections}
        n_rosbags = sum(1 for _ in bag.messages())
    with fixed.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == n_rosbags
    assert str(n_rosbags) in result.stdout
    print(result.stdout.strip())
    report = subprocess.run(
        [CLI, "report", str(fixed), "--out", str(tmp_path / "report")],
        env=ros_env, capture_output=True, text=True, timeout=EXIT_TIMEOUT,
    )
    assert report.returncode == 0, report.stderr[-3000:]
    assert (tmp_path / "report" / "summary.md").exists()
    # The cut file itself: report says so and points to recover.
    cut_report = subprocess.run(
        [CLI, "report", str(mcap), "--out", str(tmp_path / "report_cut")],
        env=ros_env, capture_output=True, text=True, timeout=EXIT_TIMEOUT,
    )
    assert "is cut" in cut_report.stderr and "recover" in cut_report.stderr, cut_report.stderr
