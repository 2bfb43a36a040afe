"""``reactive-stepping plan``: the real command, its CSV contract and the physics in it."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

PLAN_HEADER = ["t", "com_x", "com_y", "com_z", "com_vx", "com_vy", "zmp_x", "zmp_y", "support"]
STEPS_HEADER = ["index", "side", "t_land", "x", "y", "yaw"]
GRAVITY = 9.81  # [m/s^2]


def run_plan(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "reactive_stepping.cli.main", "plan", *args],
        capture_output=True, text=True, timeout=120, check=False,
    )


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def numeric(rows: list[list[str]], n_cols: int) -> np.ndarray:
    return np.array([[float(v) for v in r[:n_cols]] for r in rows])


@pytest.fixture(scope="module")
def nominal(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("plan")
    plan, steps = out / "PLAN.csv", out / "STEPS.csv"
    res = run_plan("--steps", "4", "--out", str(plan), "--footsteps-out", str(steps))
    assert res.returncode == 0, res.stderr
    return plan, steps


def check_lipm(data: np.ndarray, dt: float, omega: float) -> None:
    """The commanded COG satisfies x'' = w^2 (x - p) sample by sample (both planes)."""
    for pos, vel, zmp in ((1, 4, 6), (2, 5, 7)):
        x, v, p = data[:, pos], data[:, vel], data[:, zmp]
        acc_model = omega**2 * (x - p)
        acc_pos = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt**2  # from the positions
        acc_vel = (v[2:] - v[:-2]) / (2.0 * dt)  # from the commanded velocities
        scale = np.max(np.abs(acc_model))
        assert scale > 0.1  # the walk does accelerate the COG
        tol = 1e-3 * scale * (dt / 1e-3) ** 2  # finite differences: O(dt^2); 1 % on z fails
        assert np.max(np.abs(acc_pos - acc_model[1:-1])) <= tol
        assert np.max(np.abs(acc_vel - acc_model[1:-1])) <= tol
        # central difference error dt^2/6 |x'''|, |x'''| = w^2 |v - pdot| < 100 m/s^3
        assert np.max(np.abs((x[2:] - x[:-2]) / (2.0 * dt) - v[1:-1])) <= 100.0 * dt**2 / 6.0


def test_plan_csv_contract_and_dynamics(nominal: tuple[Path, Path]) -> None:
    plan, steps = nominal
    header, rows = read_csv(plan)
    assert header == PLAN_HEADER
    data = numeric(rows, 8)
    dt = 1e-3  # [s] default --dt
    assert np.allclose(np.diff(data[:, 0]), dt, atol=1e-9)
    assert data[0, 0] == 0.0
    assert np.all(data[:, 3] == pytest.approx(0.87))
    assert {r[8] for r in rows} == {"double", "left", "right"}
    check_lipm(data, dt, math.sqrt(GRAVITY / 0.87))

    # The walk ends in double support, COG at rest over the final ZMP point,
    # which is the middle of the last two footholds.
    s_header, s_rows = read_csv(steps)
    assert s_header == STEPS_HEADER
    assert [int(r[0]) for r in s_rows] == [0, 0, 1, 2, 3, 4]
    last_two = np.array([[float(r[3]), float(r[4])] for r in s_rows[-2:]])
    final = last_two.mean(axis=0)
    assert rows[-1][8] == "double"
    assert data[-1, 1:3] == pytest.approx(final, abs=1e-9)
    assert data[-1, 4:6] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert data[-1, 6:8] == pytest.approx(final, abs=1e-9)

    # Support column = the stance foot: during single support the other foot
    # lands at the end of it (t_land).
    t = data[:, 0]
    for r in s_rows[2:]:
        t_land, side = float(r[2]), r[1]
        k = int(np.searchsorted(t, t_land - 0.05))
        assert rows[k][8] == ("right" if side == "left" else "left")
        k = int(np.searchsorted(t, t_land + 0.05))
        assert rows[k][8] == "double"
    # Landings 0.2 m apart, feet 0.17 m apart (config/planner.yaml)
    xs = [float(r[3]) for r in s_rows]
    assert xs[2:5] == pytest.approx([0.2, 0.4, 0.6])
    assert abs(float(s_rows[2][4]) - float(s_rows[3][4])) == pytest.approx(0.17)


def test_push_offsets_velocity_then_settles(tmp_path: Path) -> None:
    out = tmp_path / "PLAN.csv"
    res = run_plan("--steps", "3", "--push", "0.05,-0.04", "--at", "1.2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    _, rows = read_csv(out)
    data = numeric(rows, 8)
    k = round(1.2 / 1e-3)
    assert data[k, 0] == pytest.approx(1.2)
    # velocity offset at T (beyond what one tick of the nominal motion changes)
    dv = data[k, 4:6] - data[k - 1, 4:6]
    assert dv == pytest.approx([0.05, -0.04], abs=5e-3)
    assert np.all(np.isfinite(data))
    assert data[-1, 4:6] == pytest.approx([0.0, 0.0], abs=1e-9)
    # away from the push instant the dynamics still hold
    check_lipm(data[k + 1 :], 1e-3, math.sqrt(GRAVITY / 0.87))


def test_config_and_dt_are_used(tmp_path: Path) -> None:
    cfg = tmp_path / "planner.yaml"
    cfg.write_text(
        "planner_node:\n  ros__parameters:\n"
        "    gait: {step_length: 0.25, com_height: 0.8}\n"
        "    swing: {height: 0.05}\n"  # another component's section: ignored
    )
    out, steps = tmp_path / "PLAN.csv", tmp_path / "STEPS.csv"
    res = run_plan(
        "--config", str(cfg), "--steps", "2", "--dt", "0.002", "--out", str(out),
        "--footsteps-out", str(steps),
    )
    assert res.returncode == 0, res.stderr
    _, rows = read_csv(out)
    data = numeric(rows, 8)
    assert np.allclose(np.diff(data[:, 0]), 0.002, atol=1e-9)
    assert np.all(data[:, 3] == pytest.approx(0.8))
    check_lipm(data, 0.002, math.sqrt(GRAVITY / 0.8))
    _, s_rows = read_csv(steps)
    assert float(s_rows[2][3]) == pytest.approx(0.25)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--steps", "0"], "--steps = 0"),
        (["--dt", "0"], "--dt = 0.0"),
        (["--dt", "nan"], "--dt = nan"),
        (["--push", "0.1,x", "--at", "1"], "0.1,x"),
        (["--push", "0.1,0.1"], "--push/--at"),
        (["--push", "0.1,0.1", "--at", "-1"], "--at = -1.0"),
        (["--push", "0.1,0.1", "--at", "99"], "after the end of the walk"),
    ],
)
def test_bad_arguments_exit_2_naming_the_value(
    tmp_path: Path, args: list[str], needle: str
) -> None:
    res = run_plan(*args, "--out", str(tmp_path / "x.csv"))
    assert res.returncode == 2
    assert needle in res.stderr
    assert not (tmp_path / "x.csv").exists()


def test_bad_config_value_exits_2_naming_the_key(tmp_path: Path) -> None:
    cfg = tmp_path / "planner.yaml"
    cfg.write_text("planner_node:\n  ros__parameters:\n    gait: {n_steps_ahead: 0}\n")
    res = run_plan("--config", str(cfg), "--out", str(tmp_path / "x.csv"))
    assert res.returncode == 2
    assert "gait.n_steps_ahead = 0" in res.stderr
