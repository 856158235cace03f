"""The run data a study keeps: the declared signals of a run, as a gzip-compressed CSV.

A full result CSV of one 160 s pumping cycle (every signal, 17 digits) is
about 3 MB; a study of 3e4 cycles would need 90 GB. A study keeps only the
signals it declares (default :data:`KEPT_SIGNALS`: what steps B and C read)
with :data:`DIGITS` significant digits, gzip-compressed: still a CSV with a
``time`` column that any tool reads (``pandas.read_csv``, ``numpy.loadtxt``,
``zcat``). The run itself is reproduced bit for bit from its stored theta, so
the kept data need not be exact to the last bit.
"""

from __future__ import annotations

import gzip
import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

KEPT_SIGNALS: tuple[str, ...] = (
    # step B: the predictor's on-board signals (analysis/prediction/segmentation.py DEFAULT_SIGNALS)
    "wind.wind_O_x", "wind.wind_O_y", "wind.wind_O_z", "wind.wind_direction",
    "aircraft.a_z_tau", "aircraft.alpha", "controller.path_error",
    # F_t at the aircraft and the ground tension, the set point and the pumping cycle
    "tether_winch.force_kite", "tether_winch.force_ground", "controller.tether_force_set",
    "controller.flight_mode", "controller.cycle_count",
    "tether_winch.reel_speed", "tether_winch.mechanical_power",
    # the rupture mechanism (analysis/reports/mechanism.py): the winch's bang-bang, the airspeed
    "tether_winch.winch_acceleration", "aircraft.airspeed",
    # step C: the predictor's flag, when a monitor flies
    "monitor.upset_flag",
)
"""What a study keeps unless it declares its own list (signals a run lacks are left out)."""

DIGITS = 9  # significant digits: far below the models' accuracy, a third smaller than 17
COMPRESSION = 1
"""gzip level: 1 compresses a kept paper cycle (1230 rows) in 3.5 ms, level 9 (gzip's
default) in 22 ms for a file 6 % smaller; at 9 the compression was a third of a keep-all
study's wall time (``tests/benchmarks/bench_rundata_write.py``)."""


def select(columns: Sequence[str], data: np.ndarray, signals: Sequence[str] | None,
           also: Sequence[str] = ()) -> tuple[list[str], np.ndarray]:
    """The kept columns of a run's logged ``data`` (rows x ``columns``).

    ``signals`` None keeps :data:`KEPT_SIGNALS` and ``also`` (the study's upset signal),
    those the run has; a declared list must be found in full, and ``["all"]`` keeps
    every logged column.
    """
    index = {c: i for i, c in enumerate(columns)}
    if signals is not None and list(signals) == ["all"]:
        return list(columns), data
    wanted = tuple(dict.fromkeys((*KEPT_SIGNALS, *also) if signals is None else signals))
    names, parts = [], []
    for name in wanted:
        if name in index:
            parts.append(data[:, index[name]])
        elif signals is None:
            continue
        else:
            raise ValueError(f"declared signal {name!r} is not logged by the scenario "
                             f"(logged: {', '.join(columns)})")
        names.append(name)
    return names, (np.column_stack(parts) if parts else np.zeros((len(data), 0)))


def text(time: np.ndarray, names: Sequence[str], data: np.ndarray) -> bytes:
    """``time`` and the columns as CSV text with a header row, :data:`DIGITS` digits."""
    out = io.StringIO()
    np.savetxt(out, np.column_stack([time, data]) if len(time) else
               np.zeros((0, len(names) + 1)), delimiter=",", fmt=f"%.{DIGITS}g",
               header=",".join(["time", *names]), comments="")
    return out.getvalue().encode()


def write(path: Path, time: np.ndarray, names: Sequence[str], data: np.ndarray) -> None:
    """Write ``time`` and the columns as ``path`` (a ``.csv.gz``), atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=COMPRESSION,
                                                mtime=0) as f:
        f.write(text(time, names, data))
    os.replace(tmp, path)
