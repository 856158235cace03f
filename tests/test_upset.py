"""The upset definition: g and the first upset time of every kind, the scenario key, a real run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiteguard.analysis.awe import TETHER_RUPTURE
from kiteguard.analysis.prediction import segmentation as sg
from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.scenario import load_scenario
from kiteguard.orchestrator.upset import Upset

T = np.arange(0.0, 10.0 + 1e-9, 0.1)  # 101 rows at 10 Hz


def pulse(start: float, stop: float, low: float = 0.0, high: float = 10.0) -> np.ndarray:
    """``high`` on [start, stop], ``low`` elsewhere."""
    return np.where((T >= start - 1e-9) & (T <= stop + 1e-9), high, low)


def test_without_hold_g_is_the_maximum_and_the_upset_its_first_crossing() -> None:
    x = np.sin(T)
    upset = Upset("a.x", 0.9)
    assert upset.g(T, x) == pytest.approx(x.max()) and upset.threshold == 0.9
    assert upset.first_index(T, x) == int(np.flatnonzero(x > 0.9)[0])
    assert Upset("a.x", 1.5).first_index(T, x) is None


def test_below_is_above_of_the_negated_signal() -> None:
    x = 5.0 - pulse(2.0, 3.0, 0.0, 4.0)  # falls to 1 on [2, 3]
    upset = Upset("a.x", 2.0, below=True)
    assert upset.threshold == -2.0 and upset.g(T, x) == pytest.approx(-1.0)
    assert upset.g(T, x) >= upset.threshold and T[upset.first_index(T, x)] == pytest.approx(2.0)
    assert Upset("a.x", 0.5, below=True).g(T, x) < -0.5  # never below 0.5


def test_a_hold_needs_the_whole_span_beyond_the_limit() -> None:
    x = pulse(2.0, 2.9) + pulse(5.0, 6.0)  # beyond for 0.9 s, then for 1.0 s
    held = Upset("a.x", 5.0, hold=1.0)
    assert held.g(T, x) == 10.0
    assert T[held.first_index(T, x)] == pytest.approx(6.0)  # when the hold completes
    assert Upset("a.x", 5.0, hold=1.1).g(T, x) == 0.0  # no 1.1 s span: the level held is 0
    # g is the highest level held for the whole span: a ramp held 1 s peaks 1 s back
    ramp = np.minimum(T, 10.0 - T)  # peak 5 at 5 s
    assert Upset("a.x", 0.0, hold=1.0).g(T, ramp) == pytest.approx(4.5)


def test_non_finite_samples_break_a_hold_and_an_empty_signal_has_no_g() -> None:
    x = pulse(2.0, 4.0)
    x[30] = math.nan  # 3.0 s
    assert Upset("a.x", 5.0, hold=1.0).g(T, x) == 0.0
    assert Upset("a.x", 5.0, hold=0.9).g(T, x) == 10.0  # 3.1 .. 4.0 s
    assert math.isnan(Upset("a.x", 5.0).g(T, np.full_like(T, math.nan)))
    # a run shorter than the hold: the lowest level of the run
    assert Upset("a.x", 5.0, hold=20.0).g(T, x) == 0.0


def test_json_round_trip_and_description() -> None:
    for upset in (TETHER_RUPTURE, Upset("aircraft.alpha", 0.157, hold=1.0),
                  Upset("aircraft.airspeed", 12.0, below=True, hold=0.5)):
        assert Upset.from_json(upset.to_json()) == upset
    assert TETHER_RUPTURE.to_json() == {"signal": "tether_winch.force_kite", "above": 2000.0}
    assert Upset("aircraft.alpha", 0.157, hold=1.0).describe() == (
        "aircraft.alpha above 0.157 for 1 s")


def test_scenario_key_sets_every_field_and_refuses_both_senses() -> None:
    assert load_scenario("nominal").upset is None  # no key: the study's default (AWE layer's)
    s = load_scenario("project", ["upset={signal: aircraft.alpha, above: 0.157, for: 1.5}"])
    assert s.upset == Upset("aircraft.alpha", 0.157, hold=1.5)
    s = load_scenario("project", ["upset={signal: aircraft.airspeed, below: 12}"])
    assert s.upset == Upset("aircraft.airspeed", 12.0, below=True)
    with pytest.raises(ScenarioError, match="upset"):
        load_scenario("project", ["upset={signal: aircraft.alpha, above: 1, below: 0}"])
    with pytest.raises(ScenarioError, match="upset"):
        load_scenario("project", ["upset={signal: aircraft.alpha, above: 1, for: -1}"])


def test_segmentation_labels_from_the_hold_completion() -> None:
    t = np.arange(0.0, 20.0 + 1e-9, 0.1)
    alpha = np.where((t >= 12.0 - 1e-9) & (t <= 14.0 + 1e-9), 0.2, 0.05)
    cols = {"time": t, "aircraft.alpha": alpha, "x": np.sin(t)}
    one = sg.Signal("x", lambda c: np.asarray(c["x"]))
    seg = sg.Segmentation(window=2.0, window_shift=1.0,
                          upset=Upset("aircraft.alpha", 0.157, hold=1.0))
    _, labels, ends = sg.segment_run(cols, seg, [one])
    assert labels[0] == -1 and ends[0] == pytest.approx(13.0 - seg.reaction_shift)
    assert (labels[1:] == 1).all()


def test_a_real_run_rates_the_scenario_upset() -> None:
    """AWEModel's g is the scenario's upset measure of the logged signal."""
    from kiteguard.analysis.runs.executors import AWEModel
    from kiteguard.analysis.runs.outcomes import Sample
    from kiteguard.orchestrator.master import System

    overrides = ("stop_time=20", "upset={signal: aircraft.alpha, above: 0.05, for: 2.0}")
    model = AWEModel("nominal", overrides)
    outcome = model.build()(Sample(seed=4))
    result = System(load_scenario("nominal", list(overrides)), execution="in_process").run(seed=4)
    alpha = result.signal("aircraft.alpha")
    expected = Upset("aircraft.alpha", 0.05, hold=2.0).g(result.time, alpha)
    assert outcome.g == expected and expected < alpha.max()
