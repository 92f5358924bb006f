# Paper section 5.1: stability of the nonlinear hybrid test.
# Cubic specimen (f_P = 0.0014 x^3 + 2.13 x, x in mm, f in N; converted to SI in
# rtht_rig_sim.specimen), servo actuator, 15 N sweep 0.1 -> 50 Hz over 50 s.
numerical:
  ros__parameters:
    duration: 50.0
    excitation:
      type: sweep
      amplitude: 15.0
      f_start: 0.1
      f_end: 50.0
      sweep_duration: 50.0
rig_sim:
  ros__parameters:
    actuator:
      model: servo
    specimen:
      model: cubic
passivity:
  ros__parameters:
    b: 1.0
