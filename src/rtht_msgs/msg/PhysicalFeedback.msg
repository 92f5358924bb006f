# Measurements of the transfer system for one loop sample
# (rig_sim or a real rig driver -> numerical, passivity, transfer).
std_msgs/Header header
uint64 step
float64 x   # x_P, encoder position of the actuator / specimen (m)
float64 f   # f_P, load-cell force on the physical substructure (N)
uint64 command_step   # step of the actuator command held over the period that ended at this sample
