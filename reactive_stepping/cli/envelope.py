"""``reactive-stepping envelope --model lipm``: push-recovery envelope on the ideal LIPM.

The planner runs in the loop on the ideal linear inverted pendulum: the ZMP
follows the plan exactly and the feet land where planned, so the COG is the
commanded one except for the push. The robot steps in place (a
:class:`~reactive_stepping.stepping.stepper.WalkCommand` of zero step length); at a
given fraction of the second single support an instantaneous COG velocity
change Δv is applied in one of 16 directions (the trunk error of that tick
is −Δv, and the compensation dead zone is zero: there is no stabilizer to
absorb anything). A push is *recovered* when, until the robot is standing
again with the COG at rest, the reference ZMP stays inside the support
region at every tick (the stance sole in single support, the convex hull of
both soles in double support), no QP fallback happened and the executed
footsteps respect the reach and no-crossing limits. Bisection finds the
largest recovered |Δv| per direction and phase, for the reactive planner and
for ``fixed_footsteps`` (eq. 24 fluctuation only, the paper's Fig. 7).

Why the envelope ends there: the smallest Δv found to fail is reported with what
failed first (:class:`PushOutcome`), when, how far the reference ZMP left the support
and the largest slack the footstep QP needed over the run (its ZMP bounds are elastic:
a slack is a plan that already needs the ZMP beyond the sole, a capture limit of the
plan rather than a solver failure).

Bound: the N-step capture-point bound of Koolen et al. (2012),
``d_N = (l_max + d_{N-1} − r) e^(−ω Δt_s) + r`` with ``d_0 = r``, per
direction e: r = support function of the sole rectangle along e (same foot
size), l_max = largest step displacement along e allowed by the reach limits
for the foot that steps (the no-crossing limit counts inward, so l_max < 0
toward the stance side), Δt = the remaining swing time at the push for the
first step, then one step period (single + double support) per step. The
recoverable Δv along e is then ``ω (d_N − ξ0·e)`` with ξ0 the nominal
capture point relative to the stance sole at the push.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import enum
import json
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.geometry import convex_hull_2d, cross2
from reactive_stepping.planning.capture_region import (
    CaptureBox,
    CaptureLimit,
    TimingBounds,
    capture_boxes,
    largest_capturable_push,
)
from reactive_stepping.planning.compensation import CompensationConfig
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.online_timing import box_step_model, lateral_limits
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.types import Side, Support

N_DIRECTIONS = 16  # [-]
DEFAULT_PHASES = (0.2, 0.4, 0.6)  # [-] fractions of the pushed single support
DEFAULT_ITERATIONS = 7  # [-] bisection steps
DV_MAX = 1.6  # [m/s] upper end of the bisection bracket
DT = 5e-3  # [s] control tick (200 Hz, the planner_node default)
WALK_STEPS = 8  # [-] in-place steps commanded
PUSHED_STEP = 2  # [-] the push happens during the single support of this step
SETTLE_SPEED = 2e-3  # [m/s] the COG is at rest below this
SETTLE_TIME = 1.0  # [s] standing time after the walk before the final check
ZMP_TOL = 1e-6  # [m] support-region tolerance
GEOM_TOL = 1e-6  # [m] reach tolerance
MAX_SIM_TIME = 20.0  # [s] a run that has not settled by then failed
TABLE_KEYS = ("reactive", "fixed", "bound", "timing_bound")  # per phase and direction [m/s]
BOUND_STEPS = 10  # [-] steps of the box-LIPM capture bound (its region grows < 1e-3 m past 6)
BOUND_MIN_DURATION = 1e-3  # [s] shortest remaining swing the box-LIPM bound considers


@dataclass
class Scenario:
    """The stepper state just before a push (shared by every Δv of one phase)."""

    stepper: ReactiveStepper
    t_push: float
    stance: Side
    capture_point: np.ndarray  # (2,) nominal ICP relative to the stance sole [m]
    remaining_swing: float  # [s]
    elapsed_swing: float = 0.0  # [s] since the lift-off of the current swing
    swing_foot: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    # (2,) [m] the swing foot relative to the stance sole at the push
    double_support: bool = False  # the push is in a double support (stance: the coming
    # one, swing_foot: the next to swing, remaining_swing: the double support's rest [s])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``envelope``."""
    parser.add_argument(
        "--model",
        choices=("lipm", "mujoco"),
        default="lipm",
        help="lipm: the ideal LIPM (planner only); mujoco: the simulated Talos, bisection "
        "on the bob speed (reactive_stepping.cli.envelope_mujoco)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", type=Path, default=Path("envelope.png"), help="polar plot PNG")
    parser.add_argument(
        "--phases",
        type=float,
        nargs="+",
        default=list(DEFAULT_PHASES),
        help="fractions of the single support at which to push",
    )
    parser.add_argument("--directions", type=int, default=N_DIRECTIONS, help="push directions")
    parser.add_argument(
        "--iterations",
        type=int,
        default=None,
        help=f"bisection steps per value (lipm {DEFAULT_ITERATIONS}, mujoco 4)",
    )
    parser.add_argument(
        "--dv-max", type=float, default=DV_MAX, help="upper end of the bisection bracket [m/s]"
    )
    parser.add_argument(
        "--moments",
        type=int,
        default=2,
        help="mujoco: moments of the step cycle (robustness --moments), 2",
    )
    parser.add_argument(
        "--gaits",
        default="in_place",
        help="mujoco: comma-separated gaits (standing,in_place,walking)",
    )
    parser.add_argument(
        "--mass",
        type=float,
        default=None,
        help="mujoco: bob mass [kg] (default the scenarios', 7.5)",
    )
    parser.add_argument(
        "--speed-max",
        type=float,
        default=None,
        help="mujoco: top of the bob-speed bracket [m/s] (8)",
    )
    parser.add_argument(
        "--after", type=float, default=None, help="mujoco: simulated time after the impact [s] (4)"
    )
    parser.add_argument(
        "--lipm-iterations",
        type=int,
        default=DEFAULT_ITERATIONS,
        help="mujoco: bisection steps of the LIPM figures beside it (0: none)",
    )
    from reactive_stepping.cli.robustness import add_engine_arguments

    add_engine_arguments(parser, "out/envelope")


def lipm_config(base: StepperConfig | None = None, *, fixed: bool = False) -> StepperConfig:
    """The stepper config of the harness: no dead zone (ideal LIPM), reactive or fixed."""
    cfg = base if base is not None else StepperConfig()
    return dataclasses.replace(
        cfg,
        compensation=CompensationConfig(position_threshold=0.0, velocity_threshold=0.0),
        # ideal tracking: the plan may use the whole sole (the check uses the whole sole)
        stepping=dataclasses.replace(cfg.stepping, fixed_footsteps=fixed, zmp_margin=0.0),
    )


def _start(cfg: StepperConfig, step_length: float = 0.0) -> ReactiveStepper:
    half = 0.5 * cfg.gait.step_width
    stepper = ReactiveStepper(cfg)
    stepper.reset(
        0.0,
        np.array([0.0, 0.0, cfg.gait.com_height]),
        left_foot=(np.array([0.0, half, 0.0]), 0.0),
        right_foot=(np.array([0.0, -half, 0.0]), 0.0),
        walk=WalkCommand(WALK_STEPS, step_length=step_length),
    )
    return stepper


def scenario(cfg: StepperConfig, phase: float, step_length: float = 0.0) -> Scenario:
    """Run the nominal walk (in place, or ``step_length`` [m] steps) up to the push tick."""
    gait = cfg.gait
    t_ss0 = gait.initial_double_support_duration + (PUSHED_STEP - 1) * (
        gait.single_support_duration + gait.double_support_duration
    )
    t_push = round((t_ss0 + phase * gait.single_support_duration) / DT) * DT
    stepper, ref, _ = _walk_until(cfg, t_push, step_length)
    stance = ref.support.stance
    assert stance is not None, "the push must happen in single support"
    return _pushed(cfg, stepper, ref, t_push, stance, ref.phase_elapsed, double_support=False)


def double_support_scenario(
    cfg: StepperConfig, fraction: float, step_length: float = 0.0
) -> Scenario:
    """The walk of :func:`scenario` up to ``fraction`` of the double support after the pushed
    step's landing: the coming stance foot is the one that landed, the next to swing the
    other (stance of the pushed single support)."""
    gait = cfg.gait
    t_ds0 = gait.initial_double_support_duration + PUSHED_STEP * gait.single_support_duration
    t_ds0 += (PUSHED_STEP - 1) * gait.double_support_duration
    t_push = round((t_ds0 + fraction * gait.double_support_duration) / DT) * DT
    stepper, ref, last_stance = _walk_until(cfg, t_push, step_length)
    assert ref.support.stance is None and last_stance is not None, "not in a double support"
    return _pushed(cfg, stepper, ref, t_push, last_stance.other, 0.0, double_support=True)


def _walk_until(
    cfg: StepperConfig, t_push: float, step_length: float
) -> tuple[ReactiveStepper, Reference, Side | None]:
    """(a stepper advanced to just before the push tick, the reference at that tick, the
    stance of the last single support before it)."""
    stepper = _start(cfg, step_length)
    k = 0
    last_stance = None
    while k * DT < t_push - 1e-9:
        stance = stepper.update(k * DT, None).support.stance
        last_stance = stance if stance is not None else last_stance
        k += 1
    ref = stepper.update(t_push, None)  # the state at the push, before it
    clean = _start(cfg, step_length)  # a copy advanced to just before the push tick
    for j in range(k):
        clean.update(j * DT, None)
    return clean, ref, last_stance


def _pushed(
    cfg: StepperConfig,
    stepper: ReactiveStepper,
    ref: Reference,
    t_push: float,
    stance: Side,
    elapsed: float,
    *,
    double_support: bool,
) -> Scenario:
    foot = ref.foot(stance)
    omega = cfg.gait.omega
    xi = ref.com_position[:2] + ref.com_velocity[:2] / omega - foot.position[:2]
    remaining = ref.phase_duration - ref.phase_elapsed
    swing_foot = ref.foot(stance.other).position[:2] - foot.position[:2]
    return Scenario(stepper, t_push, stance, xi, remaining, elapsed, swing_foot, double_support)


def _sole_corners(ref_foot_pos: np.ndarray, yaw: float, half: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        dx, dy = sx * half[0], sy * half[1]
        out.append((ref_foot_pos[0] + c * dx - s * dy, ref_foot_pos[1] + s * dx + c * dy))
    return np.array(out)


def zmp_supported(ref: Reference, half: tuple[float, float], tol: float = ZMP_TOL) -> bool:
    """The reference ZMP is inside the support region of the reference's contact phase."""
    return zmp_excess(ref, half) <= tol


def zmp_excess(ref: Reference, half: tuple[float, float]) -> float:
    """How far [m] the reference ZMP is outside the support region of ``ref``'s contact
    phase (<= 0 inside): the largest excess over the sole's half extents in single support,
    the largest distance beyond an edge of both soles' hull in double support."""
    stance = ref.support.stance
    if stance is not None:
        foot = ref.foot(stance)
        c, s = math.cos(foot.yaw), math.sin(foot.yaw)
        d = ref.zmp[:2] - foot.position[:2]
        return max(abs(c * d[0] + s * d[1]) - half[0], abs(-s * d[0] + c * d[1]) - half[1])
    pts = np.vstack(
        [
            _sole_corners(ref.left_foot.position, ref.left_foot.yaw, half),
            _sole_corners(ref.right_foot.position, ref.right_foot.yaw, half),
        ]
    )
    hull = convex_hull_2d((float(q[0]), float(q[1])) for q in pts)
    x = (float(ref.zmp[0]), float(ref.zmp[1]))
    excess = -math.inf
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        excess = max(excess, -cross2(a, b, x) / math.hypot(b[0] - a[0], b[1] - a[1]))
    return excess


class PushOutcome(enum.Enum):
    """What ended a simulated push (the first check that failed, or RECOVERED)."""

    RECOVERED = "recovered"
    ZMP_OUTSIDE_SUPPORT = "zmp_outside_support"  # the reference ZMP left the support region
    QP_FAILED = "qp_failed"  # a footstep QP solve failed (a fallback plan was used)
    NOT_AT_REST = "not_at_rest"  # standing again, but the COG still moving after SETTLE_TIME
    FOOTSTEP_LIMITS = "footstep_limits"  # an executed footstep outside reach / no crossing
    TIMEOUT = "timeout"  # not standing again by MAX_SIM_TIME


@dataclass(frozen=True)
class PushResult:
    """One simulated push: its outcome and where the plan stood when it ended."""

    outcome: PushOutcome
    time_after_push: float  # [s] the tick that failed (or of the final check)
    support: Support  # contact phase of the reference at that tick
    zmp_excess: float  # [m] beyond the support region at that tick (<= 0: inside)
    max_qp_slack: float  # [m] largest footstep-QP slack (elastic ZMP bounds) of the run

    def to_dict(self) -> dict[str, object]:
        """JSON form (keys with their units)."""
        return {
            "reason": self.outcome.value,
            "time_after_push_s": self.time_after_push,
            "support": self.support.name,
            "zmp_excess_m": self.zmp_excess,
            "max_qp_slack_m": self.max_qp_slack,
        }


@dataclass(frozen=True)
class PushLimit:
    """The bisection's result along one direction: the largest recovered |Δv| and the
    smallest one found to fail, with what failed (None when ``dv_max`` was recovered)."""

    dv: float  # [m/s]
    failed_dv: float | None  # [m/s]
    failure: PushResult | None


def step_offsets(stepper: ReactiveStepper) -> Iterator[tuple[float, float]]:
    """(forward, outward lateral) [m] of each executed landing in the frame of the foot it
    stepped from (the footstep QP's reach and no-crossing frame), in landing order."""
    steps = stepper.executed_footsteps
    last = {f.side: f for f in steps if f.index == 0}
    for f in steps:
        if f.index == 0:
            continue
        prev = last[f.side.other]
        c, s = math.cos(prev.yaw), math.sin(prev.yaw)
        dx = f.position[0] - prev.position[0]
        dy = f.position[1] - prev.position[1]
        yield c * dx + s * dy, f.side.lateral_sign * (-s * dx + c * dy)
        last[f.side] = f


def _footsteps_valid(stepper: ReactiveStepper, cfg: StepperConfig) -> bool:
    qp = cfg.footstep
    lat_lo, lat_hi = lateral_limits(cfg.gait.step_width, qp)
    return all(
        -qp.reach_backward - GEOM_TOL <= fwd <= qp.reach_forward + GEOM_TOL
        and lat_lo - GEOM_TOL <= lat <= lat_hi + GEOM_TOL
        for fwd, lat in step_offsets(stepper)
    )


def simulate_push(sc: Scenario, dv: np.ndarray, cfg: StepperConfig) -> PushResult:
    """Simulate the push ``dv`` [m/s] (2,) from the scenario until it is brought to rest
    safely or a check fails (module docstring)."""
    stepper = copy.deepcopy(sc.stepper)
    half = (0.5 * cfg.stepping.foot_length, 0.5 * cfg.stepping.foot_width)
    fallbacks0 = stepper.stats.qp_fallbacks
    t = sc.t_push
    error: TrunkError | None = TrunkError(np.zeros(3), -np.array([dv[0], dv[1], 0.0]), t)
    t_stand: float | None = None
    slack = 0.0  # [m]

    def result(outcome: PushOutcome, ref: Reference) -> PushResult:
        excess = zmp_excess(ref, half) if outcome is PushOutcome.ZMP_OUTSIDE_SUPPORT else 0.0
        return PushResult(outcome, t - sc.t_push, ref.support, excess, slack)

    ref = stepper.update(t, error)
    while True:
        stats = stepper.stats
        slack = max(slack, stats.last_qp_slack)
        if not zmp_supported(ref, half):
            return result(PushOutcome.ZMP_OUTSIDE_SUPPORT, ref)
        if stats.qp_fallbacks != fallbacks0:
            return result(PushOutcome.QP_FAILED, ref)
        if not stepper.walking:
            if t_stand is None:
                t_stand = t
            if t - t_stand >= SETTLE_TIME:
                if not np.linalg.norm(ref.com_velocity[:2]) < SETTLE_SPEED:
                    return result(PushOutcome.NOT_AT_REST, ref)
                if not _footsteps_valid(stepper, cfg):
                    return result(PushOutcome.FOOTSTEP_LIMITS, ref)
                return result(PushOutcome.RECOVERED, ref)
        t += DT
        if t >= MAX_SIM_TIME:
            return result(PushOutcome.TIMEOUT, ref)
        ref = stepper.update(t, None)


def recovered(sc: Scenario, dv: np.ndarray, cfg: StepperConfig) -> bool:
    """Simulate the push ``dv`` [m/s] (2,) from the scenario; True if brought to rest safely."""
    return simulate_push(sc, dv, cfg).outcome is PushOutcome.RECOVERED


def push_limit(
    sc: Scenario, direction: np.ndarray, cfg: StepperConfig, iterations: int, dv_max: float = DV_MAX
) -> PushLimit:
    """Bisection of the largest recovered |Δv| [m/s] along ``direction``, and what failed at
    the smallest |Δv| found to fail."""
    first = simulate_push(sc, dv_max * direction, cfg)
    if first.outcome is PushOutcome.RECOVERED:
        return PushLimit(dv_max, None, None)
    lo, hi, failure = 0.0, dv_max, first
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        res = simulate_push(sc, mid * direction, cfg)
        if res.outcome is PushOutcome.RECOVERED:
            lo = mid
        else:
            hi, failure = mid, res
    return PushLimit(lo, hi, failure)


def largest_push(
    sc: Scenario, direction: np.ndarray, cfg: StepperConfig, iterations: int, dv_max: float = DV_MAX
) -> float:
    """Bisection of the largest recovered |Δv| [m/s] along ``direction``."""
    return push_limit(sc, direction, cfg, iterations, dv_max).dv


def capture_bound(sc: Scenario, direction: np.ndarray, cfg: StepperConfig) -> float:
    """N-step capture-point bound on |Δv| [m/s] along ``direction`` (Koolen et al. 2012)."""
    gait = cfg.gait
    qp = cfg.footstep
    omega = gait.omega
    half = (0.5 * cfg.stepping.foot_length, 0.5 * cfg.stepping.foot_width)
    ex, ey = float(direction[0]), float(direction[1])
    r = half[0] * abs(ex) + half[1] * abs(ey)  # support function of the sole along e
    width = gait.step_width
    lat_lo, lat_hi = lateral_limits(width, qp)

    def l_max(swing: Side) -> float:
        fwd = qp.reach_forward if ex >= 0 else -qp.reach_backward
        lat = swing.lateral_sign * (lat_hi if swing.lateral_sign * ey >= 0 else lat_lo)
        return fwd * ex + lat * ey

    n = gait.n_steps_ahead
    step_period = gait.single_support_duration + gait.double_support_duration
    swings = [sc.stance.other if i % 2 == 0 else sc.stance for i in range(n)]
    intervals = [sc.remaining_swing] + [step_period] * (n - 1)
    d = r  # d_0
    for i in reversed(range(n)):
        d = (l_max(swings[i]) + d - r) * math.exp(-omega * intervals[i]) + r
    return max(omega * (d - float(sc.capture_point @ direction)), 0.0)


def timing_capture_boxes(sc: Scenario, cfg: StepperConfig) -> list[CaptureBox]:
    """Capture regions of the box LIPM at ``sc``'s push, one per candidate timing within
    ``cfg.timing``'s bounds (planning/capture_region.py)."""
    gait = cfg.gait
    timing = cfg.timing
    whole_sole = (0.5 * cfg.stepping.foot_length, 0.5 * cfg.stepping.foot_width)  # [m]
    model = box_step_model(gait.omega, whole_sole, gait.step_width, cfg.footstep, cfg.swing.v_max)
    ss, ds = gait.single_support_duration, gait.double_support_duration
    single = (min(timing.min_single_support, ss), ss)
    if sc.double_support:  # the first swing is the coming single support's
        first = single
    else:
        first_lo = max(timing.min_single_support - sc.elapsed_swing, BOUND_MIN_DURATION)
        first = (min(first_lo, sc.remaining_swing), sc.remaining_swing)
    bounds = TimingBounds(
        first=first, single=single, double=(min(timing.min_double_support, ds), ds)
    )
    return capture_boxes(
        model,
        bounds,
        sc.stance.other.lateral_sign,
        sc.swing_foot,
        BOUND_STEPS,
        double_support_left=sc.remaining_swing if sc.double_support else None,
    )


def timing_capture_bound(
    sc: Scenario,
    direction: np.ndarray,
    cfg: StepperConfig,
    boxes: list[CaptureBox] | None = None,
) -> CaptureLimit:
    """Largest |Δv| [m/s] along ``direction`` that the box LIPM captures with the step
    timing free within ``cfg.timing``'s bounds: an upper bound for any controller within
    the reach, sole, swing-speed and timing limits of ``cfg`` (``boxes``: those of
    :func:`timing_capture_boxes` for ``sc``, computed when None)."""
    if boxes is None:
        boxes = timing_capture_boxes(sc, cfg)
    return largest_capturable_push(boxes, cfg.gait.omega, sc.capture_point, direction)


def run(args: argparse.Namespace) -> int:
    """Measure the envelope and print it (table or JSON)."""
    if args.model == "mujoco":
        return run_mujoco(args)
    iterations = DEFAULT_ITERATIONS if args.iterations is None else int(args.iterations)
    base = StepperConfig()
    cfgs = {"reactive": lipm_config(base), "fixed": lipm_config(base, fixed=True)}
    n_dir = int(args.directions)
    angles = [2.0 * math.pi * i / n_dir for i in range(n_dir)]
    phases = [float(p) for p in args.phases]
    table: dict[str, list[list[float]]] = {key: [] for key in TABLE_KEYS}
    limits: list[list[PushLimit]] = []  # reactive arm, per phase and direction
    for phase in phases:
        scs = {name: scenario(cfg, phase) for name, cfg in cfgs.items()}
        boxes = timing_capture_boxes(scs["reactive"], cfgs["reactive"])
        rows: dict[str, list[float]] = {key: [] for key in TABLE_KEYS}
        row_limits: list[PushLimit] = []
        for a in angles:
            e = np.array([math.cos(a), math.sin(a)])
            for name, cfg in cfgs.items():
                lim = push_limit(scs[name], e, cfg, iterations, float(args.dv_max))
                rows[name].append(lim.dv)
                if name == "reactive":
                    row_limits.append(lim)
            rows["bound"].append(capture_bound(scs["reactive"], e, cfgs["reactive"]))
            rows["timing_bound"].append(
                timing_capture_bound(scs["reactive"], e, cfgs["reactive"], boxes).dv
            )
        for key in table:
            table[key].append(rows[key])
        limits.append(row_limits)
    result = summarize(angles, phases, table, limits)
    plot(args.plot, angles, result)
    result["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"LIPM push envelope, |dv| [m/s], min over phases {phases} of the 2nd single support")
    print(
        f"{'dir [deg]':>9} {'reactive':>9} {'fixed':>9} {'bound':>9} {'ratio':>7}"
        f" {'t-bound':>8} {'t-ratio':>7}"
        "  reactive limit (worst phase): what failed first at the smallest failing |dv|"
    )
    per_direction = result["per_direction"]
    assert isinstance(per_direction, list)
    for row in per_direction:
        print(
            f"{row['direction_deg']:9.1f} {row['reactive']:9.3f} {row['fixed']:9.3f}"
            f" {row['bound']:9.3f} {row['ratio_to_bound']:7.2f}"
            f" {row['timing_bound']:8.3f} {row['ratio_to_timing_bound']:7.2f}"
            f"  {_limit_text(row['limit'])}"
        )
    print(f"min reactive/bound over directions and phases: {result['min_ratio_to_bound']:.3f}")
    print(
        "min reactive/timing bound (box LIPM, timing free) over directions and phases: "
        f"{result['min_ratio_to_timing_bound']:.3f}"
    )
    print(f"polar plot: {args.plot}")
    sys.stdout.flush()
    return 0


def run_mujoco(args: argparse.Namespace) -> int:
    """``--model mujoco``: bisection on the bob speed per cell (sim_bridge.grid.envelope).

    Writes DIR/envelope.json (``cells``: one object per gait, moment, direction and
    arm), DIR/envelope.png (polar, per gait: a curve per arm and moment, LIPM dashed)
    and DIR/results.jsonl (every try, the resume checkpoint).
    """
    from reactive_stepping.cli.robustness import _gaits
    from sim_bridge.grid import envelope as mj
    from sim_bridge.grid.cases import POST_IMPACT, Gait
    from sim_bridge.grid.engine import ProgressBar, ray_session, run_cases
    from sim_bridge.grid.plots import envelope_polar
    from sim_bridge.grid.store import ResultStore

    gait_names = _gaits(args.gaits)
    gaits = [Gait(g) for g in gait_names]
    iterations = mj.DEFAULT_ITERATIONS if args.iterations is None else int(args.iterations)
    speed_max = mj.SPEED_MAX if args.speed_max is None else float(args.speed_max)
    cells = mj.envelope_cells(
        int(args.directions),
        int(args.moments),
        gaits,
        mass=args.mass,
        speed_max=speed_max,
        post_impact=POST_IMPACT if args.after is None else float(args.after),
    )
    out: Path = args.out
    store = ResultStore(out / "results.jsonl")
    reports = []

    def run_round(cases: list[mj.Case], resume: bool) -> None:
        print(f"envelope round: {len(cases)} tries", flush=True)
        reports.append(
            run_cases(
                cases,
                store,
                workers=args.workers,
                address=args.address,
                resume=resume,
                progress=ProgressBar(enabled=not args.json),
            )
        )

    with ray_session(args.workers, args.address):  # one Ray instance for every round
        mj.bisect(cells, store, iterations, run_round, bool(args.resume))
    cell_rows = [mj.cell_result(c, int(args.lipm_iterations)) for c in cells]
    ratios = mj.arm_ratios(cell_rows)
    result: dict[str, Any] = {
        "model": "mujoco",
        "mass": args.mass if args.mass is not None else 7.5,
        "speed_bracket": [mj.SPEED_MIN, speed_max],
        "iterations": iterations,
        "cells": cell_rows,
        "ratios": ratios,  # on / off of dv per (gait, moment, direction)
        **mj.ratio_summary(ratios),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "envelope.json").write_text(json.dumps(result, indent=1) + "\n")
    envelope_polar(cell_rows, gait_names, out / "envelope.png")
    if args.json:
        print(json.dumps(result))
        return 0
    for report in reports:
        print(report.line())
    print(
        f"{'gait':>9} {'moment':>8} {'az [deg]':>8} {'arm':>4} {'v [m/s]':>8} "
        f"{'dv [m/s]':>8} {'LIPM dv':>8}"
    )
    for c in cell_rows:
        lipm = c["lipm"]["reactive" if c["reactive"] else "fixed"] if c["lipm"] else None
        print(
            f"{c['gait']:>9} {c['phase']:>8} {c['azimuth_deg']:8.1f} "
            f"{'on' if c['reactive'] else 'off':>4} {_num(c['speed'])} {_num(c['dv'])} "
            f"{_num(lipm)}"
        )
    print(
        f"on / off of dv: {result['cells_at_least_2x']} of {result['cells_compared']} "
        f"(gait, moment, direction) at least 2x, min {_num(result['min_ratio_on_off']).strip()}; "
        f"of the bob speed: {result['cells_at_least_2x_speed']}"
    )
    for r in ratios:
        if r["ratio"] is None or r["ratio"] < mj.TARGET_RATIO:
            print(
                f"  below 2x or undetermined: {r['gait']} {r['phase']} {r['azimuth_deg']:g} deg: "
                f"on {_num(r['on_dv']).strip()} off {_num(r['off_dv']).strip()} m/s "
                f"(bob speed ratio {_num(r['speed_ratio']).strip()})"
            )
    print(f"wrote {out / 'envelope.json'}, {out / 'envelope.png'}, {out / 'results.jsonl'}")
    return 0


def _limit_text(limit: dict[str, Any] | None) -> str:
    """One line of a reactive limit (``summarize``'s ``limit``), e.g. ``0.288 m/s:
    zmp_outside_support after 0.245 s (LEFT, 1.0 mm out), QP slack up to 10.7 mm``."""
    if limit is None:
        return "none below --dv-max"
    text = (
        f"{limit['failed_dv']:.3f} m/s: {limit['reason']} after {limit['time_after_push_s']:.3f} s"
        f" ({limit['support']}"
    )
    if limit["reason"] == PushOutcome.ZMP_OUTSIDE_SUPPORT.value:
        text += f", {1e3 * limit['zmp_excess_m']:.1f} mm out"
    return text + f"), QP slack up to {1e3 * limit['max_qp_slack_m']:.1f} mm"


def _num(value: float | None) -> str:
    return f"{'-':>8}" if value is None else f"{value:8.3f}"


def _limit_dict(limit: PushLimit) -> dict[str, object] | None:
    if limit.failure is None:
        return None
    return {"failed_dv": limit.failed_dv, **limit.failure.to_dict()}


def summarize(
    angles: Sequence[float],
    phases: Sequence[float],
    table: dict[str, list[list[float]]],
    limits: Sequence[Sequence[PushLimit]] | None = None,
) -> dict[str, object]:
    """Per-direction values (worst phase) and the minimum ratio reactive / bound; with
    ``limits`` (reactive arm, per phase and direction) what failed at each limit."""
    react = np.array(table["reactive"])
    fixed = np.array(table["fixed"])
    bound = np.array(table["bound"])
    ratio = _ratio(react, bound)
    timing = table.get("timing_bound")
    timing_bound = np.array(timing) if timing else None
    timing_ratio = None if timing_bound is None else _ratio(react, timing_bound)
    per_direction = []
    for i, a in enumerate(angles):
        j = int(np.argmin(ratio[:, i]))
        row: dict[str, object] = {
            "direction_deg": math.degrees(a),
            "reactive": float(react[:, i].min()),
            "fixed": float(fixed[:, i].min()),
            "bound": float(bound[:, i].min()),
            "ratio_to_bound": float(ratio[j, i]),
            "worst_phase": phases[j],
            "limit": None if limits is None else _limit_dict(limits[j][i]),
        }
        if timing_bound is not None and timing_ratio is not None:
            row["timing_bound"] = float(timing_bound[:, i].min())
            row["ratio_to_timing_bound"] = float(timing_ratio[:, i].min())
        row["by_phase"] = {
            f"{p:g}": {
                "reactive": float(react[k, i]),
                "fixed": float(fixed[k, i]),
                "bound": float(bound[k, i]),
                **({} if timing_bound is None else {"timing_bound": float(timing_bound[k, i])}),
                "reactive_limit": None if limits is None else _limit_dict(limits[k][i]),
            }
            for k, p in enumerate(phases)
        }
        per_direction.append(row)
    out: dict[str, object] = {
        "model": "lipm",
        "phases": list(phases),
        "min_ratio_to_bound": _finite_min(ratio),
        "reactive_above_fixed": bool(np.all(react >= fixed)),
        "mean_reactive_over_fixed": float(np.mean(react) / max(float(np.mean(fixed)), 1e-9)),
        "per_direction": per_direction,
    }
    if timing_ratio is not None:
        out["min_ratio_to_timing_bound"] = _finite_min(timing_ratio)
    return out


def _ratio(value: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """value / bound where the bound is positive, inf elsewhere."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(bound > 0, value / np.where(bound > 0, bound, 1.0), np.inf)


def _finite_min(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else float("nan")


def plot(path: Path, angles: Sequence[float], result: dict[str, object]) -> None:
    """Polar plot of the three envelopes (worst phase per direction)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["per_direction"]
    assert isinstance(rows, list)
    th = [*angles, angles[0]]
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(111, projection="polar")
    for key, style in (
        ("timing_bound", "g:"),
        ("bound", "k--"),
        ("reactive", "b-o"),
        ("fixed", "r-s"),
    ):
        if key not in rows[0]:
            continue
        vals = [r[key] for r in rows]
        ax.plot(th, [*vals, vals[0]], style, label=key, markersize=3)
    ax.set_title("largest recovered push |dv| [m/s] (ideal LIPM)")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, -0.1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


__all__ = [
    "PushLimit",
    "PushOutcome",
    "PushResult",
    "Scenario",
    "capture_bound",
    "double_support_scenario",
    "largest_push",
    "lipm_config",
    "push_limit",
    "recovered",
    "scenario",
    "simulate_push",
    "summarize",
    "timing_capture_bound",
    "timing_capture_boxes",
    "zmp_excess",
    "zmp_supported",
]
