# Energy observer output for one loop sample (passivity -> recorder).
# Paper section 2.1: e_P = int f_P x_P dot dt, e_N = int f_N x_N dot dt.
std_msgs/Header header
uint64 step
float64 e_physical    # e_P (J)
float64 e_numerical   # e_N (J)
float64 delta_e       # delta_e = e_P - e_N, energy added by the transfer system (J)
float64 damper_rate   # c_D computed at this sample (N s/m)
float64 damper_force  # f_D acting on the numerical substructure at this sample (N)
float64 gain          # b in force at this sample (N s/(J m)); 0 when disabled or under passivity.method po_pc
float64 carried_energy  # po_pc: the part of delta_e its damper clip left undissipated this step (J); 0 under paper
