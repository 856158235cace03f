"""Step B, upset prediction: windows of the run data, features, the SVM predictor.

The predictor's size and the selection's CV readings live here, where the command line
reads them without importing scikit-learn.
"""

N_COMPONENTS = 1000
"""Nystroem components of the RBF SVM (its fit's memory grows with them)."""

CV_READINGS = ("real", "balanced")
"""What the feature selection's CV folds score (:mod:`.selection`): the real windows, or the
SMOTE-balanced set as the paper's text reads."""
