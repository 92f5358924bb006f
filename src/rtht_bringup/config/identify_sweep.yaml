# Paper section 3.3: characterisation of the actuator with the specimen attached.
# Displacement drive (no numerical substructure): 2 mm sweep 0.1 -> 50 Hz over 50 s,
# servo actuator with Coulomb friction and friction compensation, cubic specimen.
# Then: rtht identify RUN/bag --params-out transfer_inverse.yaml
numerical:
  ros__parameters:
    mode: displacement
    duration: 50.0
    excitation:
      type: sweep
      amplitude: 0.002
      f_start: 0.1
      f_end: 50.0
      sweep_duration: 50.0
transfer:
  ros__parameters:
    friction_compensation:
      enabled: true
      coulomb: 10.0
rig_sim:
  ros__parameters:
    actuator:
      model: servo
    friction:
      coulomb: 10.0
    specimen:
      model: cubic
passivity:
  ros__parameters:
    b: 0.0
