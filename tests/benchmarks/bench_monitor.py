"""Online cost of the SVM monitor per sample (paper step B predictor in the loop).

Run as ``python tests/benchmarks/bench_monitor.py [--samples 3000] [--components 1000]
[--repeat 3] [--profile]``. Fits the final SVM (:class:`NystroemSVM`, Nystroem with
``--components``) on synthetic 5 s windows at 10 Hz with nine features shaped
like the paper's ordered list (four signals), writes the model file and steps
a :class:`Monitor` one sample per call (h = 1 / f_s, every call scores a full
window), setting its eight inputs before each step as a master does. Prints
the mean wall and CPU time per sample, best of ``--repeat`` passes;
``--profile`` adds the cProfile top functions.
Most of a sample is the kernel sum over the components (one exp each), then
numpy's rfft of the window (two of the four signals need their spectrum).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: synthetic windows

from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction.predictor import NystroemSVM, model_of  # noqa: E402
from kiteguard.analysis.prediction.segmentation import DEFAULT_SIGNALS  # noqa: E402
from kiteguard.fmus.monitor.features import DEFAULT_F_HIGH, DEFAULT_TAUS, extract  # noqa: E402
from kiteguard.fmus.monitor.model import Monitor  # noqa: E402
from kiteguard.fmus.monitor.svm import save_model  # noqa: E402

FS = 10.0
N = 50
FEATURES = ("F_t.crest", "e_p.trev_tau10", "F_t.max_slope", "F_t.mean",
            "alpha.fft_max_above_1hz", "F_t.fft_median", "alpha.min", "a_z_tau.var", "F_t.var")
"""The paper's ordered feature list in this project's names."""

INPUTS = ("wind_O_x", "wind_O_y", "wind_O_z", "wind_direction", "a_z_tau",
          "tether_force_kite", "alpha", "path_error")


def write_model(folder: Path, n_components: int) -> Path:
    """Fit the final pipeline on the paper-like features and write its model file."""
    signals = [s.name for s in DEFAULT_SIGNALS]
    windows, labels = synthetic_windows(300, 6000, seed=0, n=N, signals=signals)
    names, X = extract(windows, FS)
    cols = [names.index(f) for f in FEATURES]
    svm = NystroemSVM(n_components=n_components, random_state=0).fit(X[:, cols], labels)
    model = model_of(svm, signals, FS, N, DEFAULT_TAUS, DEFAULT_F_HIGH, FEATURES)
    return save_model(model, folder / "model.json")


def run(monitor: Monitor, inputs: np.ndarray, first: int) -> tuple[float, float]:
    """Step the monitor once per row of ``inputs`` from sample ``first``.

    Returns the mean wall and CPU seconds per step (the CPU time of this process
    leaves out the time other jobs on a shared machine hold the core).
    """
    h = 1.0 / FS
    t0, c0 = time.perf_counter(), time.process_time()
    for k, row in enumerate(inputs, first):
        for name, value in zip(INPUTS, row, strict=True):
            setattr(monitor, name, value)
        monitor.step(k * h, h)
    return ((time.perf_counter() - t0) / len(inputs), (time.process_time() - c0) / len(inputs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--components", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3, help="passes; the best is shown")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = write_model(Path(tmp), args.components)
        monitor = Monitor()
        monitor.model_path = str(path)
        monitor.initialize()
        inputs = np.random.default_rng(1).normal(size=(N + args.samples, len(INPUTS)))
        run(monitor, inputs[:N], 0)  # fill the window
        first = N
        passes = []
        for _ in range(args.repeat):
            passes.append(run(monitor, inputs[N:], first))
            first += args.samples
        wall, cpu = min(p[0] for p in passes), min(p[1] for p in passes)
        print(f"SVM monitor, {len(FEATURES)} features, {args.components} Nystroem components: "
              f"{wall * 1e6:.1f} us wall, {cpu * 1e6:.1f} us CPU per sample (best of "
              f"{args.repeat} x {args.samples} samples)")
        if args.profile:
            profile = cProfile.Profile()
            profile.runcall(run, monitor, inputs[N:], first)
            pstats.Stats(profile).sort_stats("cumulative").print_stats(18)


if __name__ == "__main__":
    main()
