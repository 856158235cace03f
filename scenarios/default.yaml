# Built-in default scenario: all five components for 20 s, the first seconds of
# nominal.yaml (same initial state at the re-entry waypoint, same controller and
# wind) with the threshold monitor watching (margin 5: it never asks for the
# avoidance manoeuvre here). The platform tests and the SSP export use it;
# `kiteguard run` without a name runs nominal.yaml.
name: default
description: the start of the nominal pumping cycle with all five components
stop_time: 20.0
step_size: 0.01
noise:
  seed: 1
components:
  wind:
    fmu: builtin:wind
    step_size: 0.1
    parameters: {intensity: 2}
  aircraft:
    fmu: builtin:aircraft
    parameters: {position0_O_x: 76.195, position0_O_y: -189.292, position0_O_z: -284.364,
                 velocity0_O_x: -14.489, velocity0_O_y: 0.0, velocity0_O_z: -3.882,
                 yaw0: 3.141592653589793, pitch0: 0.1925}
  tether_winch:
    fmu: builtin:tether_winch
    parameters: {length0: 350.0}
  controller:
    fmu: builtin:controller
    parameters: {initial_mode: 4}
  monitor:
    fmu: builtin:monitor
    parameters: {margin: 5.0}
logging:
  interval: 0.1
