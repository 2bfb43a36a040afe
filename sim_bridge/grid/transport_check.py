"""ROS = in-process on the grid: a fixed sample of robustness cases run on both transports.

The robustness grid runs in-process (:class:`~sim_bridge.grid.worker.CaseRunner`);
``reactive-stepping run --transport ros`` runs the same core objects as three rclpy
processes in lockstep, meant to be the in-process run tick for tick. This module
checks that on grid cases:

* :func:`sample_cases` picks ``n`` cases of a grid with a fixed seed, spread over
  its factors (gait × reactive on/off as one factor, so every gait gets both arms;
  moment of the step cycle; push direction): each factor's levels are used as
  evenly as ``n`` allows (a Latin-hypercube draw: one shuffled column per factor,
  no case twice), so 16 cases of the default grid cover every direction once,
  every moment twice and every gait × arm pair 2–3 times;
* :class:`RosCaseRunner` is the ROS counterpart of ``CaseRunner`` (same
  ``run`` / ``run_safe`` / ``ping``, so the grid engine runs it serially with its
  retry and resume): one :func:`~sim_bridge.ros.runner.run_ros` per case, the
  scenario built exactly as in-process (:meth:`Case.build`), in a folder of its own
  and a ``ROS_DOMAIN_ID`` of its own (loopback discovery);
* :func:`compare_rows` compares the two rows of a case: both ``ok``, ``fell``,
  ``fall_time``, ``time_to_recover`` (null on both or within ``time_tolerance``), and
  the modified footsteps (same count, largest change within ``length_tolerance``) at
  every sample the ROS run has of them: the planner's ``/diagnostics`` (every 0.1 s,
  :func:`ros_counter_samples`) against the in-process counters of every tick
  (:class:`InprocCheckRunner`), up to the fall. (The summary figures alone differ
  whenever a footstep is modified in the last 0.1 s before a fall: the ROS figure is
  the last sample before it.) :func:`markdown_report` writes the per-case table.

The in-process row is the grid's own (the case stops :data:`STOP_AFTER_FALL` after a
fall); the ROS run simulates the whole duration (the bridge has no early stop). None
of the compared keys depends on what happens after the fall: the fall time is the
first tick past the fall thresholds and the footstep counters are taken at it
(:func:`sim_bridge.evaluation.evaluate`).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import math
import os
import random
import re
import shutil
import time
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim_bridge.grid.cases import CONTROLLER, Case
from sim_bridge.grid.store import CaseStatus
from sim_bridge.grid.worker import CaseRunner, RunnerBase, footsteps_modified_of, row_of

DEFAULT_SEED = 13  # [-] the sample of the acceptance run (issue 13)
TIME_TOLERANCE = 0.005  # [s] one control period: fall and recovery on the same tick
LENGTH_TOLERANCE = 0.001  # [m] largest footstep change
DOMAIN_IDS = 100  # ROS_DOMAIN_ID 1..100 (below the ephemeral port range of Linux)
SAMPLE_ATTEMPTS = 1000  # [-] draws before the sample gives up on avoiding repeated cases
ROS_FOLDER = "ros"
RECORDING = "run.mcap"

# (name of the factor, its value on a case)
Factor = tuple[str, Callable[[Case], Hashable]]


def _gait(case: Case) -> str:
    return str(case.labels.get("gait", case.scenario))


def _gait_and_arm(case: Case) -> Hashable:
    return (_gait(case), case.reactive)


def _direction(case: Case) -> Hashable:
    return case.azimuth_deg


def grid_factors(cases: Sequence[Case]) -> list[Factor]:
    """Gait × arm (one factor: every gait gets both arms), moment, direction.

    The moment is the index of the impact time within its gait (the standing gait's
    impact times are the in-place ones, labelled by time).
    """
    times: dict[Hashable, list[float]] = {}
    for case in cases:
        times.setdefault(_gait(case), [])
        t = case.impact_time if case.impact_time is not None else math.nan
        if t not in times[_gait(case)]:
            times[_gait(case)].append(t)
    for values in times.values():
        values.sort()

    def moment(case: Case) -> Hashable:
        t = case.impact_time if case.impact_time is not None else math.nan
        return times[_gait(case)].index(t)

    return [("gait, arm", _gait_and_arm), ("moment", moment), ("direction", _direction)]


def _balanced_column(levels: Sequence[Hashable], n: int, rng: random.Random) -> list[Hashable]:
    """``n`` values, each level floor(n/L) or ceil(n/L) times, in random order."""
    out: list[Hashable] = []
    while len(out) < n:
        block = list(levels)
        rng.shuffle(block)
        out.extend(block)
    out = out[:n]
    rng.shuffle(out)
    return out


def sample_cases(
    cases: Sequence[Case],
    n: int,
    seed: int = DEFAULT_SEED,
    factors: Sequence[Factor] | None = None,
) -> list[Case]:
    """``n`` distinct cases of ``cases`` spread over ``factors``, in the order of ``cases``.

    Each factor gets a balanced column of its levels (:func:`_balanced_column`),
    shuffled independently; row i is the case with the i-th value of every column.
    A draw with a case twice is drawn again (the same seed gives the same sample).
    ``n`` >= the number of cases: all of them.
    """
    if n < 1:
        raise ValueError(f"sample_cases: n = {n}, expected >= 1")
    if n >= len(cases):
        return list(cases)
    chosen_factors = list(factors) if factors is not None else grid_factors(cases)
    index: dict[tuple[Hashable, ...], int] = {}
    for i, case in enumerate(cases):
        index.setdefault(tuple(f(case) for _, f in chosen_factors), i)
    levels: list[list[Hashable]] = []
    for k in range(len(chosen_factors)):
        seen: list[Hashable] = []
        for combo in index:
            if combo[k] not in seen:
                seen.append(combo[k])
        levels.append(seen)
    rng = random.Random(seed)
    for _ in range(SAMPLE_ATTEMPTS):
        columns = [_balanced_column(lv, n, rng) for lv in levels]
        combos = list(zip(*columns, strict=True))
        picked = [index.get(combo) for combo in combos]
        if None not in picked and len(set(picked)) == n:
            return [cases[i] for i in sorted(p for p in picked if p is not None)]
    # A grid too small or too sparse for a balanced draw: a plain random subset.
    return [cases[i] for i in sorted(rng.sample(range(len(cases)), n))]


def case_folder(case: Case) -> str:
    """A folder name for a case, readable and unique within a grid."""
    gait = str(case.labels.get("gait", case.scenario))
    parts = [
        gait,
        f"t{case.impact_time:g}" if case.impact_time is not None else "tdefault",
        f"az{case.azimuth_deg:g}" if case.azimuth_deg is not None else "azdefault",
        "on" if case.reactive else "off",
    ]
    if case.mass is not None:
        parts.append(f"m{case.mass:g}")
    if case.speed is not None:
        parts.append(f"v{case.speed:g}")
    if case.duration is not None:
        parts.append(f"d{case.duration:g}")
    for key, value in case.stepper_set:
        parts.append(f"{key}={value}")
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", "_".join(parts))


def source_digest() -> str:
    """A digest of the code and configuration every run imports (python and YAML files).

    Taken before and after a check: the two transports ran the same code only if it is
    unchanged (the ROS node processes import the source tree afresh at every run).
    """
    import reactive_stepping
    import sim_bridge
    from reactive_stepping.resources import share_dir

    roots = [Path(m.__file__ or "").resolve().parent for m in (reactive_stepping, sim_bridge)]
    with contextlib.suppress(FileNotFoundError):
        roots.append(share_dir() / "config")
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*")):
            if path.suffix in (".py", ".yaml") and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(root.parent)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def domain_ids(start: int) -> Iterator[int]:
    """ROS_DOMAIN_IDs ``start``, ``start + 1``, ... wrapping within 1..:data:`DOMAIN_IDS`."""
    for k in itertools.count():
        yield 1 + (start - 1 + k) % DOMAIN_IDS


def default_first_domain() -> int:
    """The first domain of a check: the environment's ROS_DOMAIN_ID, else one from the pid."""
    text = os.environ.get("ROS_DOMAIN_ID", "")
    if text.strip().isdigit() and 1 <= int(text) <= DOMAIN_IDS:
        return int(text)
    return 1 + (os.getpid() * 7) % DOMAIN_IDS


# (t [s], footsteps modified, largest change [m]) of the stepper's counters
CounterSample = tuple[float, int, float]


def change_points(samples: Iterable[Sequence[float]]) -> list[list[float]]:
    """The samples at which the counters change (the first one included): a step function."""
    out: list[list[float]] = []
    for t, count, largest in samples:
        if not out or (int(count), float(largest)) != (int(out[-1][1]), out[-1][2]):
            out.append([float(t), int(count), float(largest)])
    return out


def counters_over(
    timeline: Sequence[Sequence[float]], t0: float, t1: float
) -> list[tuple[int, float]]:
    """The values a step-function timeline (:func:`change_points`) takes on [t0, t1]."""
    values: list[tuple[int, float]] = [(0, 0.0)]
    for t, count, largest in timeline:
        if t <= t0 + 1e-9:
            values = [(int(count), float(largest))]
        elif t <= t1 + 1e-9:
            values.append((int(count), float(largest)))
    return values


def ros_counter_samples(mcap: Path) -> list[list[float]]:
    """Every footstep-counter sample of a ROS run: the planner's ``/diagnostics`` in run.mcap.

    The figures :func:`sim_bridge.evaluation.evaluation_log_from_mcap` takes its
    ``footsteps_modified`` from (one every ``diagnostics_period`` of simulated time).
    """
    from reactive_stepping.recording.mcap_io import iter_messages
    from reactive_stepping.timing import NS_PER_S
    from sim_bridge.evaluation import PLANNER_DIAGNOSTIC, TOPIC_DIAGNOSTICS

    def number(text: str | None) -> float:
        try:
            return 0.0 if text is None else float(text)
        except ValueError:
            return 0.0

    out: list[list[float]] = []
    for rec in iter_messages(mcap, [TOPIC_DIAGNOSTICS]):
        msg = rec.decoded
        if msg is None:
            continue
        t = (int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)) / NS_PER_S
        for status in msg.status:
            if status.name == PLANNER_DIAGNOSTIC:
                values = {kv.key: kv.value for kv in status.values}
                out.append([
                    t,
                    int(number(values.get("footsteps_modified"))),
                    number(values.get("largest_footstep_change")),
                ])
    out.sort(key=lambda sample: sample[0])
    return out


class InprocCheckRunner(CaseRunner):
    """The grid's :class:`CaseRunner`, its rows with ``footsteps_timeline``.

    ``footsteps_timeline``: the change points (:func:`change_points`) of the stepper's
    counters sampled at every control tick, so they can be read at the times the ROS
    run sampled its own (:func:`differences`).
    """

    def run(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        """:meth:`CaseRunner.run` plus ``footsteps_timeline``."""
        from sim_bridge.evaluation import EvaluationLog

        row, result = self.run_with_result(case_doc)
        evaluation = getattr(result.controller, "evaluation", None)
        samples = evaluation.stepper_counters if isinstance(evaluation, EvaluationLog) else []
        row["footsteps_timeline"] = change_points(samples)
        return row


class RosCaseRunner(RunnerBase):
    """Runs :class:`Case` objects (as dicts) over ROS, one :func:`run_ros` each.

    Args:
        out_dir: each case writes ``out_dir/<case_folder>/`` (summary.json, run.mcap, logs).
        domains: ROS_DOMAIN_IDs, one taken per run (shared by the runners of one check,
            so a retry gets a new domain too).
        keep_recordings: False deletes each case's run.mcap once its summary is written.
    """

    def __init__(
        self, out_dir: Path, domains: Iterator[int], keep_recordings: bool = True
    ) -> None:
        super().__init__()
        self.out_dir = Path(out_dir)
        self._domains = domains
        self.keep_recordings = keep_recordings

    def run(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        """Run one case over ROS; the row of :func:`row_of` plus timing and ROS keys."""
        from sim_bridge.ros.runner import run_ros

        case = Case.from_dict(case_doc)
        scenario = case.build()
        domain = next(self._domains)
        run_dir = self.out_dir / case_folder(case)
        if run_dir.exists():
            shutil.rmtree(run_dir)
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(domain)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        wall0 = time.perf_counter()
        summary = run_ros(scenario, CONTROLLER, run_dir, env=env)
        wall = time.perf_counter() - wall0
        mcap = run_dir / RECORDING
        samples = ros_counter_samples(mcap) if mcap.exists() else []
        if not self.keep_recordings:
            (run_dir / RECORDING).unlink(missing_ok=True)
        self.cases_run += 1
        row = row_of(case, summary)
        commands = summary.get("commands") or {}
        recording = summary.get("recording") or {}
        row.update(
            wall_time=wall,
            real_time_factor=float(summary["real_time_factor"]),
            worker=self.worker,
            sim_reused=False,
            ros_command=case.command("ros"),
            ros_domain_id=domain,
            ros_dir=str(run_dir),
            ros_ticks=summary.get("ticks"),
            ros_timeouts=commands.get("timeouts"),
            ros_lost=recording.get("lost"),
            footsteps_samples=samples,
        )
        return row



# --------------------------------------------------------------------------- comparison


@dataclass(frozen=True)
class Tolerances:
    """How close the two transports must be to agree."""

    time: float = TIME_TOLERANCE  # [s] fall_time, time_to_recover
    length: float = LENGTH_TOLERANCE  # [m] footsteps_modified.largest_change


def _close(a: Any, b: Any, tol: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(float(a) - float(b)) <= tol + 1e-12


def outcome_of(row: Mapping[str, Any] | None) -> dict[str, Any]:
    """The compared keys of a result row (``status`` and ``error`` included)."""
    if row is None:
        return {"status": "missing"}
    if row.get("status") != CaseStatus.OK.value:
        return {"status": str(row.get("status")), "error": row.get("error")}
    modified = row.get("footsteps_modified") or {}
    out: dict[str, Any] = {
        "status": CaseStatus.OK.value,
        "fell": bool(row["fell"]),
        "fall_time": row.get("fall_time"),
        "fall_reason": row.get("fall_reason"),
        "time_to_recover": row.get("time_to_recover"),
        "footsteps_modified": footsteps_modified_of(modified),
        "wall_time": row.get("wall_time"),
        "real_time_factor": row.get("real_time_factor"),
        "sim_time": row.get("sim_time"),
    }
    for key in ("ros_domain_id", "ros_dir", "ros_ticks", "ros_timeouts", "ros_lost"):
        if key in row:
            out[key] = row[key]
    if "footsteps_samples" in row:  # ROS: the /diagnostics sample the summary figure is
        sample = _last_sample(row["footsteps_samples"], _horizon(out))
        out["footsteps_sampled_at"] = None if sample is None else sample[0]
    return out


def _horizon(outcome: Mapping[str, Any]) -> float:
    """Samples count up to the fall (the end without one), as in the summary."""
    if outcome.get("fell") and outcome.get("fall_time") is not None:
        return float(outcome["fall_time"])
    return math.inf


def _last_sample(samples: Sequence[Sequence[float]], t: float) -> Sequence[float] | None:
    chosen = None
    for sample in samples:
        if sample[0] > t + 1e-9:
            break
        chosen = sample
    return chosen


def _footstep_differences(
    fi: Mapping[str, Any], fr: Mapping[str, Any], tol: Tolerances, where: str = ""
) -> list[str]:
    out: list[str] = []
    if int(fi["count"]) != int(fr["count"]):
        out.append(f"footsteps_modified.count{where}: inproc {fi['count']}, ros {fr['count']}")
    if not _close(fi["largest_change"], fr["largest_change"], tol.length):
        out.append(
            f"footsteps_modified.largest_change{where}: inproc {fi['largest_change']:.4f}, "
            f"ros {fr['largest_change']:.4f}"
        )
    return out


def sampled_footstep_differences(
    inproc_timeline: Sequence[Sequence[float]],
    ros_samples: Sequence[Sequence[float]],
    horizon: float,
    tol: Tolerances = Tolerances(),
) -> list[str]:
    """The ROS counter samples up to ``horizon`` [s] against the in-process counters then.

    Over ROS the planner reports its counters on ``/diagnostics`` every 0.1 s of
    simulated time, from a timer whose firing at t may come before or after the
    planner's tick of t: a sample at t agrees when the in-process counters (every
    tick) take its value somewhere in [t − ``tol.time``, t]. The first sample that
    does not is reported.
    """
    for t, count, largest in ros_samples:
        if t > horizon + 1e-9:
            break
        values = counters_over(inproc_timeline, t - tol.time, t)
        if any(c == int(count) and _close(lg, largest, tol.length) for c, lg in values):
            continue
        c, lg = values[-1]
        return [
            f"footsteps_modified at t = {t:.3f} s (ROS /diagnostics sample): "
            f"inproc {c}, {lg:.4f} m; ros {int(count)}, {float(largest):.4f} m"
        ]
    return []


def differences(
    inproc: Mapping[str, Any],
    ros: Mapping[str, Any],
    tol: Tolerances = Tolerances(),
    inproc_timeline: Sequence[Sequence[float]] | None = None,
    ros_samples: Sequence[Sequence[float]] | None = None,
) -> list[str]:
    """What differs between the outcomes of :func:`outcome_of` (empty: they agree).

    The modified footsteps: with both counter histories (``footsteps_timeline`` of the
    in-process row, ``footsteps_samples`` of the ROS row), every ROS sample up to the
    fall (the end of the shorter run without one) against the in-process counters at
    its time (:func:`sampled_footstep_differences`); else the two summary figures.
    """
    if inproc.get("status") != CaseStatus.OK.value or ros.get("status") != CaseStatus.OK.value:
        return [f"status: inproc {inproc.get('status')}, ros {ros.get('status')}"]
    out: list[str] = []
    if inproc["fell"] != ros["fell"]:
        out.append(f"fell: inproc {inproc['fell']}, ros {ros['fell']}")
    for key in ("fall_time", "time_to_recover"):
        if not _close(inproc[key], ros[key], tol.time):
            out.append(f"{key}: inproc {inproc[key]}, ros {ros[key]}")
    fi, fr = inproc["footsteps_modified"], ros["footsteps_modified"]
    if inproc_timeline is not None and ros_samples:
        horizon = min(_horizon(ros), float(inproc.get("sim_time") or math.inf))
        out += sampled_footstep_differences(inproc_timeline, ros_samples, horizon, tol)
    else:
        out += _footstep_differences(fi, fr, tol)
    return out


def notes_of(
    inproc: Mapping[str, Any], ros: Mapping[str, Any], tol: Tolerances = Tolerances()
) -> list[str]:
    """Differences of the summary figures that are the sampling, not the runs."""
    if inproc.get("status") != CaseStatus.OK.value or ros.get("status") != CaseStatus.OK.value:
        return []
    fi, fr = inproc["footsteps_modified"], ros["footsteps_modified"]
    if not _footstep_differences(fi, fr, tol):
        return []
    at = ros.get("footsteps_sampled_at")
    when = "" if at is None else f" at {float(at):.2f} s"
    return [
        f"footsteps modified: inproc {fi['count']} ({100.0 * fi['largest_change']:.1f} cm, "
        f"every tick, up to the fall or end), ros {fr['count']} "
        f"({100.0 * fr['largest_change']:.1f} cm, its last /diagnostics sample{when})"
    ]


def compare_rows(
    case: Case,
    inproc_row: Mapping[str, Any] | None,
    ros_row: Mapping[str, Any] | None,
    tol: Tolerances = Tolerances(),
) -> dict[str, Any]:
    """One case of the check: its labels, both outcomes, ``agree`` and ``differences``."""
    inproc, ros = outcome_of(inproc_row), outcome_of(ros_row)
    timeline = None if inproc_row is None else inproc_row.get("footsteps_timeline")
    samples = None if ros_row is None else ros_row.get("footsteps_samples")
    diffs = differences(inproc, ros, tol, timeline, samples)
    notes = notes_of(inproc, ros, tol) if not diffs else []
    return {
        **dict(case.labels),
        "scenario": case.scenario,
        "azimuth_deg": case.azimuth_deg,
        "impact_time": case.impact_time,
        "reactive": case.reactive,
        "duration": case.duration,
        "inproc": inproc,
        "ros": ros,
        "agree": not diffs,
        "differences": diffs,
        "notes": notes,
        "command": case.command(),
        "ros_command": case.command("ros"),
    }


def _outcome_cell(o: Mapping[str, Any]) -> str:
    if o.get("status") != CaseStatus.OK.value:
        return str(o.get("status")).upper()
    if o["fell"]:
        return f"fell at {o['fall_time']:.3f} s"
    ttr = o["time_to_recover"]
    return "stands, " + ("not steady" if ttr is None else f"steady after {ttr:.3f} s")


def _steps_cell(o: Mapping[str, Any]) -> str:
    if o.get("status") != CaseStatus.OK.value:
        return "–"
    f = o["footsteps_modified"]
    at = o.get("footsteps_sampled_at")
    when = "" if at is None else f" (at {float(at):.1f} s)"
    return f"{f['count']}, {100.0 * f['largest_change']:.1f} cm{when}"


def _wall_cell(o: Mapping[str, Any]) -> str:
    wall = o.get("wall_time")
    return "–" if wall is None else f"{float(wall):.1f}"


def totals(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Agreement count and wall/simulated time per transport."""
    out: dict[str, Any] = {
        "cases": len(rows),
        "agree": sum(1 for r in rows if r["agree"]),
    }
    for transport in ("inproc", "ros"):
        walls = [float(r[transport].get("wall_time") or 0.0) for r in rows]
        sims = [float(r[transport].get("sim_time") or 0.0) for r in rows]
        out[f"{transport}_wall_time"] = sum(walls)
        out[f"{transport}_sim_time"] = sum(sims)
    return out


def markdown_report(rows: Sequence[Mapping[str, Any]], title: str) -> str:
    """The per-case table (both transports, agreement) and the totals."""
    header = (
        "| # | gait | moment | azimuth [deg] | arm | in-process | footsteps modified | ROS | "
        "footsteps modified | agree | wall [s] in-process / ROS |"
    )
    lines = [f"# {title}", "", header, "|" + "---|" * 11]
    for k, r in enumerate(rows, 1):
        i, o = r["inproc"], r["ros"]
        agree = "yes" if r["agree"] else "**NO**: " + "; ".join(r["differences"])
        if r["agree"] and r.get("notes"):
            agree += " (note " + str(k) + ")"
        phase = str(r.get("phase", ""))
        moment = phase if phase.startswith("t ") else f"{phase} (t = {r['impact_time']:g} s)"
        lines.append(
            f"| {k} | {r.get('gait', r['scenario'])} | {moment.strip()} | {r['azimuth_deg']:g} | "
            f"{'on' if r['reactive'] else 'off'} | {_outcome_cell(i)} | {_steps_cell(i)} | "
            f"{_outcome_cell(o)} | {_steps_cell(o)} | {agree} | "
            f"{_wall_cell(i)} / {_wall_cell(o)} |"
        )
    t = totals(rows)
    notes = [(k, n) for k, r in enumerate(rows, 1) for n in r.get("notes", ())]
    if notes:
        lines.append("")
        lines += [f"Note {k}: {n}." for k, n in notes]
    lines += [
        "",
        f"**{t['agree']} of {t['cases']} cases agree**: the same fall (or none), fall time "
        "and time to recover within the time tolerance, and the same modified footsteps "
        "(count; largest change within the length tolerance) at every /diagnostics sample "
        "of the ROS run (every 0.1 s, up to the fall) against the in-process counters of "
        "every tick. Footsteps columns: the summary figures (in-process: at the fall or "
        "the end; ROS: its last /diagnostics sample before them, time in brackets).",
        "",
        f"Wall time: in-process {t['inproc_wall_time']:.1f} s for {t['inproc_sim_time']:.1f} s "
        f"simulated; ROS {t['ros_wall_time']:.1f} s for {t['ros_sim_time']:.1f} s simulated.",
        "",
        "Reproduce a row: its `command` (in-process) or `ros_command` in robustness-check.json.",
    ]
    return "\n".join(lines) + "\n"
