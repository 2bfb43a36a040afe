"""The stepper with the online step timing on the ideal LIPM harness.

A push in the middle of a single support that the footstep QP alone cannot absorb at
the nominal landing: with ``timing.enabled`` the swing lands earlier, the swing-foot
reference stays continuous through the retiming (position, velocity) and the COG /
ZMP references stay continuous; with ``fixed_footsteps`` nothing changes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_stepper import DT, push_error, run, start

from reactive_stepping.cli.envelope import lipm_config, zmp_supported
from reactive_stepping.reference import Reference
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.types import Support

PUSH_ELAPSED = 0.35  # [s] into the second single support (left stance, right foot swings)
HALF_SOLE = (0.105, 0.065)  # [m]


def _on(cfg: StepperConfig) -> StepperConfig:
    return dataclasses.replace(cfg, timing=dataclasses.replace(cfg.timing, enabled=True))


def _off(cfg: StepperConfig) -> StepperConfig:
    """The paper's fixed timing in the reactive arm (footsteps still adapted)."""
    return dataclasses.replace(cfg, timing=dataclasses.replace(cfg.timing, enabled=False))


def _pushed_run(
    cfg: StepperConfig, dv: tuple[float, float]
) -> tuple[ReactiveStepper, list[Reference], int]:
    g = cfg.gait
    t_ss2 = (
        g.initial_double_support_duration + g.single_support_duration + g.double_support_duration
    )
    k = round((t_ss2 + PUSH_ELAPSED) / DT)
    stepper = start(cfg, WalkCommand(6, 0.0))
    refs = run(stepper, 0.0, 4.0, {k: push_error(dv, k * DT)})
    return stepper, refs, k


def _landing(stepper: ReactiveStepper, index: int) -> float:
    return next(f.t_land for f in stepper.executed_footsteps if f.index == index)


@pytest.mark.parametrize("dv", [(0.5, 0.0), (-0.5, 0.0), (0.0, -0.3)])
def test_a_push_mid_swing_lands_earlier_and_the_references_stay_continuous(
    dv: tuple[float, float],
) -> None:
    base = _off(lipm_config())
    off, refs_off, k = _pushed_run(base, dv)
    on, refs_on, _ = _pushed_run(
        dataclasses.replace(
            _on(base),
            timing=dataclasses.replace(base.timing, enabled=True, while_recovering=False),
        ),
        dv,
    )
    nominal = _landing(off, 2)
    assert on.stats.timing_retimes >= 1
    assert _landing(on, 2) < nominal - 0.03
    # The same state up to the push tick; at the push tick the retimed swing starts
    # from the old swing's position and velocity (continuity of SwingTrajectory.retime).
    for r_on, r_off in zip(refs_on[: k + 1], refs_off[: k + 1], strict=True):
        np.testing.assert_allclose(r_on.com_position, r_off.com_position, atol=1e-12)
    np.testing.assert_allclose(
        refs_on[k].right_foot.position, refs_off[k].right_foot.position, atol=1e-9
    )
    np.testing.assert_allclose(
        refs_on[k].right_foot.velocity, refs_off[k].right_foot.velocity, atol=1e-9
    )
    # Continuity tick to tick through the retimed swing and the rebuilt schedule.
    k_land = round(_landing(on, 2) / DT)
    foot = np.array([r.right_foot.position for r in refs_on[k - 1 : k_land + 2]])
    vel = np.array([r.right_foot.velocity for r in refs_on[k - 1 : k_land + 2]])
    assert np.max(np.linalg.norm(np.diff(foot, axis=0), axis=1)) < 2.5 * DT  # [m] < 2.5 m/s
    assert np.max(np.linalg.norm(np.diff(vel, axis=0), axis=1)) < 150.0 * DT  # < 150 m/s^2
    com = np.array([r.com_position[:2] for r in refs_on])
    com_vel = np.array([r.com_velocity[:2] for r in refs_on])
    steps = np.linalg.norm(np.diff(com, axis=0), axis=1)
    assert np.all(steps <= (np.linalg.norm(com_vel[:-1], axis=1) + 0.2) * DT)
    zmp = np.array([r.zmp[:2] for r in refs_on])
    zmp_off = np.array([r.zmp[:2] for r in refs_off])
    step_on = np.linalg.norm(np.diff(zmp, axis=0), axis=1)
    jump_off = np.max(np.linalg.norm(np.diff(zmp_off, axis=0), axis=1))
    # At the push tick (retimed swing, rebuilt schedule): no larger than the paper's own
    # re-plan. After it the ZMP crosses between the feet in the shortened double supports
    # (T11), proportionally faster than in the gait's.
    assert step_on[k] <= max(jump_off, 0.03)  # [m/tick]
    faster = base.gait.double_support_duration / on.config.timing.min_double_support
    assert np.max(step_on) <= max(jump_off, 0.03) * max(faster, 1.0)  # [m/tick]
    assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs_on)
    assert all(r.is_finite() for r in refs_on)


def test_no_push_keeps_the_nominal_timing() -> None:
    cfg = _on(lipm_config())
    stepper = start(cfg, WalkCommand(4, 0.0))
    run(stepper, 0.0, 4.0)
    assert stepper.stats.timing_retimes == 0
    g = cfg.gait
    lands = [f.t_land for f in stepper.executed_footsteps if f.index > 0]
    period = g.single_support_duration + g.double_support_duration
    expected = [
        g.initial_double_support_duration + g.single_support_duration + i * period
        for i in range(len(lands))
    ]
    assert lands == pytest.approx(expected, abs=1e-9)


def test_fixed_footsteps_ignore_the_timing_decision() -> None:
    base = lipm_config(fixed=True)
    off, refs_off, _ = _pushed_run(base, (0.5, 0.0))
    on, refs_on, _ = _pushed_run(_on(base), (0.5, 0.0))
    assert on.stats.timing_retimes == 0
    assert _landing(on, 2) == _landing(off, 2)
    for r_on, r_off in zip(refs_on, refs_off, strict=True):
        np.testing.assert_array_equal(r_on.com_position, r_off.com_position)
        np.testing.assert_array_equal(r_on.right_foot.position, r_off.right_foot.position)


def test_while_recovering_decides_for_the_on_demand_first_swing() -> None:
    """Standing, a push: the trunk error is seen once (ideal LIPM), the on-demand walk
    starts in double support; only ``while_recovering`` lets the decision act on the
    first swing (from the re-planned state). The stepping stops afterwards."""
    recovering = _on(lipm_config())
    base = dataclasses.replace(
        recovering,
        timing=dataclasses.replace(recovering.timing, while_recovering=False, next_supports=False),
    )
    results = {}
    for name, cfg in (("push tick only", base), ("while recovering", recovering)):
        stepper = start(cfg, None)
        refs = run(stepper, 0.0, 8.0, {100: push_error((0.3, 0.0), 100 * DT)})
        assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
        assert not stepper.walking  # back to standing: no divergent stepping
        # the first swing shortened once lifted off, or chosen short before (T10)
        results[name] = stepper.stats.timing_retimes + stepper.stats.timing_next_changes
    assert results["push tick only"] == 0
    assert results["while recovering"] >= 1


def _durations(refs: list[Reference]) -> list[float]:
    """Single-support durations [s] as executed (lift-off to landing), to the tick."""
    return [n * DT for n in _support_runs(refs, single=True)]


def _support_runs(refs: list[Reference], *, single: bool) -> list[int]:
    """Lengths [ticks] of the complete runs of single (or double) support, in order; a
    double support counts only between two single supports."""
    runs: list[int] = []
    length, seen_single = 0, False
    for r in refs:
        if (r.support is not Support.DOUBLE) == single:
            length += 1
            continue
        if length and (single or seen_single):
            runs.append(length)
        seen_single = seen_single or not single
        length = 0
    return runs


def test_following_supports_are_chosen_online_and_return_to_nominal() -> None:
    """T10 in the stepper: after a push mid-swing a following single support is chosen
    shorter than the one-step decision alone makes it, and once the push is absorbed
    (quiet landings) the supports are nominal again and the stepping stops."""
    base = lipm_config()
    on = dataclasses.replace(
        base, timing=dataclasses.replace(base.timing, enabled=True, while_recovering=True)
    )
    no_next = dataclasses.replace(on, timing=dataclasses.replace(on.timing, next_supports=False))
    g = base.gait
    k = round(
        (
            g.initial_double_support_duration
            + g.single_support_duration
            + g.double_support_duration
            + PUSH_ELAPSED
        )
        / DT
    )
    shorter = 0
    for dv in ((0.5, 0.0), (-0.5, 0.0), (0.0, -0.3)):
        runs = {}
        for name, cfg in (("next", on), ("one step", no_next)):
            stepper = start(cfg, WalkCommand(6, 0.0))
            refs = run(stepper, 0.0, 10.0, {k: push_error(dv, k * DT)})
            assert not stepper.walking  # converged: back to standing
            assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
            com = np.array([r.com_position[:2] for r in refs])
            com_vel = np.array([r.com_velocity[:2] for r in refs])
            steps = np.linalg.norm(np.diff(com, axis=0), axis=1)
            assert np.all(steps <= (np.linalg.norm(com_vel[:-1], axis=1) + 0.2) * DT)
            runs[name] = (stepper, _durations(refs))
        (with_next, d_on), (without, d_off) = runs["next"], runs["one step"]
        assert with_next.stats.timing_next_changes >= 1
        assert without.stats.timing_next_changes == 0
        # The steps after the pushed one (index 2): never longer with T10.
        assert all(a <= b + 1e-9 for a, b in zip(d_on[2:4], d_off[2:4], strict=True)), dv
        shorter += min(d_on[2:4]) < min(d_off[2:4]) - 1e-3
        assert d_on[-2:] == pytest.approx([g.single_support_duration] * 2, abs=1e-9)
    assert shorter >= 2  # and shorter after most of these pushes


def test_a_stance_side_push_in_double_support_gets_a_fast_step() -> None:
    """T10 in a double support: a push toward the outer side of the coming stance foot
    (right foot, the left one swings next), which no step of the swing foot can catch
    without crossing, makes the coming single support the shortest (a fast step, then
    the freed stance foot steps out); fixed footsteps keep the paper's timing."""
    base = lipm_config()
    on = dataclasses.replace(
        base, timing=dataclasses.replace(base.timing, enabled=True, while_recovering=True)
    )
    g = base.gait
    t_ds = (
        g.initial_double_support_duration
        + 2 * g.single_support_duration
        + g.double_support_duration
    )  # [s] the right foot (step 2) has just landed
    k = round((t_ds + 0.5 * g.double_support_duration) / DT)
    durations = {}
    for name, cfg in (("on", on), ("fixed", _on(lipm_config(fixed=True)))):
        stepper = start(cfg, WalkCommand(6, 0.0))
        refs = run(stepper, 0.0, 10.0, {k: push_error((0.0, -0.2), k * DT)})
        if name == "on":  # (fixed footsteps do not recover it: the paper's Fig. 7)
            assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
            assert not stepper.walking
        durations[name] = _durations(refs)
    assert durations["on"][2] == pytest.approx(on.timing.min_single_support, abs=1e-9)
    assert durations["fixed"] == pytest.approx([g.single_support_duration] * 6, abs=1e-9)
    assert durations["on"][-1] == pytest.approx(g.single_support_duration, abs=1e-9)


def test_the_on_demand_first_step_from_standing_is_chosen_in_its_double_support() -> None:
    """Standing, a push: the on-demand walk starts with a double support; T10 chooses the
    first single support there, so the first foot lands sooner than with the one-step
    decision alone (which can only shorten the swing once it has started)."""
    base = lipm_config()
    on = dataclasses.replace(
        base, timing=dataclasses.replace(base.timing, enabled=True, while_recovering=True)
    )
    no_next = dataclasses.replace(on, timing=dataclasses.replace(on.timing, next_supports=False))
    first_landing = {}
    for name, cfg in (("next", on), ("one step", no_next)):
        for dv in ((0.3, 0.0), (-0.3, 0.0), (0.0, 0.3)):
            stepper = start(cfg, None)
            refs = run(stepper, 0.0, 8.0, {100: push_error(dv, 100 * DT)})
            assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
            assert not stepper.walking  # back to standing
            landing = next(f.t_land for f in stepper.executed_footsteps if f.index == 1)
            first_landing[(name, dv)] = landing
    for dv in ((0.3, 0.0), (-0.3, 0.0), (0.0, 0.3)):
        assert first_landing[("next", dv)] < first_landing[("one step", dv)] - 0.1


def _double_supports(refs: list[Reference]) -> list[float]:
    """Durations [s] of the double supports between two single supports, as executed."""
    return [n * DT for n in _support_runs(refs, single=False)]


def test_double_supports_are_shortened_while_recovering() -> None:
    """T11 in the stepper: after a push mid-swing the double supports before the single
    supports the decision shortens (T10) last timing.min_double_support, the others the
    gait's; the ZMP stays in the support and the COG reference continuous
    through the rebuilt schedule, and the recovery converges (back to standing). Fixed
    footsteps (the paper's mode) and min_double_support 0 keep every double support
    nominal."""
    base = lipm_config()
    on = dataclasses.replace(
        base, timing=dataclasses.replace(base.timing, enabled=True, while_recovering=True)
    )
    unchanged = dataclasses.replace(
        on, timing=dataclasses.replace(on.timing, min_double_support=0.0)
    )
    g = base.gait
    d_min = on.timing.min_double_support
    assert 0.0 < d_min < g.double_support_duration
    k = round(
        (g.initial_double_support_duration + g.single_support_duration + g.double_support_duration
         + PUSH_ELAPSED) / DT
    )  # in the single support of step 2
    runs = {}
    for name, cfg in (("on", on), ("zero", unchanged), ("fixed", _on(lipm_config(fixed=True)))):
        stepper = start(cfg, WalkCommand(6, 0.0))
        refs = run(stepper, 0.0, 10.0, {k: push_error((0.0, -0.3), k * DT)})
        runs[name] = (stepper, refs, _double_supports(refs), _durations(refs))
    stepper, refs, ds, ss = runs["on"]
    assert not stepper.walking
    assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
    com = np.array([r.com_position[:2] for r in refs])
    com_vel = np.array([r.com_velocity[:2] for r in refs])
    steps = np.linalg.norm(np.diff(com, axis=0), axis=1)
    assert np.all(steps <= (np.linalg.norm(com_vel[:-1], axis=1) + 0.2) * DT)
    assert ds[0] == pytest.approx(g.double_support_duration, abs=DT / 2)  # before the push
    # Short from the one after the pushed step's landing on, then the gait's again.
    short = [i for i, d in enumerate(ds) if d == pytest.approx(d_min, abs=DT / 2)]
    assert short and short == list(range(1, 1 + len(short))), ds
    assert ds[1 + len(short) :] == pytest.approx(
        [g.double_support_duration] * (len(ds) - 1 - len(short)), abs=DT / 2
    )
    assert len(ds) > 1 + len(short)  # nominal again before the walk ends
    # ds[i] lies between the single supports ss[i] and ss[i + 1]: short before every
    # single support the decision shortened; at most one more (the one that started at
    # the quiet landing, which keeps its length).
    shortened = [i for i in range(1, len(ds)) if ss[i + 1] < g.single_support_duration - DT / 2]
    assert shortened, (ss, ds)
    assert set(shortened) <= set(short), (ss, ds)
    assert short[-1] <= shortened[-1] + 1, (ss, ds)
    for name in ("zero", "fixed"):
        assert runs[name][2] == pytest.approx(
            [g.double_support_duration] * len(runs[name][2]), abs=DT / 2
        ), name


def _margin(cfg: StepperConfig, margin: float) -> StepperConfig:
    return dataclasses.replace(cfg, timing=dataclasses.replace(cfg.timing, capture_margin=margin))


def test_the_capture_margin_brings_a_stance_side_landing_forward() -> None:
    """(T15) Pushed forward and toward the stance side (left stance, +y) mid-swing, the
    planned landing's box-LIPM region holds the DCM by less than timing.capture_margin:
    the swing lands earlier than with the margin off, not before min_single_support after
    lift-off; a push toward the swing side (-y) is not the guard's (same landing)."""
    cfg = _on(lipm_config())
    assert cfg.timing.capture_margin > 0.0
    guarded, refs, _ = _pushed_run(cfg, (0.2, 0.2))
    plain, _, _ = _pushed_run(_margin(cfg, 0.0), (0.2, 0.2))
    g = cfg.gait
    lift_off = g.initial_double_support_duration + g.single_support_duration
    lift_off += g.double_support_duration
    assert _landing(guarded, 2) < _landing(plain, 2) - 0.05
    assert _landing(guarded, 2) >= lift_off + cfg.timing.min_single_support - 1e-9
    assert all(zmp_supported(r, HALF_SOLE, 1e-6) for r in refs)
    swing_side, _, _ = _pushed_run(cfg, (0.2, -0.2))
    swing_side_plain, _, _ = _pushed_run(_margin(cfg, 0.0), (0.2, -0.2))
    assert _landing(swing_side, 2) == _landing(swing_side_plain, 2)
