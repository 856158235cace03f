"""Step B, upset prediction: windows of the run data, features, the SVM predictor.

The predictor's size lives here, where the command line reads it without importing
scikit-learn.
"""

N_COMPONENTS = 1000
"""Nystroem components of the RBF SVM (its fit's memory grows with them)."""
