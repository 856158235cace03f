"""Evaluation of a trained SVM upset predictor (model file of ``analysis/prediction/train.py``).

The monitor FMU bundles ``fmus/`` without scikit-learn, so the fitted
pipeline StandardScaler -> Nystroem (RBF) -> LinearSVC is stored as plain
arrays and evaluated here, numpy and numba only:

    z = (x - mean) / scale
    k_j = exp(-gamma |z - c_j|^2)        (c_j: Nystroem components, scaled space)
    decision = sum_j w_j k_j + intercept,  w = normalization^T @ coef

The Nystroem normalisation is folded into the weights w once per model
(:func:`fold_weights`), so a decision costs n_components kernel values
instead of an (n_components x n_components) product. This is the same
function as scikit-learn's ``(k @ normalization^T) @ coef`` but not the same
rounding: the normalisation is ill-conditioned, and the two orders differ by
up to ~1e-9 (tests/test_train.py). The predictor's offline decision
(``analysis/prediction/predictor.py``) is this one, computed by the same compiled
:func:`row_decision` the monitor calls per sample, so online and offline agree
bit for bit. |c_j|^2 is computed once; |z - c_j|^2 = |z|^2 - 2 z.c_j + |c_j|^2,
clipped at 0, as scikit-learn computes it.

``decision`` > 0 means the class +1 (nominal), < 0 the class -1 (upset). The
monitor publishes ``upset_score = -decision`` so that a positive score means
upset.

A model is a JSON header (``model.json``) with the metadata and the name of a
``.npz`` file beside it holding the arrays; the header carries the npz's
SHA-256 so a header never silently pairs with other arrays.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from .features import window_features

FORMAT = "kiteguard-svm"
FORMAT_VERSION = 1
ARRAYS = ("mean", "scale", "components", "normalization", "coef")

WIND_SIGNALS = ("v_w_x", "v_w_y", "v_w_z")
"""Signals computed from the O-frame wind and the wind direction (frame W)."""

INPUT_SIGNALS = {"a_z_tau": "a_z_tau", "F_t": "tether_force_kite", "alpha": "alpha",
                 "e_p": "path_error"}
"""Signals that are one monitor input as it is: signal name -> monitor input name."""


@njit(cache=True)
def wind_w_sample(wind_o_x: float, wind_o_y: float, wind_o_z: float,
                  direction: float) -> tuple[float, float, float]:
    """One sample of the wind in frame W (x downwind, z up), see :func:`wind_w`."""
    c, s = math.cos(direction), math.sin(direction)
    return c * wind_o_x + s * wind_o_y, s * wind_o_x - c * wind_o_y, -wind_o_z


@njit(cache=True)
def _wind_w(x: np.ndarray, y: np.ndarray, z: np.ndarray, xi: np.ndarray,
            out: np.ndarray) -> None:
    for i in range(x.shape[0]):
        out[0, i], out[1, i], out[2, i] = wind_w_sample(x[i], y[i], z[i], xi[i])


def wind_w(wind_o_x: Any, wind_o_y: Any, wind_o_z: Any,
           direction: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wind in frame W (x downwind, z up) from the O-frame wind and the wind direction.

    v_W = M_WO v_O with M_WO = [[c, s, 0], [s, -c, 0], [0, 0, -1]], c, s = cos, sin
    of the direction. The training segmentation calls this function and the
    monitor :func:`wind_w_sample`, the same compiled arithmetic, so the SVM sees
    the same signals offline and online, bit for bit.
    """
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                   for v in (wind_o_x, wind_o_y, wind_o_z, direction)))
    shape = arrays[0].shape
    out = np.empty((3, arrays[0].size))
    _wind_w(*(np.ascontiguousarray(a).ravel() for a in arrays), out)
    return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape)


@njit(cache=True)
def fold_weights(normalization: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """w = normalization^T @ coef, summed in a fixed order (the same in every process)."""
    w = np.zeros(normalization.shape[1])
    for k in range(normalization.shape[0]):
        for j in range(normalization.shape[1]):
            w[j] += normalization[k, j] * coef[k]
    return w


@njit(cache=True)
def square_norms(components: np.ndarray) -> np.ndarray:
    """|c_j|^2 of every component (row)."""
    out = np.zeros(components.shape[0])
    for j in range(components.shape[0]):
        for i in range(components.shape[1]):
            out[j] += components[j, i] * components[j, i]
    return out


@njit(cache=True)
def row_decision(x: np.ndarray, mean: np.ndarray, scale: np.ndarray, components_t: np.ndarray,
                 c2: np.ndarray, weights: np.ndarray, gamma: float, intercept: float) -> float:
    """Decision value of one feature row: sum_j w_j exp(-gamma |z - c_j|^2) + intercept.

    ``components_t``: the components as columns (n_features, n_components), so the
    products z.c_j of all components are one vectorisable loop per feature (each
    still summed over the features in order).
    """
    d, m = components_t.shape
    z = np.empty(d)
    zz = 0.0
    for i in range(d):
        z[i] = (x[i] - mean[i]) / scale[i]
        zz += z[i] * z[i]
    dot = np.zeros(m)
    for i in range(d):
        zi = z[i]
        for j in range(m):
            dot[j] += zi * components_t[i, j]
    total = 0.0
    for j in range(m):
        d2 = -2.0 * dot[j] + zz + c2[j]
        total += weights[j] * math.exp(max(d2, 0.0) * -gamma)
    return total + intercept


@njit(cache=True)
def rbf_decision(rows: np.ndarray, mean: np.ndarray, scale: np.ndarray,
                 components_t: np.ndarray, c2: np.ndarray, weights: np.ndarray, gamma: float,
                 intercept: float) -> np.ndarray:
    """:func:`row_decision` of every row of ``rows`` (n, n_features)."""
    out = np.empty(rows.shape[0])
    for r in range(rows.shape[0]):
        out[r] = row_decision(rows[r], mean, scale, components_t, c2, weights, gamma, intercept)
    return out


@njit(cache=True)
def window_decision(window: np.ndarray, spectra: np.ndarray, codes: np.ndarray,
                    taus: np.ndarray, sample_rate: float, high: np.ndarray,
                    dft_cos: np.ndarray, dft_sin: np.ndarray, features: np.ndarray,
                    rows: np.ndarray, cols: np.ndarray, mean: np.ndarray, scale: np.ndarray,
                    components_t: np.ndarray, c2: np.ndarray, weights: np.ndarray,
                    gamma: float, intercept: float) -> float:
    """The monitor's decision on one window (n_signals, n): features, then :func:`row_decision`.

    ``codes``: per signal row the base features to compute, padded with -1;
    ``features``: their scratch (same shape); ``rows``, ``cols``: where the model's
    k-th feature lands in it; ``spectra``, ``taus`` .. ``dft_sin``: as for
    :func:`.features.window_features` (``spectra`` one row per signal, from
    :meth:`.features.Plan.spectra`).
    """
    for r in range(window.shape[0]):
        count = 0
        while count < codes.shape[1] and codes[r, count] >= 0:
            count += 1
        window_features(window[r], spectra[r], codes[r, :count], taus, sample_rate, high,
                        dft_cos, dft_sin, features[r, :count])
    x = np.empty(rows.shape[0])
    for k in range(rows.shape[0]):
        x[k] = features[rows[k], cols[k]]
    return row_decision(x, mean, scale, components_t, c2, weights, gamma, intercept)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass
class SvmModel:
    """A loaded predictor: window settings, selected features and the pipeline arrays."""

    signals: list[str]
    sample_rate: float
    window_len: int
    taus: list[int]
    f_high: float
    features: list[str]
    mean: np.ndarray
    scale: np.ndarray
    components: np.ndarray
    normalization: np.ndarray
    gamma: float
    coef: np.ndarray
    intercept: float
    header: dict[str, Any] = field(default_factory=dict)
    components_t: np.ndarray = field(init=False, repr=False, compare=False)
    c2: np.ndarray = field(init=False, repr=False, compare=False)
    weights: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Components as columns, their square norms and the folded weights, once per model."""
        self.components_t = np.ascontiguousarray(self.components.T)
        self.c2 = square_norms(self.components)
        self.weights = fold_weights(self.normalization, self.coef)

    def decision(self, features: Sequence[float] | np.ndarray) -> np.ndarray | float:
        """Decision value(s) of one feature row (float) or a matrix (array).

        Columns in the order of ``self.features``; > 0 nominal, < 0 upset.
        """
        x = np.asarray(features, dtype=float)
        rows = np.atleast_2d(x)
        if rows.shape[1] != len(self.features):
            raise ValueError(f"expected {len(self.features)} features, got {rows.shape[1]}")
        out = rbf_decision(rows, self.mean, self.scale, self.components_t, self.c2,
                           self.weights, self.gamma, self.intercept)
        return float(out[0]) if x.ndim == 1 else out

    def used_signals(self) -> list[str]:
        """Signals that at least one selected feature needs, in the model's signal order."""
        needed = {name.split(".", 1)[0] for name in self.features}
        return [s for s in self.signals if s in needed]


def save_model(model: SvmModel, path: str | Path) -> Path:
    """Write ``path`` (JSON header) and ``<path stem>.npz`` (arrays); return the header path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    npz = path.with_suffix(".npz")
    np.savez(npz, **{name: getattr(model, name) for name in ARRAYS})
    header = dict(model.header)
    header.update({
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "signals": list(model.signals), "sample_rate": float(model.sample_rate),
        "window_len": int(model.window_len), "window": model.window_len / model.sample_rate,
        "taus": [int(t) for t in model.taus], "f_high": float(model.f_high),
        "features": list(model.features), "gamma": float(model.gamma),
        "intercept": float(model.intercept),
        "sign": "decision > 0: nominal (+1), < 0: upset (-1); upset_score = -decision",
        "arrays": npz.name, "arrays_sha256": _sha256(npz),
    })
    path.write_text(json.dumps(header, indent=1))
    return path


def _header_path(path: str | Path) -> Path:
    path = Path(path)
    return path / "model.json" if path.is_dir() else path


def load_model(path: str | Path) -> SvmModel:
    """Read a model file: the JSON header (or a folder holding ``model.json``) and its arrays."""
    path = _header_path(path)
    header = json.loads(path.read_text())
    if header.get("format") != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT} model file")
    if header.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: model format version {header.get('format_version')}, "
                         f"this monitor reads version {FORMAT_VERSION}")
    npz = path.parent / header["arrays"]
    if _sha256(npz) != header["arrays_sha256"]:
        raise ValueError(f"{npz} does not match the checksum in {path}")
    with np.load(npz, allow_pickle=False) as data:
        arrays = {name: np.array(data[name], dtype=float) for name in ARRAYS}
    return SvmModel(
        signals=list(header["signals"]), sample_rate=float(header["sample_rate"]),
        window_len=int(header["window_len"]), taus=[int(t) for t in header["taus"]],
        f_high=float(header["f_high"]), features=list(header["features"]),
        gamma=float(header["gamma"]), intercept=float(header["intercept"]),
        header=header, **arrays)


def _stamp(path: Path) -> tuple[int, int]:
    stat = path.stat()
    return stat.st_mtime_ns, stat.st_size


def shared_model(path: str | Path) -> SvmModel:
    """:func:`load_model`, read once per process while its two files stay as they are.

    The monitor initialises once per run, and reading and checking the arrays of a model
    with 500 components (a 2 MB checksum, the folded weights) cost about as much as its
    scores over a whole pumping cycle. The model is shared: read it, never write it.
    """
    header = _header_path(path).resolve()
    name = json.loads(header.read_text()).get("arrays")
    if not isinstance(name, str) or not (header.parent / name).is_file():
        return load_model(header)  # not a model file: its error
    arrays = header.parent / name
    return _model_at(header, _stamp(header), arrays, _stamp(arrays))


@functools.lru_cache(maxsize=8)
def _model_at(header: Path, header_stamp: tuple[int, int], arrays: Path,
              arrays_stamp: tuple[int, int]) -> SvmModel:
    return load_model(header)
