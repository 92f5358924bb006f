# Displacement demand of the numerical substructure for one loop sample
# (numerical -> transfer). SI units.
std_msgs/Header header   # stamp = test start + step / rate
uint64 step              # loop sample index, 0-based
float64 x                # x_N, numerical substructure displacement (m)
float64 v                # x_N dot, numerical substructure velocity (m/s)
