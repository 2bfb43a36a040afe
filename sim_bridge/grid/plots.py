"""Figures and tables of the grid results: survival table, heat map, polar envelopes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.grid.store import CaseStatus

ARMS = ((False, "off"), (True, "on"))  # reactive flag, label


def _ok(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("status", CaseStatus.OK.value) == CaseStatus.OK.value]


def survival_table(rows: Sequence[Mapping[str, Any]], gaits: Sequence[str]) -> str:
    """Markdown: per gait and arm, cases standing / cases run, and the errors."""
    lines = [
        "| gait | reactive | survived | rate | mean time to recover [s] | errors |",
        "|---|---|---|---|---|---|",
    ]
    for gait in gaits:
        for reactive, arm in ARMS:
            mine = [r for r in rows if r.get("gait") == gait and r.get("reactive") == reactive]
            ok = _ok(mine)
            stood = [r for r in ok if not r["fell"]]
            recover = [
                float(r["time_to_recover"]) for r in stood if r["time_to_recover"] is not None
            ]
            rate = f"{100.0 * len(stood) / len(ok):.0f} %" if ok else "-"
            mean = f"{np.mean(recover):.2f}" if recover else "-"
            lines.append(
                f"| {gait} | {arm} | {len(stood)} / {len(ok)} | {rate} | {mean} "
                f"| {len(mine) - len(ok)} |"
            )
    return "\n".join(lines)


def _axes_values(rows: Sequence[Mapping[str, Any]]) -> tuple[list[float], list[str]]:
    azimuths = sorted({float(r["azimuth_deg"]) for r in rows})
    phases: list[str] = []
    for r in sorted(rows, key=lambda r: float(r["impact_time"])):
        if r["phase"] not in phases:
            phases.append(str(r["phase"]))
    return azimuths, phases


def heat_map(rows: Sequence[Mapping[str, Any]], gaits: Sequence[str], path: Path) -> Path:
    """Direction × moment, one panel per gait and arm: green stands, red falls, grey error.

    Each standing cell shows the time to recover [s] ("-": still not steady at the end).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap(["#d62728", "#2ca02c", "#999999"])  # fell, stands, error
    fig, axes = plt.subplots(len(gaits), 2, figsize=(12, 3.2 * len(gaits) + 0.6), squeeze=False)
    for i, gait in enumerate(gaits):
        mine = [r for r in rows if r.get("gait") == gait]
        for j, (reactive, arm) in enumerate(ARMS):
            ax = axes[i][j]
            cells = [r for r in mine if r.get("reactive") == reactive]
            if not cells:
                ax.set_axis_off()
                continue
            azimuths, phases = _axes_values(cells)
            grid = np.full((len(phases), len(azimuths)), np.nan)
            for r in cells:
                y, x = phases.index(str(r["phase"])), azimuths.index(float(r["azimuth_deg"]))
                if r.get("status", CaseStatus.OK.value) != CaseStatus.OK.value:
                    grid[y, x] = 2
                    continue
                grid[y, x] = 0 if r["fell"] else 1
                if not r["fell"]:
                    ttr = r.get("time_to_recover")
                    text = "-" if ttr is None else f"{float(ttr):.1f}"
                    ax.text(x, y, text, ha="center", va="center", fontsize=7)
            ax.imshow(grid, cmap=cmap, vmin=0, vmax=2, aspect="auto", origin="lower")
            ax.set_xticks(range(len(azimuths)), [f"{a:g}" for a in azimuths], fontsize=7)
            ax.set_yticks(range(len(phases)), phases, fontsize=7)
            ax.set_xlabel("bob comes from azimuth [deg] (0 front, 90 left)", fontsize=8)
            ax.set_ylabel("moment of the step cycle", fontsize=8)
            ok = _ok(cells)
            stood = sum(1 for r in ok if not r["fell"])
            ax.set_title(f"{gait}, reactive {arm}: {stood}/{len(ok)} stand", fontsize=9)
    fig.suptitle("push survival (green: stands, number = time to recover [s]; red: falls)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def envelope_polar(cells: Sequence[Mapping[str, Any]], gaits: Sequence[str], path: Path) -> Path:
    """Per gait a polar plot of the largest survived Δv [m/s]: one curve per arm and moment.

    ``cells``: rows of ``envelope --model mujoco`` (``gait``, ``phase``, ``azimuth_deg``,
    ``reactive``, ``dv``, ``lipm``); the ideal-LIPM figures are dashed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(5.5 * len(gaits), 5.5))
    for g, gait in enumerate(gaits):
        ax = fig.add_subplot(1, len(gaits), g + 1, projection="polar")
        mine = [c for c in cells if c["gait"] == gait]
        phases = sorted({str(c["phase"]) for c in mine})
        colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(phases), 1)))
        for p, phase in enumerate(phases):
            for reactive, arm in ARMS:
                pts = sorted(
                    (c for c in mine if c["phase"] == phase and c["reactive"] == reactive),
                    key=lambda c: float(c["azimuth_deg"]),
                )
                if not pts:
                    continue
                # plotted along the push direction (the bob comes from azimuth, pushes away)
                th = [math.radians(float(c["azimuth_deg"]) + 180.0) for c in pts]
                dv = [np.nan if c["dv"] is None else float(c["dv"]) for c in pts]
                style = "-o" if reactive else ":s"
                ax.plot(
                    [*th, th[0]],
                    [*dv, dv[0]],
                    style,
                    color=colors[p],
                    markersize=3,
                    label=f"{phase} {arm}",
                )
            lipm = sorted(
                (c for c in mine if c["phase"] == phase and c["reactive"] and c.get("lipm")),
                key=lambda c: float(c["azimuth_deg"]),
            )
            if lipm:
                th = [math.radians(float(c["azimuth_deg"]) + 180.0) for c in lipm]
                dv = [float(c["lipm"]["reactive"]) for c in lipm]
                ax.plot(
                    [*th, th[0]],
                    [*dv, dv[0]],
                    "--",
                    color=colors[p],
                    linewidth=1,
                    label=f"{phase} LIPM",
                )
        ax.set_title(f"{gait}: largest survived |dv| [m/s]\n(direction of the push)", fontsize=9)
        ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.35), fontsize=6, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
