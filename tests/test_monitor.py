"""The monitor's threshold predictor on the role arrays: score and layout."""

from __future__ import annotations

import pytest

from kiteguard.fmus.common.vehicle import LAUNCH, RETRACTION, TO_RETRACTION, TO_TRACTION, TRACTION
from kiteguard.fmus.monitor import model as monitor_model
from kiteguard.fmus.monitor.model import Monitor


@pytest.mark.parametrize("mode", [TRACTION, TO_RETRACTION, TO_TRACTION])
def test_threshold_refers_to_the_traction_set_point_on_the_figure_of_eight(mode: int) -> None:
    """F_t > (1 + q) F_set,traction: the current set point (10 N in the avoidance) is ignored."""
    monitor = Monitor()
    monitor.margin, monitor.force_set_traction = 0.1, 1600.0
    monitor.tether_force_set, monitor.tether_force_kite = 10.0, 1700.0  # avoidance set point
    monitor.flight_mode = mode
    monitor.initialize()
    assert monitor.upset_score == pytest.approx(1700.0 / 1760.0 - 1.0)
    assert not monitor.upset_flag
    monitor.tether_force_kite = 1800.0
    monitor.step(0.0, 0.01)
    assert monitor.upset_score == pytest.approx(1800.0 / 1760.0 - 1.0) and monitor.upset_flag


@pytest.mark.parametrize("mode", [LAUNCH, RETRACTION])
def test_threshold_predictor_is_quiet_in_launch_and_retraction(mode: int) -> None:
    monitor = Monitor()
    monitor.tether_force_kite, monitor.flight_mode = 5000.0, mode
    monitor.initialize()
    assert monitor.upset_score == -1.0 and not monitor.upset_flag
    monitor.flight_mode = TRACTION
    monitor.step(0.0, 0.01)
    assert monitor.upset_score == pytest.approx(5000.0 / 1760.0 - 1.0) and monitor.upset_flag


def test_kernel_reads_and_writes_the_role_arrays_in_contract_order() -> None:
    inputs = {monitor_model.IN_WIND: ("wind_O_x", "wind_O_y", "wind_O_z"),
              monitor_model.IN_DIRECTION: ("wind_direction",),
              monitor_model.IN_FORCE: ("tether_force_kite",),
              monitor_model.IN_FORCE_SET: ("tether_force_set",),
              monitor_model.IN_MODE: ("flight_mode",)}
    outputs = {monitor_model.OUT_FLAG: ("upset_flag",), monitor_model.OUT_SCORE: ("upset_score",)}
    for layout, names in ((inputs, Monitor.INPUTS), (outputs, Monitor.OUTPUTS)):
        for start, block in layout.items():
            assert names[start:start + len(block)] == block


def test_extrapolating_threshold_warns_of_a_fast_rise_by_its_lead_time() -> None:
    """F_t rising at 500 N/s: above F_set,traction (1600 N) and with a lead time of 0.4 s the
    rule sees F_t + 0.4 s x the filtered rate (first order, 10 rad/s), below it F_t; lead
    time 0 is the paper's rule, bit for bit."""
    import math

    h, slope, threshold = 0.01, 500.0, (1.0 + 0.1) * 1600.0
    monitors = []
    for lead in (0.0, 0.4):
        m = Monitor()
        m.margin, m.force_set_traction, m.lead_time, m.rate_bandwidth = 0.1, 1600.0, lead, 10.0
        m.flight_mode, m.tether_force_kite = TRACTION, 1000.0
        m.initialize()
        monitors.append(m)
    first = {}
    for k in range(1, 201):  # 2 s: 1000 -> 2000 N
        f = 1000.0 + slope * k * h
        for m in monitors:
            m.tether_force_kite = f
            m.step((k - 1) * h, h)
            if m.upset_flag:
                first.setdefault(m.lead_time, k * h)
        paper, lead = monitors
        assert paper.upset_score == f / threshold - 1.0
        rate = slope * (1.0 - math.exp(-10.0 * k * h))  # the discrete filter's exact response
        expected = f + 0.4 * rate if f > 1600.0 else f
        assert lead.upset_score == pytest.approx(expected / threshold - 1.0, rel=1e-12)
    # F_t passes 1760 N after 1.52 s; the extrapolation fires as soon as it passes 1600 N
    # (1.2 s), since it is heading past 1760 N within 0.4 s
    assert 1.52 <= first[0.0] <= 1.53 and 1.2 <= first[0.4] <= 1.21


def test_a_shadow_scores_as_the_monitor_but_never_raises_the_flag() -> None:
    """Shadow mode: the same score at every step, the flag always clear (step C's shortcut
    reads where the predictor would have alarmed off a flight it does not change)."""
    live, shadow = Monitor(), Monitor()
    shadow.shadow = True
    for m in (live, shadow):
        m.margin, m.force_set_traction = 0.1, 1600.0
        m.flight_mode, m.tether_force_kite = TRACTION, 1500.0
        m.initialize()
    scores = []
    for force in (1500.0, 1800.0, 1900.0, 1700.0):
        for m in (live, shadow):
            m.tether_force_kite = force
            m.step(0.0, 0.01)
        assert shadow.upset_score == live.upset_score
        assert not shadow.upset_flag and live.upset_flag == (live.upset_score > 0.0)
        scores.append(live.upset_score)
    assert sum(s > 0.0 for s in scores) == 2  # 1800 and 1900 N break 1.1 x 1600 N
