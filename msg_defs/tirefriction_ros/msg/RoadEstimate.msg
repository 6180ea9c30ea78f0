# The estimate of one braking event of one wheel (slip-slope method, s = mu/k + delta).

std_msgs/Header header  # stamp: when the estimate was made
string wheel            # wheel name, as in the wheel-speed JointState
float64 t_start         # stamp of the event's first sample, s
float64 t_end           # stamp of the event's last sample, s
float64 mu_cut          # friction demand of the samples behind k, dimensionless
float64 k               # slip slope at mu_cut, dimensionless; NaN if no fit
float64 delta           # slip offset at mu_cut, dimensionless; NaN if no fit
float64 demand          # largest abs(mu) in the event, dimensionless
string surface          # surface class; empty when undecided
float64 mu_max          # estimated maximum friction coefficient; NaN when undecided
float64 confidence      # posterior probability of the surface, in [0, 1]
float64 truth_mu_max    # true maximum friction coefficient; NaN when unknown
