# Passivity damper rate for one loop sample (passivity -> numerical).
std_msgs/Header header
uint64 step
float64 damper_rate   # c_D = b * delta_e if delta_e > 0 else 0 (N s/m)
