# The estimate of one event of one wheel (slip-slope method, s = mu/k + delta): a braking,
# or a traction event of a driven wheel. The last five fields came later: a bag written
# before them is read with kind 'braking', k_std NaN, fused_surface '', fused_probability
# 0 and pooled_with ''.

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
string kind             # 'braking' or 'traction'
float64 k_std           # standard deviation of k, dimensionless; NaN if no fit
string fused_surface    # road belief after this event: its most probable class; empty before any
float64 fused_probability  # probability of fused_surface, in [0, 1]; 0 when empty
string pooled_with      # wheel in the same track whose braking the decision pooled; empty when alone
