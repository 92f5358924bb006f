# Paper section 4: a linear 20 kN/m specimen behind a pure 3 ms delay. Unstable
# without passivity control (b = 0), stabilised with it.
numerical:
  ros__parameters:
    duration: 5.0
    excitation:
      type: step
      amplitude: 10.0
rig_sim:
  ros__parameters:
    actuator:
      model: delay
      delay: 0.003
    specimen:
      model: linear
      stiffness: 20000.0
passivity:
  ros__parameters:
    b: 100.0
