# The paper's study (Rapp & Schmehl, Secs. "Results"), steps A -> B -> C, on the AP2 with the
# paper's controller profile (scenario `paper`, calibrated in studies/calibration):
#   kiteguard study paper --out results/paper [--scale reduced|smoke]
# Step A: the rupture probability per pumping cycle and the mean power at the paper's path
# rotation rates omega_0r; B: the SVM predictor trained on the ruptures of one subset
# simulation; C: the paper's five thresholds and the SVM flown in the loop against the
# ruptures of an independent one and over nominal cycles, ranked by the loss rate.
# The project's own controller profile is one key away: --set scenario=project
# --set power.overrides=[] (studies/omega_0r sets the two side by side).
description: the paper's steps A, B and C on the AP2 with the paper's controller profile
scenario: paper
upset: {kind: rupture, above: 2000.0}   # max F_t at the aircraft over a cycle above 2 kN
omega_0r: [0.025, 0.05, 0.075, 0.1]     # rad/s; the paper's 0.05, 1.5x and 2x, and 0.5x
reference_omega_0r: 0.05
sweep: {seed: 0, n_per_level: 500, max_levels: 12}
# the endurance campaign (many cycles) flies the `paper` scenario's controller and wind keys
# (tests/test_pipeline.py checks they are that scenario's)
power:
  scenario: endurance
  seeds: 20
  first_seed: 1
  stop_time: 1800.0
  overrides:
    - components.controller.parameters.force_excess_gain=0.0
    - components.controller.parameters.airspeed_reserve_gain=0.0
    - components.controller.parameters.airspeed_bandwidth=1000000000000.0
    - components.controller.parameters.accel_bandwidth=1000000000000.0
    - components.controller.parameters.lift_priority_alpha=1.5707963267948966
    - components.controller.parameters.winch_load_feedforward=false
    - components.controller.parameters.winch_bumpless=true
    - components.controller.parameters.kp=0.3
    - components.controller.parameters.ki=0.025
    - components.controller.parameters.winch_avoidance_feedforward=true
    - components.controller.parameters.transition_force_shape=1
    - components.controller.parameters.transition_force_bandwidth=0.075
    - components.wind.parameters.intensity=1
# The paper's training study: one subset simulation of 3e4 one-cycle runs (4221 ruptures);
# n per level follows from the levels this system's p_f needs at p_0 = 0.1: 2.5e-10 at
# omega_0r 0.05 (studies/omega_0r), 10 levels of 3300 runs. The test study is independent
# and of the same size. Change expected_p_f with the system: the paper's 2e-7 would be
# 7 levels of 4690, the project profile's 1e-3 3 levels of 10 710.
train_study: {seed: 10, runs: 30000, expected_p_f: 2.5e-10, max_levels: 12}
test_study: {seed: 11, runs: 30000, expected_p_f: 2.5e-10, max_levels: 12}
# segmentation: disjoint (5 s windows 6 s apart, about the paper's 7.1e5 nominal windows per
# 3e4 cycles) or overlapping (the paper's text: windows 0.2 s apart, 30 times as many)
# 500 Nystroem components: at the paper's 7.1e5 windows 1000 would need 27 GB (docs/studies.md)
training: {segmentation: disjoint, window: 5.0, reaction_shift: 0.2, components: 500}
false_alarms: {cycles: 20000, first_seed: 1000000}   # the paper: 20 803 cycles
predictors: [threshold:0.08, threshold:0.1, threshold:0.12, threshold:0.14, threshold:0.16, svm]
case: {predictor: svm}   # the paper's case figure (Fig. case) shows its SVM
loss: {p_f: 2.0e-7, P_em: 400.0, P_pc: 3900.0, t_pc: 150.0, E_misc: 0.0, max_days: 90.0}
scales:
  paper:
    description: >-
      the paper's sizes: training and test subset simulations of about 3e4 cycles each,
      20 000 false-alarm cycles per predictor; step A's sweep at 500 runs a level
  reduced:
    description: >-
      500 runs a level (training and test studies of about 4500 cycles at this system's
      p_f, 6 times fewer than the paper's), 2000 false-alarm cycles per predictor (10 times
      fewer)
    train_study: {n_per_level: 500}
    test_study: {n_per_level: 500}
    training: {components: 1000}
    false_alarms: {cycles: 2000}
  smoke:
    description: >-
      the whole chain on small numbers: studies of 100-200 runs a level to the same 2 kN
      (about 1000-2000 runs each at this p_f), 100 false-alarm cycles; c.o.v. of 1 or more
      on p_f
    sweep: {n_per_level: 100}
    power: {seeds: 2, stop_time: 600.0}
    train_study: {n_per_level: 200}
    test_study: {n_per_level: 100}
    training: {components: 300}
    false_alarms: {cycles: 100}
