"""Step B, upset prediction: windows of the run data, features, the SVM predictor."""
