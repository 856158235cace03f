# Ten consecutive pumping cycles (cycles_completed >= 10 in the summary) from the
# start of nominal.yaml: same aircraft, controller, wind and initial state.
name: endurance
description: ten consecutive pumping cycles of the AP2 in moderate turbulence
stop_time: 1800.0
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
logging:
  interval: 0.1
