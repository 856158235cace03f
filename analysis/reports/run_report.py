"""Figures a user looks at first after a run: ``kiteguard report RUN_DIR``.

Reads ``RUN_DIR/summary.json`` and the run's CSV and writes PNGs beside them:
the 3-D flight path with the tether (straight lines from the ground station at a
few instants; the CSV holds no tether shape), the tether force with its set
point, reel speed and mechanical power, and the flight mode. Plots use the
wind frame's intuition: altitude up (-z_O), north and east as in frame O.
Only signals present in the CSV are plotted; a figure without any is skipped.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..figures import figure, save

TETHER_LINES = 8  # tether drawn at this many instants of the run


def _columns(csv: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(csv, delimiter=",", names=True, deletechars="")
    return {name: np.atleast_1d(data[name]) for name in data.dtype.names}


def _flight_path(cols: dict[str, np.ndarray], out: Path) -> Path | None:
    names = [f"aircraft.position_O_{a}" for a in "xyz"]
    if not all(n in cols for n in names):
        return None
    north, east, down = (cols[n] for n in names)
    fig = figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(north, east, -down, lw=1.0, label="aircraft")
    for i in np.linspace(0, len(north) - 1, TETHER_LINES).astype(int):
        ax.plot([0.0, north[i]], [0.0, east[i]], [0.0, -down[i]], color="0.6", lw=0.6)
    ax.scatter([0.0], [0.0], [0.0], color="k", marker="^", label="ground station")
    # equal scales on all axes, so the geometry is not distorted
    points = np.column_stack([np.append(north, 0.0), np.append(east, 0.0),
                              np.append(-down, 0.0)])
    centre = 0.5 * (points.max(axis=0) + points.min(axis=0))
    half = 0.5 * np.ptp(points, axis=0).max()
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(centre[2] - half, 0.0), centre[2] + half)
    ax.set_xlabel("north x_O (m)")
    ax.set_ylabel("east y_O (m)")
    ax.set_zlabel("altitude -z_O (m)")
    ax.legend(loc="upper left")
    fig.tight_layout()
    return save(fig, out / "flight_path.png")


def _series(cols: dict[str, np.ndarray], out: Path, name: str,
            panels: list[list[tuple[str, str, float]]], ylabels: list[str]) -> Path | None:
    """One figure with a panel per list of (column, label, scale) series over time."""
    present = [[s for s in panel if s[0] in cols] for panel in panels]
    if not any(present):
        return None
    fig = figure(figsize=(8, 2.6 * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    for ax, series, ylabel in zip(axes[:, 0], present, ylabels, strict=True):
        for column, label, scale in series:
            ax.plot(cols["time"], scale * cols[column], lw=1.0, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
        if len(series) > 1:
            ax.legend(loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return save(fig, out / name)


def report(run_dir: str | Path) -> list[Path]:
    """Write the figures of the run in ``run_dir``; return their paths."""
    run_dir = Path(run_dir)
    summary_file = run_dir / "summary.json"
    if not summary_file.is_file():
        raise FileNotFoundError(f"{run_dir}: no summary.json (not a run directory)")
    summary = json.loads(summary_file.read_text())
    csv = run_dir / Path(summary.get("csv", f"{summary['scenario']}.csv")).name
    cols = _columns(csv)
    figures = [
        _flight_path(cols, run_dir),
        _series(cols, run_dir, "tether_force.png",
                [[("tether_winch.force_ground", "F_t at the ground", 1.0),
                  ("controller.tether_force_set", "set point F_set", 1.0)]],
                ["tether force (N)"]),
        _series(cols, run_dir, "winch.png",
                [[("tether_winch.reel_speed", "reel speed", 1.0)],
                 [("tether_winch.mechanical_power", "mechanical power", 1e-3)]],
                ["reel speed (m/s)", "power (kW)"]),
        _series(cols, run_dir, "flight_mode.png",
                [[("controller.flight_mode", "flight mode", 1.0)]],
                ["mode (0 launch, 1 traction, 2 to retraction,\n3 retraction, 4 to traction)"]),
    ]
    return [f for f in figures if f is not None]
