"""Numpy-only evaluation of a trained SVM upset predictor (model file of ``analysis/train.py``).

The monitor FMU bundles ``fmus/`` without scikit-learn, so the fitted
pipeline StandardScaler -> Nystroem (RBF) -> LinearSVC is stored as plain
arrays and evaluated here:

    z = (x - mean) / scale
    k_j = exp(-gamma |z - c_j|^2)        (c_j: Nystroem components, scaled space)
    phi = k @ normalization^T
    decision = phi @ coef + intercept

in this order, scikit-learn's. |c_j|^2 is computed once when the model is
made. Folding ``normalization^T @ coef`` into one vector would save the
(n_components x n_components) product, most of the cost of one decision,
but the normalisation is ill-conditioned and the reordered sum moves the
decision by up to 2.4e-9 (tests/test_train.py model), more than the 1e-9 to
which online and offline scores agree.

``decision`` is scikit-learn's ``decision_function`` of the pipeline: positive
means the class +1 (nominal), negative the class -1 (upset). The monitor
publishes ``upset_score = -decision`` so that a positive score means upset.

A model is a JSON header (``model.json``) with the metadata and the name of a
``.npz`` file beside it holding the arrays; the header carries the npz's
SHA-256 so a header never silently pairs with other arrays.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "kiteguard-svm"
FORMAT_VERSION = 1
ARRAYS = ("mean", "scale", "components", "normalization", "coef")

WIND_SIGNALS = ("v_w_x", "v_w_y", "v_w_z")
"""Signals computed from the O-frame wind and the wind direction (frame W)."""

INPUT_SIGNALS = {"a_z_tau": "a_z_tau", "F_t": "tether_force_kite", "alpha": "alpha",
                 "e_p": "path_error"}
"""Signals that are one monitor input as it is: signal name -> monitor input name."""


def wind_w(wind_o_x: Any, wind_o_y: Any, wind_o_z: Any,
           direction: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wind in frame W (x downwind, z up) from the O-frame wind and the wind direction.

    v_W = M_WO v_O with M_WO = [[c, s, 0], [s, -c, 0], [0, 0, -1]], c, s = cos, sin
    of the direction. The training segmentation calls this same function, so the
    SVM sees the same signals offline and online.
    """
    x, y, z, xi = (np.asarray(v, dtype=float) for v in (wind_o_x, wind_o_y, wind_o_z, direction))
    c, s = np.cos(xi), np.sin(xi)
    return c * x + s * y, s * x - c * y, -z


def rbf_decision(rows: np.ndarray, mean: np.ndarray, scale: np.ndarray, components: np.ndarray,
                 c2: np.ndarray, normalization: np.ndarray, gamma: float, coef: np.ndarray,
                 intercept: float) -> np.ndarray:
    """Decision values of feature rows (n, n_features) under the pipeline arrays.

    ``c2``: the square norms of the components. The offline predictor
    (``analysis/predictor.py``) and the monitor both evaluate their decisions here.
    """
    z = (rows - mean) / scale
    # Squared distances in scikit-learn's arithmetic (|z|^2 - 2 z.c + |c|^2, clipped
    # at 0): the normalisation of an ill-conditioned Nystroem basis amplifies rounding,
    # so the exact difference form would drift from decision_function by ~1e-9.
    d2 = -2.0 * (z @ components.T)
    d2 += np.einsum("ij,ij->i", z, z)[:, None]
    d2 += c2[None, :]
    np.maximum(d2, 0.0, out=d2)
    return np.exp(d2 * -gamma) @ normalization.T @ coef + intercept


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
    _c2: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Square norms of the Nystroem components, once rather than per decision."""
        self._c2 = np.einsum("ij,ij->i", self.components, self.components)

    def decision(self, features: Sequence[float] | np.ndarray) -> np.ndarray | float:
        """scikit-learn decision value(s) of one feature row (float) or a matrix (array).

        Columns in the order of ``self.features``; > 0 nominal, < 0 upset.
        """
        x = np.asarray(features, dtype=float)
        rows = np.atleast_2d(x)
        if rows.shape[1] != len(self.features):
            raise ValueError(f"expected {len(self.features)} features, got {rows.shape[1]}")
        out = rbf_decision(rows, self.mean, self.scale, self.components, self._c2,
                           self.normalization, self.gamma, self.coef, self.intercept)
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


def load_model(path: str | Path) -> SvmModel:
    """Read a model file: the JSON header (or a folder holding ``model.json``) and its arrays."""
    path = Path(path)
    if path.is_dir():
        path = path / "model.json"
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
