# One full pumping cycle of the AP2 in the paper's wind (MIL-F-8785C shear and
# moderate Dryden turbulence): the transition to traction on the rotating
# figure of eight, traction, retraction along the glide path, and the start of
# the next transition. `kiteguard run` runs this scenario.
#
# The aircraft starts at the controller's re-entry waypoint (tether 300 m, path
# elevation phi_0 = 75 deg, s = pi/2) flying 15 m/s upwind along the path, as
# it arrives from a retraction; the numbers follow from the controller's
# default path parameters (tests/test_controller.py checks that they agree).
name: nominal
description: one pumping cycle of the AP2 with the cascaded controller in moderate turbulence
stop_time: 160.0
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
