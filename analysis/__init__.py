"""The analysis of Rapp & Schmehl's framework, one subpackage a part.

- :mod:`.runs`: the study machinery: samples in, outcomes out, evaluated in sandboxes
  (local processes or Dask workers) and recorded in a resumable journal;
- :mod:`.generation`: step A, upset generation: subset simulation and Monte Carlo
  campaigns of the failure probability;
- :mod:`.prediction`: step B, upset prediction: segmentation, feature selection and
  the SVM predictor;
- :mod:`.avoidance`: step C, upset avoidance: predictors flown in the loop, the loss
  model and the ranking;
- :mod:`.reports`: figures and reports of runs and studies, the rupture mechanism and
  the omega_0r trade-off.

:mod:`.pipeline` runs the three steps and the report from one file; :mod:`.cli` is the
``kiteguard`` command line above them all.
"""
