"""Segmentation and labelling on hand-made runs with known upset times."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kiteguard.analysis.awe import TETHER_RUPTURE
from kiteguard.analysis.prediction import segmentation as sg

DT = 0.1


def make_run(duration: float, upset_at: float | None, xi: float = 0.3) -> dict[str, np.ndarray]:
    """A run at 10 Hz whose signals encode the sample index; force jumps to 2.5 kN at upset."""
    n = round(duration / DT) + 1
    k = np.arange(n, dtype=float)
    force = np.full(n, 1600.0)
    if upset_at is not None:
        force[k >= round(upset_at / DT)] = 2500.0
    return {
        "time": k * DT,
        "wind.wind_O_x": 3.0 + 0 * k, "wind.wind_O_y": 4.0 + 0 * k, "wind.wind_O_z": 0.5 + 0 * k,
        "wind.wind_direction": np.full(n, xi),
        "aircraft.a_z_tau": k, "tether_winch.force_kite": force, "aircraft.alpha": -k,
        "controller.path_error": 2 * k,
    }


def test_upset_run_windows_and_labels() -> None:
    """Upset at 12.3 s, Delta T_r 0.2 s: first window ends at 12.1 s (sample 121), step 2."""
    windows, labels, ends = sg.segment_run(make_run(20.0, 12.3))
    expected_ends = np.arange(121, 48, -2)
    assert len(labels) == len(expected_ends) == 37
    np.testing.assert_allclose(ends, expected_ends * DT, rtol=0, atol=1e-12)
    assert labels[0] == -1 and (labels[1:] == 1).all()
    a = windows["a_z_tau"]
    assert a.shape == (37, 50)
    np.testing.assert_array_equal(a[0], np.arange(72, 122))
    np.testing.assert_array_equal(a[-1], np.arange(0, 50))
    np.testing.assert_array_equal(windows["alpha"], -a)
    np.testing.assert_array_equal(windows["e_p"], 2 * a)
    assert windows["F_t"].max() == 1600.0  # no window reaches into the upset


def test_nominal_run_cut_from_the_end() -> None:
    windows, labels, ends = sg.segment_run(make_run(20.0, None))
    expected_ends = np.arange(200, 48, -2)
    assert (labels == 1).all() and len(labels) == len(expected_ends) == 76
    np.testing.assert_array_equal(windows["a_z_tau"][0], np.arange(151, 201))
    np.testing.assert_allclose(ends, expected_ends * DT, atol=1e-12)


def test_parameters_change_the_cut() -> None:
    """Window 2 s, Delta T_r 1 s, Delta T_s 0.5 s; upset at 8 s -> ends 70, 65, ... 20."""
    seg = sg.Segmentation(window=2.0, reaction_shift=1.0, window_shift=0.5)
    windows, labels, _ = sg.segment_run(make_run(10.0, 8.0), seg)
    np.testing.assert_array_equal(windows["a_z_tau"][:, -1], np.arange(70, 18, -5))
    assert windows["a_z_tau"].shape[1] == 20
    assert list(labels).count(-1) == 1 and labels[0] == -1


def test_limit_is_strict_and_configurable() -> None:
    run = make_run(10.0, None)
    run["tether_winch.force_kite"][60] = 2000.0
    _, labels, _ = sg.segment_run(run)
    assert (labels == 1).all()
    lower = sg.Segmentation(upset=replace(TETHER_RUPTURE, limit=1999.0))
    _, labels, ends = sg.segment_run(run, lower)
    assert labels[0] == -1 and ends[0] == pytest.approx(5.8)


def test_upset_too_early_gives_no_windows() -> None:
    windows, labels, ends = sg.segment_run(make_run(20.0, 5.0))
    assert len(labels) == 0 and windows["F_t"].shape == (0, 50) and len(ends) == 0


def test_wind_in_w_frame() -> None:
    """W: x downwind, z up. Wind toward east (xi = 90 deg) of 7 m/s is +x_W; down is -z_W."""
    run = make_run(6.0, None, xi=np.pi / 2)
    run["wind.wind_O_x"][:] = 0.0
    run["wind.wind_O_y"][:] = 7.0
    run["wind.wind_O_z"][:] = 1.0
    w, _, _ = sg.segment_run(run)
    np.testing.assert_allclose(w["v_w_x"], 7.0, atol=1e-12)
    np.testing.assert_allclose(w["v_w_y"], 0.0, atol=1e-12)
    np.testing.assert_allclose(w["v_w_z"], -1.0, atol=1e-12)
    run = make_run(6.0, None, xi=0.0)  # wind toward north: an east component is -y_W (west)
    w, _, _ = sg.segment_run(run)
    np.testing.assert_allclose(w["v_w_x"], 3.0, atol=1e-12)
    np.testing.assert_allclose(w["v_w_y"], -4.0, atol=1e-12)


def test_wind_rotation_keeps_speed() -> None:
    run = make_run(6.0, None, xi=1.1)
    w, _, _ = sg.segment_run(run)
    speed = np.sqrt(w["v_w_x"] ** 2 + w["v_w_y"] ** 2 + w["v_w_z"] ** 2)
    np.testing.assert_allclose(speed, np.sqrt(9 + 16 + 0.25), rtol=1e-12)


def test_custom_signals() -> None:
    signals = (sg.column("force", "tether_winch.force_kite"),)
    windows, _, _ = sg.segment_run(make_run(6.0, None), signals=signals)
    assert list(windows) == ["force"]


def test_bad_timing() -> None:
    with pytest.raises(ValueError, match="not a multiple"):
        sg.segment_run(make_run(10.0, None), sg.Segmentation(window_shift=0.25))
    run = make_run(10.0, None)
    run["time"][5] += 0.03
    with pytest.raises(ValueError, match="uniformly"):
        sg.segment_run(run)


def test_segment_runs_from_csv(tmp_path: Path) -> None:
    """CSVs written like ``kiteguard run`` writes them; windows from all runs stacked."""
    paths = []
    for i, upset in enumerate((12.3, None)):
        run = make_run(20.0, upset)
        names = list(run)
        path = tmp_path / f"run{i}.csv"
        np.savetxt(path, np.column_stack([run[c] for c in names]), delimiter=",", fmt="%.17g",
                   header=",".join(names), comments="")
        paths.append(path)
    seg = sg.segment_runs(paths)
    assert seg.sample_rate == pytest.approx(10.0)
    assert len(seg.labels) == 37 + 76
    assert (seg.labels == -1).sum() == 1 and seg.labels[0] == -1
    np.testing.assert_array_equal(seg.run, [0] * 37 + [1] * 76)
    np.testing.assert_array_equal(seg.windows["a_z_tau"][37], np.arange(151, 201))
