"""Cut result CSVs into labelled windows (paper Sec. "Upset Condition Prediction").

A run with an upset (its study's :class:`~kiteguard.orchestrator.upset.Upset`; by
default the tether force at the aircraft above 2 kN) is cut
backwards from (first upset time - Delta T_r): the first window ends there
and is labelled upset (y = -1); every earlier window, each shifted back by
Delta T_s, is nominal (y = +1). A run without an upset is cut backwards from
its last sample, all windows nominal. Windows overlap when Delta T_s is
shorter than the window and lie wholly inside the run.

All times must be whole multiples of the logging interval so windows are
exact sample ranges: a window ending at sample e holds samples
e - n + 1 .. e, n = window / dt.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from kiteguard.fmus.monitor.svm import wind_w as wind_in_w
from kiteguard.orchestrator.upset import Upset

from ..awe import REACTION_SHIFT, TETHER_RUPTURE

Columns = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Signal:
    """A named signal computed from a run's columns (``role.variable`` -> array)."""

    name: str
    compute: Callable[[Columns], np.ndarray]


def column(name: str, source: str) -> Signal:
    """Signal that is one CSV column as it is."""
    return Signal(name, lambda cols: np.asarray(cols[source], dtype=float))


def wind_w(name: str, axis: int, prefix: str = "wind.") -> Signal:
    """Wind component ``axis`` (0, 1, 2 = x, y, z) in frame W from the O-frame wind.

    W: x downwind, z up (the path frame of the controller); the rotation is the monitor's
    own (:func:`kiteguard.fmus.monitor.svm.wind_w`), so training and the online
    predictor see the same signal.
    """

    def compute(cols: Columns) -> np.ndarray:
        return wind_in_w(*(cols[f"{prefix}wind_O_{k}"] for k in "xyz"),
                         cols[f"{prefix}wind_direction"])[axis]

    return Signal(name, compute)


DEFAULT_SIGNALS: tuple[Signal, ...] = (
    wind_w("v_w_x", 0), wind_w("v_w_y", 1), wind_w("v_w_z", 2),
    column("a_z_tau", "aircraft.a_z_tau"),
    column("F_t", "tether_winch.force_kite"),
    column("alpha", "aircraft.alpha"),
    column("e_p", "controller.path_error"),
)
"""The paper's on-board signals: wind in W, radial acceleration, tether force, alpha, e_p."""


@dataclass(frozen=True)
class Segmentation:
    """Window length, reaction shift Delta T_r, window shift Delta T_s (s) and the upset test."""

    window: float = 5.0
    reaction_shift: float = REACTION_SHIFT
    window_shift: float = 0.2
    upset: Upset = TETHER_RUPTURE


def study_upset(folder: str | Path) -> Upset | None:
    """The upset a study in ``folder`` counted, None if it is no study.

    A subset simulation (``summary.json``) records it under ``problem``, a Monte Carlo
    campaign (``campaign.json``) at the top: ``upset`` (the scenario key) and
    ``threshold`` (the g it was rated at, which sets the limit). Studies made before
    kiteguard recorded ``upset`` give only a ``signal``: its maximum above the threshold.
    Step B labels a study's runs by the same rule its estimate used.
    """
    folder = Path(folder)
    for name, record_of in (("summary.json", lambda d: d.get("problem") or {}),
                            ("campaign.json", lambda d: d)):
        if (folder / name).is_file():
            data = json.loads((folder / name).read_text())
            record, threshold = record_of(data), data.get("threshold")
            if record.get("signal") is None or threshold is None:
                raise ValueError(f"{folder / name}: the study names no upset signal and limit "
                                 "(made before kiteguard recorded them); give them with "
                                 "--upset-signal and --upset-limit")
            upset = (Upset.from_json(record["upset"]) if "upset" in record
                     else Upset(str(record["signal"]), float(threshold)))
            return replace(upset, limit=-float(threshold) if upset.below else float(threshold))
    return None


@dataclass
class Segments:
    """Labelled windows: per signal (n_windows, window_len), labels -1 upset / +1 nominal.

    ``run`` is the index of the run each window came from (for grouped CV),
    ``end_time`` the time of each window's last sample.
    """

    windows: dict[str, np.ndarray]
    labels: np.ndarray
    run: np.ndarray
    end_time: np.ndarray
    sample_rate: float


def _samples(duration: float, dt: float, what: str) -> int:
    """``duration`` in whole samples of ``dt``; error if it is not a multiple."""
    k = round(duration / dt)
    if abs(k * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"{what} {duration} s is not a multiple of the logging interval {dt} s")
    return k


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a result CSV (``kiteguard run``, or a study's ``.csv.gz``) by header name."""
    with (gzip.open(path, "rt") if str(path).endswith(".gz") else open(path)) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def segment_run(cols: Columns, seg: Segmentation = Segmentation(),
                signals: Sequence[Signal] = DEFAULT_SIGNALS
                ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Windows per signal, labels and end times of one run.

    Returns an empty set of windows when the run (or the part before the
    upset minus Delta T_r) is shorter than one window.
    """
    time = np.asarray(cols["time"], dtype=float)
    if len(time) < 2:
        raise ValueError("a run needs at least two samples")
    dt = (time[-1] - time[0]) / (len(time) - 1)
    if np.max(np.abs(np.diff(time) - dt)) > 1e-9 * max(1.0, dt):
        raise ValueError("time column is not uniformly sampled")
    n = _samples(seg.window, dt, "window")
    shift = _samples(seg.window_shift, dt, "window shift")
    reaction = _samples(seg.reaction_shift, dt, "reaction shift")
    if n < 1 or shift < 1:
        raise ValueError("window and window shift must be at least one sample")

    first = seg.upset.first_index(time, np.asarray(cols[seg.upset.signal]))
    last = len(time) - 1 if first is None else first - reaction
    ends = np.arange(last, n - 2, -shift)  # end index e needs e - n + 1 >= 0
    labels = np.ones(len(ends), dtype=int)
    if first is not None and len(ends):
        labels[0] = -1
    starts = ends - n + 1
    idx = starts[:, None] + np.arange(n)[None, :]
    windows = {s.name: s.compute(cols)[idx] for s in signals}
    return windows, labels, time[ends]


def segment_runs(runs: Sequence[str | Path | Columns], seg: Segmentation = Segmentation(),
                 signals: Sequence[Signal] = DEFAULT_SIGNALS) -> Segments:
    """Segment many runs (CSV paths or column mappings) into one labelled set."""
    parts = []
    rate = None
    for i, run in enumerate(runs):
        cols = read_csv(run) if isinstance(run, (str, Path)) else run
        time = np.asarray(cols["time"], dtype=float)
        this_rate = (len(time) - 1) / (time[-1] - time[0])
        if rate is not None and abs(this_rate - rate) > 1e-9 * rate:
            raise ValueError(f"run {i} logs at {this_rate} Hz, the others at {rate} Hz")
        rate = this_rate
        parts.append((i, *segment_run(cols, seg, signals)))
    if rate is None:
        raise ValueError("no runs given")
    return Segments(
        windows={s.name: np.concatenate([p[1][s.name] for p in parts]) for s in signals},
        labels=np.concatenate([p[2] for p in parts]),
        run=np.concatenate([np.full(len(p[2]), p[0]) for p in parts]),
        end_time=np.concatenate([p[3] for p in parts]),
        sample_rate=rate,
    )
