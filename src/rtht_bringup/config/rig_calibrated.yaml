# The paper's rig (Copley STA2508S with the spring specimen), fitted to its figures by
#   rtht calibrate --targets src/rtht_bringup/config/calibration_targets.yaml --params-out <this file>
# Generated: do not edit by hand; change the targets and run it again. SI units throughout.
# Servo: the frictionless second-order response on the specimen spring has the identified
# G(s)'s static gain and natural frequency and the damping that puts the frictionless loop's
# boundary at the Fig. 10 target (rtht_analysis.rig_fit).
# Friction: lugre, F_C = 5 N, F_S = 15 N, v_S = 5 mm/s, chosen of 12 candidates
# (of those meeting every target, the one whose limit cycle the describing function predicts
# best); the compensator's estimate is F_C.
#
# target | measured | required | met
# Fig. 10: critical stiffness of the frictionless loop (rtht margins) | 2.400 N/mm (-0.0 %) | 2.400 N/mm +- 3 % | yes
# Fig. 16a: sustained oscillation, friction x 0.9 | smallest peak 2.117 mm (amplitude 2.244 mm) | finished, >= 0.05 mm in every 1 s window of the second half | yes
# Fig. 16a: sustained oscillation, friction x 1 | smallest peak 2.368 mm (amplitude 2.511 mm) | finished, >= 0.05 mm in every 1 s window of the second half | yes
# Fig. 16a: sustained oscillation, friction x 1.1 | smallest peak 2.623 mm (amplitude 2.784 mm) | finished, >= 0.05 mm in every 1 s window of the second half | yes
# Fig. 11: the b = 0 sweep loses stability after the resonance | aborted at 10.5 Hz: rig_sim: displacement limit 0.05 m exceeded at step 10420: x_P = 0.050144 m | ends on a rig limit above the emulated resonance, 8.9 Hz | yes
# Fig. 11: the sweep finishes at b = 1 | finished | finished | yes
# Fig. 11: the sweep finishes at b = 25 | finished | finished | yes
# Fig. 7: lag falls with amplitude, without compensation | 8.58 > 5.07 > 4.07 > 3.58 deg | strictly decreasing from 0.5 to 2 mm | yes
# Fig. 7: lag falls with amplitude, with compensation | 4.32 > 3.12 > 2.79 > 2.57 deg | strictly decreasing from 0.5 to 2 mm | yes
# Fig. 7: compensation reduces the lag at 0.5 mm | 8.58 -> 4.32 deg | lower with compensation | yes
# Fig. 7: compensation reduces the lag at 1 mm | 5.07 -> 3.12 deg | lower with compensation | yes
# Fig. 7: compensation reduces the lag at 1.5 mm | 4.07 -> 2.79 deg | lower with compensation | yes
# Fig. 7: compensation reduces the lag at 2 mm | 3.58 -> 2.57 deg | lower with compensation | yes
# Fig. 7: compensated lag at 0.5 mm markedly higher than at 2 mm | 4.32 / 2.57 = 1.68 | >= 1.5 | yes
# Fig. 15: G(s) identified on the 2 mm compensated sweep against the paper's | 0.83 dB, 2.72 deg | <= 2 dB and 6 deg | yes
# Fig. 16a: describing function against the run, friction x 0.9 | 2.180 mm against 2.244 mm (-2.8 %) | within 20 % | yes
# Fig. 16a: describing function against the run, friction x 1 | 2.473 mm against 2.511 mm (-1.5 %) | within 20 % | yes
# Fig. 16a: describing function against the run, friction x 1.1 | 2.738 mm against 2.784 mm (-1.6 %) | within 20 % | yes
/**/rig_sim:
  ros__parameters:
    actuator.command_gain: 1.197953626536843
    actuator.ki: 0.0
    actuator.kp: 297.8739477079167
    actuator.kv: 406.8499475450403
    actuator.mass: 2.0
    actuator.model: servo
    friction.bristle_damping: 1414.2
    friction.bristle_stiffness: 1000000.0
    friction.coulomb: 5.0
    friction.model: lugre
    friction.static: 15.0
    friction.stribeck_velocity: 0.005
    friction.viscous: 0.0
/**/transfer:
  ros__parameters:
    friction_compensation.coulomb: 5.0
