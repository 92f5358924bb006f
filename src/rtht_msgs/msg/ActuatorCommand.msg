# Command to the actuator for one loop sample (transfer -> rig_sim or a rig driver).
std_msgs/Header header
uint64 step
float64 x                   # position command (m)
float64 force_feedforward   # additive drive-force feed-forward (N); 0 without compensation
