# What `rtht calibrate` fits the simulated rig to: the paper's figures as numbers.
#   rtht calibrate --targets src/rtht_bringup/config/calibration_targets.yaml \
#       --params-out src/rtht_bringup/config/rig_calibrated.yaml
# SI units throughout: the paper's mm and N/mm are converted here (2.4 N/mm = 2400 N/m).
# Every key is optional (the defaults are these values); rtht_analysis.calibration_targets
# says what each means. Copy the file to calibrate to targets of your own.
rate: 1000.0                  # Hz: every check runs the loop at the report's rate

# Fig. 10 read as the figure: the linearised (frictionless) loop loses stability at 2.4 N/mm.
boundary:
  critical_stiffness: 2400.0  # N/m
  tolerance: 0.03             # relative

# Fig. 15: the second-order model identified on the rig's sweep against the paper's G(s)
# (section 2.3), within the paper's own agreement figures.
identification:
  numerator: 72590.0          # b0 (1/s^2)
  a1: 223.8                   # 1/s
  a0: 61660.0                 # 1/s^2
  amplitude: 0.002            # m: the 2 mm sweep, where friction's lag is least
  compensated: true           # with Coulomb friction compensation, as the paper characterised
  max_amplitude_error_db: 2.0
  max_phase_error_deg: 6.0

# Fig. 7: the compensated lag at 0.5 mm "markedly higher" than at 2 mm (our reading).
actuator:
  marked_ratio: 1.5

# Fig. 11: the 15 N sweep (0.1 -> 50 Hz over 50 s) loses stability at b = 0 after the
# resonance and finishes at the paper's gains.
sweep:
  amplitude: 15.0             # N
  finishing_gains: [1.0, 25.0]  # N s/(J m)

# Fig. 16a: the uncompensated 0.1 Hz sine, 5 mm on the emulated system (an assumption: the
# paper states 5 mm for Fig. 17 only), has a sustained, bounded oscillation at the hybrid
# resonance, with the friction levels 10 % lower and higher too, and the describing function
# (rtht margins --describing-function) predicts its amplitude.
limit_cycle:
  frequency: 0.1              # Hz
  displacement: 0.005         # m
  duration: 60.0              # s
  min_peak: 5.0e-5            # m, in every window of the second half
  window: 1.0                 # s
  friction_spread: 0.1        # relative
  describing_tolerance: 0.2   # relative

# What the fit holds (rig_sim parameters): LuGre friction on the 2 kg armature (Table 1), with
# 10 um of pre-sliding at 10 N (sigma_0) and the bristle mode damped at zeta = 0.5
# (sigma_1 = 2 * 0.5 * sqrt(sigma_0 M)); the paper's cubic specimen.
rig:
  actuator: {model: servo, mass: 2.0, ki: 0.0}
  friction: {model: lugre, viscous: 0.0, bristle_stiffness: 1.0e6, bristle_damping: 1414.2}
  specimen: {model: cubic}

# The friction laws tried: every combination of these.
search:
  coulomb: [5.0, 7.0, 10.0]           # F_C (N)
  static_ratio: [2.0, 3.0]            # F_S / F_C
  stribeck_velocity: [0.005, 0.01]    # v_S (m/s)
