# The project's controller profile (the defaults of fmus/controller) flying one pumping
# cycle of the AP2 in the paper's wind from the re-entry waypoint, as nominal.yaml, but one
# run is exactly one pumping cycle: it ends at the end of the retraction (cycle_count 1), at
# 400 s at the latest. The sample of the step-A studies beside paper.yaml.
name: project
description: one pumping cycle of the AP2 with the project's controller profile
stop_time: 400.0
step_size: 0.01
stop_when: {signal: controller.cycle_count, above: 0.5}
upset: {signal: tether_winch.force_kite, above: 2000.0}  # tether rupture: F_t at the aircraft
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
