# A three-storey shear frame whose first storey's spring is on the rig: the example of
# "Your own structure" in the README. Whole structure, SI units, DOF 0 = first floor.
#   rtht run --set numerical.model=linear \
#     --set numerical.model_file=src/rtht_bringup/config/models/three_storey.yaml \
#     --set numerical.excitation.type=ground_motion \
#     --set numerical.excitation.record=src/rtht_bringup/config/records/pulse_0.05g.txt \
#     --set numerical.excitation.trailing_zeros=3 --set numerical.duration=4 \
#     --set rig_sim.specimen.model=linear --set rig_sim.specimen.stiffness=1000
# Floors of 1 kg; storeys of 3 kN/m; the specimen, a 1 kN/m spring, braces the first floor
# to the ground, so the whole structure's K[0][0] holds it and physical.stiffness takes it
# out again: the numerical substructure is the bare frame. `rtht margins` puts this loop's
# boundary at 1.70 N/mm with the default servo (1.39 N/mm with the paper's G(s)): a 1 kN/m
# specimen is stable without passivity control, the paper's 2.13 N/mm spring would not be.
mass:
  - [1.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0]
  - [0.0, 0.0, 1.0]
stiffness:
  - [7000.0, -3000.0, 0.0]
  - [-3000.0, 6000.0, -3000.0]
  - [0.0, -3000.0, 3000.0]
damping:
  modal: [0.02]          # 2 % in every mode of the whole structure
interface_dof: 0         # where the rig acts (counting from 0)
influence: [1.0, 1.0, 1.0]
physical:
  mass: 0.0
  damping: 0.0
  stiffness: 1000.0      # the linear specimen of rig_sim (N/m)
dof_names: [floor 1, floor 2, floor 3]
