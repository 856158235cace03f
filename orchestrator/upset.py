"""What a study counts as an upset: a logged signal beyond a limit, for at least a time.

One definition serves every step (the scenario key ``upset``): the g of a subset
simulation and the failures of a campaign (step A), the time a run is labelled upset
from (step B), and the miss of an evaluation (step C). A scenario without the key states
none; the study applies its application's default (the AWE layer's tether rupture,
:data:`kiteguard.analysis.awe.TETHER_RUPTURE`).

``g`` is continuous, so subset simulation has a gradient to climb: for ``hold`` = 0
it is the run's maximum of s = +signal (``above``) or -signal (``below``); for a hold
time T it is the largest level s stays at or above over T without a break (the
maximum over the run of the minimum of s over every span of T). The upset happens
when g reaches the threshold, +limit (``above``) or -limit (``below``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Upset:
    """``signal`` ('role.variable') beyond ``limit`` (its unit) for at least ``hold`` s."""

    signal: str
    limit: float
    below: bool = False  # the upset is the signal falling below the limit
    hold: float = 0.0  # s the signal must stay beyond the limit

    @property
    def threshold(self) -> float:
        """The g at and above which a run is an upset."""
        return -self.limit if self.below else self.limit

    def severity(self, time: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Per logged row, the level s held over the last ``hold`` s (-inf before that).

        Non-finite samples break a hold. ``time`` must be uniformly sampled when
        ``hold`` > 0.
        """
        s = -np.asarray(values, dtype=float) if self.below else np.asarray(values, dtype=float)
        s = np.where(np.isfinite(s), s, -np.inf)
        k = self._rows(time)
        if k <= 1:
            return s
        held = np.full(s.shape, -np.inf)
        if len(s) >= k:
            held[k - 1:] = np.lib.stride_tricks.sliding_window_view(s, k).min(axis=1)
        return held

    def g(self, time: np.ndarray, values: np.ndarray) -> float:
        """The run's g: nan if no sample is finite; the lowest s of a run shorter than a hold."""
        values = np.asarray(values, dtype=float)
        finite = np.isfinite(values)
        if not finite.any():
            return math.nan
        held = self.severity(time, values)
        if np.isfinite(held).any():
            return float(held.max())
        return float((-values if self.below else values)[finite].min())

    def first_index(self, time: np.ndarray, values: np.ndarray) -> int | None:
        """Row at which the upset has happened first (the hold completed), None if never."""
        beyond = np.flatnonzero(self.severity(time, values) > self.threshold)
        return int(beyond[0]) if beyond.size else None

    def _rows(self, time: np.ndarray) -> int:
        """Rows spanning ``hold``: the hold's samples, its first and last included."""
        if self.hold <= 0:
            return 1
        t = np.asarray(time, dtype=float)
        if len(t) < 2:
            return len(t) + 1  # too short for any hold
        dt = (t[-1] - t[0]) / (len(t) - 1)
        return int(round(self.hold / dt)) + 1

    def describe(self) -> str:
        """E.g. ``aircraft.alpha above 0.157 for 1 s``."""
        hold = f" for {self.hold:g} s" if self.hold > 0 else ""
        return f"{self.signal} {'below' if self.below else 'above'} {self.limit:g}{hold}"

    def to_json(self) -> dict[str, Any]:
        """The scenario key's form: ``{signal, above | below[, for]}``."""
        out: dict[str, Any] = {"signal": self.signal,
                               "below" if self.below else "above": self.limit}
        if self.hold > 0:
            out["for"] = self.hold
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Upset:
        """The inverse of :meth:`to_json` (the scenario key, already validated)."""
        below = "below" in data
        return cls(str(data["signal"]), float(data["below" if below else "above"]), below,
                   float(data.get("for", 0.0)))
