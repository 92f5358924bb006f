# The paper's rig (Copley STA2508S with the spring specimen), calibrated: `rtht calibrate`.
# Use it wherever a run stands for the paper's rig:
#   rtht run --params rig_calibrated.yaml --params stability_sweep.yaml
# SI units throughout (the paper's mm and N/mm converted).
#
# Servo: the two-degree-of-freedom servo whose linear response on the 2.13 N/mm spring is
# exactly the paper's G(s) = 72590 / (s^2 + 223.8 s + 61660) (section 2.3), from
# rtht_analysis.calibration.servo_from_model with M = 2 kg (Table 1):
#   Kv = a1 M, Kp = (a0 M - k_P) / Kv, g = b0 M / (Kv Kp), Ki = 0.
# Friction: LuGre (Canudas de Wit et al. 1995) with a Stribeck drop from F_S = 20 N to
# F_C = 10 N over v_S = 10 mm/s; bristles 1e6 N/m (10 um of pre-sliding at F_C) damped at
# zeta = 0.5 of the bristle mode on the 2 kg armature (sigma_1 = 2 * 0.5 * sqrt(sigma_0 M)).
# F_C, F_S and v_S meet the Fig. 7 targets (REPORT.md, "Fig. 7"); the compensator's estimate
# is the Coulomb level, as the paper's compensator is a Coulomb law.
rig_sim:
  ros__parameters:
    actuator:
      model: servo
      mass: 2.0
      kv: 447.6
      kp: 270.7551385165326
      ki: 0.0
      command_gain: 1.197953626536843
    friction:
      model: lugre
      coulomb: 10.0
      static: 20.0
      stribeck_velocity: 0.01
      viscous: 0.0
      bristle_stiffness: 1000000.0
      bristle_damping: 1414.2
    specimen:
      model: cubic
transfer:
  ros__parameters:
    friction_compensation:
      coulomb: 10.0
