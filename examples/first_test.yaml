# Your first own test: the paper's cubic specimen on the simulated servo rig, a 5 Hz sine of 10 N,
# passivity gain b = 1 N s/(J m). A ROS params file: the same YAML `--params-file` takes.
#   rtht run --params examples/first_test.yaml --out runs/first      (then: rtht analyze runs/first)
numerical:
  ros__parameters:
    duration: 30.0          # s of test time
    excitation:
      type: sine
      amplitude: 10.0       # N, on the numerical mass
      frequency: 5.0        # Hz
rig_sim:
  ros__parameters:
    actuator:
      model: servo          # the paper's rig, Table 1
    specimen:
      model: cubic          # f_P = k1 x + k3 x^3 (paper Eq. 20)
passivity:
  ros__parameters:
    b: 1.0                  # N s/(J m); change it while the test runs: ros2 param set /passivity b 25.0
