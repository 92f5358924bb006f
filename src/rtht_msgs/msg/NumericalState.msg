# State of the numerical substructure at one loop sample
# (numerical -> passivity, recorder). Paper section 2.1 and 3.2.
std_msgs/Header header
uint64 step
float64 x                 # x_N (m)
float64 v                 # x_N dot (m/s)
float64 excitation        # f, excitation force on the numerical mass (N)
float64 interface_force   # f_N = f_P + f_D acting on the numerical mass (N)
float64 damper_force      # f_D = c_D x_N dot, passivity damper force (N)
float64 damper_rate       # c_D applied over the period that ended at this sample (N s/m); the observer integrates with it
# Every DOF of a linear model (numerical.model linear), in the model file's order; x and v above are
# the interface DOF's. Empty for the single-DOF model.
float64[] dof_x           # displacement of each DOF (m)
float64[] dof_v           # velocity of each DOF (m/s)
